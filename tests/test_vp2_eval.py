"""vp2-eval run: the runner's records and resume, the random and user models it plans with, bad input (results
files and tables: test_vp2_results.py; learned models, classifier costs and the report: test_vp2_*.py)."""
import dataclasses
import os
import signal
import subprocess
import sys
import time

import sim_envs  # noqa: F401  (fixes the GL backend before mujoco loads)

import numpy as np
import pytest

from vp2_eval.results import PROTOCOL_VERSION, ResultsError, read_records
from vp2_eval.runner import RunConfig, run

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PUSH_RED = "vp2/RoboDesk-PushRed-v1"


def _run_random(out, **overrides):
    config = RunConfig(**{"model": "random", "suite": (PUSH_RED,), "first_instances": 2, "seeds": (1, 2),
                          "out": str(out), "progress": False, **overrides})
    return run(config)


def test_random_runs_record_every_episode_deterministically_and_resume_skips_finished_ones(tmp_path):
    written = _run_random(tmp_path / "a.jsonl")
    assert [(r["task"], r["instance"], r["seed"]) for r in written] == [
        (PUSH_RED, 0, 1), (PUSH_RED, 0, 2), (PUSH_RED, 1, 1), (PUSH_RED, 1, 2)]
    assert _run_random(tmp_path / "a.jsonl") == []  # finished: nothing more to do
    lines = open(tmp_path / "a.jsonl").read().splitlines()
    with open(tmp_path / "b.jsonl", "w") as f:  # a run killed during its last episode
        f.write("\n".join(lines[:3]) + "\n")
    again = _run_random(tmp_path / "b.jsonl")
    assert len(again) == 1 and again[0]["final_score"] == written[3]["final_score"]
    assert len(read_records(str(tmp_path / "b.jsonl"))) == 4


def test_runs_take_every_tasks_instance_in_turn_so_a_stopped_run_leaves_whole_instances(tmp_path):
    blue = "vp2/RoboDesk-PushBlue-v1"
    written = _run_random(tmp_path / "a.jsonl", suite=(PUSH_RED, blue), instances=(3, 1), seeds=(1,))
    assert [(r["task"], r["instance"]) for r in written] == [(PUSH_RED, 3), (blue, 3), (PUSH_RED, 1), (blue, 1)]
    written = _run_random(tmp_path / "b.jsonl", suite=(PUSH_RED, blue), instances=(3, 1), seeds=(1,), order="task")
    assert [(r["task"], r["instance"]) for r in written] == [(PUSH_RED, 3), (PUSH_RED, 1), (blue, 3), (blue, 1)]


def test_a_resumed_run_refuses_to_add_episodes_on_a_rebuilt_task_file(tmp_path):
    import shutil

    import h5py

    from data_gen.task_sets import load_task_file, task_file_name

    tasks = tmp_path / "tasks"
    tasks.mkdir()
    shutil.copy(os.path.join(ROOT, "tasks", task_file_name(PUSH_RED)), tasks)
    out = tmp_path / "r.jsonl"
    written = _run_random(out, tasks_dir=str(tasks))
    instances = load_task_file(str(tasks / task_file_name(PUSH_RED)))
    assert [r["instance_hash"] for r in written] == [instances[i].fingerprint() for i in (0, 0, 1, 1)]
    with h5py.File(tasks / task_file_name(PUSH_RED), "r+") as f:  # instance 1's goal made by another script
        f["goal_states"][1] = f["goal_states"][1] + 0.01
    with pytest.raises(ResultsError, match=f"{PUSH_RED} instance 1 seed 1 ran on another task file"):
        _run_random(out, tasks_dir=str(tasks), seeds=(1, 2, 3))
    assert len(read_records(str(out))) == 4


def test_a_resumed_run_refuses_records_of_another_configuration(tmp_path):
    out = tmp_path / "r.jsonl"
    run(RunConfig(model="simulator", suite=(PUSH_RED,), first_instances=1, seeds=(1,), samples=2, workers=1,
                  cost="pixel_sse", out=str(out), progress=False))
    with pytest.raises(ResultsError, match="another configuration"):
        run(RunConfig(model="simulator", suite=(PUSH_RED,), first_instances=1, seeds=(1, 2), samples=3, workers=1,
                      cost="pixel_sse", out=str(out), progress=False))


def test_the_earlier_samplers_runs_resume_only_under_its_first_noise_scale(tmp_path):
    """Files written before `first_noise_scale` existed (the first noise step at (1-β)·σ) take more episodes under
    --first-noise-scale 0.5 (an oracle's also under --oracle-start current, as it played then), hashed as they were;
    VP²'s sampler (the default) writes to another file."""
    from dataclasses import asdict, replace

    from vp2_eval.planners import MPPIConfig
    from vp2_eval.results import stable_hash
    from vp2_eval.task_model import TaskModel

    config = RunConfig(model="simulator", suite=(PUSH_RED,), workers=1, first_noise_scale=0.5, oracle_start="current")
    earlier, default = TaskModel(config, PUSH_RED, 5), TaskModel(replace(config, first_noise_scale=1.0), PUSH_RED, 5)
    try:
        before_the_field = {k: v for k, v in asdict(earlier.planner_config).items() if k != "first_noise_scale"}
        assert earlier.planner_config.first_noise_scale == 0.5 and "first_noise_scale" in asdict(MPPIConfig())
        assert earlier.config_hash == stable_hash({
            "protocol_version": PROTOCOL_VERSION, "model": "simulator", "checkpoint": "", "planner": "mppi",
            "planner_config": before_the_field, "cost": earlier.cost_name, "sampling_steps": 0})
        assert default.config_hash != earlier.config_hash
    finally:
        earlier.close()
        default.close()


def test_a_killed_run_restarted_with_the_same_command_loses_and_duplicates_nothing(tmp_path):
    out = tmp_path / "killed.jsonl"
    # the random floor: its episodes take a second, and the bookkeeping is the same for every model
    command = [sys.executable, "-m", "vp2_eval", "run", "--model", "random", "--suite", PUSH_RED,
               "--first-instances", "1", "--seeds", "1", "2", "3", "4", "--no-progress", "--out", str(out)]
    process = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline and (not out.exists() or not out.read_text().count("\n")):
        time.sleep(0.02)
    process.send_signal(signal.SIGKILL)
    process.wait()
    finished = len(read_records(str(out)))
    assert 1 <= finished < 4
    subprocess.run(command, cwd=ROOT, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    resumed = read_records(str(out))
    reference = run(RunConfig(model="random", suite=(PUSH_RED,), first_instances=1, seeds=(1, 2, 3, 4),
                              progress=False, out=str(tmp_path / "reference.jsonl")))
    key = lambda r: (r["instance"], r["seed"])  # noqa: E731
    assert sorted(map(key, resumed)) == sorted(map(key, reference))
    by_key = {key(r): r for r in reference}
    for r in resumed:
        assert r["best_score"] == by_key[key(r)]["best_score"] and r["success"] == by_key[key(r)]["success"]


def test_a_run_stopped_by_sigterm_says_so_and_leaves_only_whole_records(tmp_path):
    """What a cluster's time limit sends: the run stops as on Ctrl-C, not mid-write."""
    out = tmp_path / "stopped.jsonl"
    command = [sys.executable, "-m", "vp2_eval", "run", "--model", "random", "--suite", PUSH_RED,
               "--first-instances", "2", "--seeds", "1", "2", "--no-progress", "--gif", str(tmp_path / "gifs"),
               "--out", str(out)]
    process = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while time.time() < deadline and (not out.exists() or not out.read_text().count("\n")):
        time.sleep(0.02)
    assert out.exists(), "no episode finished within 120 s: the stop below would land before the run started"
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130
    assert "interrupted; finished episodes are kept, rerun the same command" in stderr
    assert out.read_text().endswith("\n") and 1 <= len(read_records(str(out))) < 4
    left = [name for _, _, names in os.walk(tmp_path) for name in names if name.startswith(".tmp-")]
    assert not left


def test_the_example_user_model_plugs_in(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(os.path.join(ROOT, "examples"))
    written = run(RunConfig(model="copy_last_frame:CopyLastFrame", suite=(PUSH_RED,), first_instances=1, seeds=(1,),
                            samples=4, cost="pixel_sse", out=str(tmp_path / "r.jsonl"), progress=False,
                            gif=str(tmp_path / "gifs")))
    assert written[0]["model"] == "copy_last_frame:CopyLastFrame" and written[0]["planning_call_seconds"] > 0
    assert os.listdir(tmp_path / "gifs") == ["RoboDesk-PushRed-v1_i000_s1.gif"]


@pytest.mark.parametrize("overrides, message", [
    ({"suite": ("vp2/NoSuchTask-v0",)}, "unknown suite or task 'vp2/NoSuchTask-v0'; valid suites: vp2, vp2-full"),
    ({"model": "oracle"}, "unknown model 'oracle'; valid choices: simulator, random"),
    ({"model": "no_such_module:Model"}, "cannot import it"),
    ({"model": "adaworld"}, "needs --checkpoint"),
    ({"planner": "lbfgs"}, "unknown planner 'lbfgs'; valid choices: mppi, cem"),
    ({"instances": (99,)}, r"instances \[99\] do not exist"),
    ({"precision": "fp16"}, "precision: unknown 'fp16'; valid choices: auto, fp32, bf16"),
    ({"order": "seed"}, "order: unknown 'seed'; valid choices: instance, task"),
    ({"oracle_start": "now"}, "oracle-start: unknown 'now'; valid choices: replay, current"),
])
def test_bad_input_is_one_clear_error(tmp_path, overrides, message):
    config = dict(model="random", suite=(PUSH_RED,), seeds=(1,), out=str(tmp_path / "r.jsonl"), progress=False,
                  cost="pixel_sse")
    with pytest.raises(ValueError, match=message):
        run(RunConfig(**{**config, **overrides}))


def test_cli_errors_are_one_line(tmp_path):
    result = subprocess.run([sys.executable, "-m", "vp2_eval", "table", str(tmp_path / "missing.jsonl")], cwd=ROOT,
                            capture_output=True, text=True)
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [f"vp2-eval: error: results file '{tmp_path / 'missing.jsonl'}' "
                                                  "does not exist"]


def test_an_episode_whose_simulation_diverges_ends_there_and_is_recorded(tmp_path):
    """An initial state no integrator survives (the ball thrown at 1e12 m/s): MuJoCo resets the diverged state at the
    first step, and the episode ends there, recorded unsolved with the step, instead of going on from MuJoCo's reset."""
    from data_gen.task_sets import load_task_file, write_task_file

    task = "vp2/RoboDesk-PushBlue-v1"
    instance = load_task_file(os.path.join(ROOT, "tasks", "RoboDesk-PushBlue-v1.hdf5"))[0]
    env = sim_envs.make(task).unwrapped
    thrown = instance.initial_state.copy()
    thrown[1 + env.model.nq + env.model.joint("ball").dofadr[0]] = 1e12  # [time, qpos, qvel, ...]
    env.close()
    (tmp_path / "tasks").mkdir()
    write_task_file(str(tmp_path / "tasks" / "RoboDesk-PushBlue-v1.hdf5"), task,
                    [dataclasses.replace(instance, initial_state=thrown)], suite_seed=0)
    written = run(RunConfig(model="random", suite=(task,), seeds=(1,), tasks_dir=str(tmp_path / "tasks"),
                            out=str(tmp_path / "r.jsonl"), progress=False))
    assert written[0]["unstable_step"] == 0 and written[0]["success"] is False


def test_stopping_at_success_keeps_the_success_and_ends_the_episode_at_its_first_solved_state(tmp_path):
    """A robosuite push instance that starts at its own goal is solved at the first recorded state: with
    --stop-at-success the episode ends there (no agent step played), without it all 15 steps are played."""
    from data_gen.task_sets import load_task_file, write_task_file

    task = "vp2/RobosuitePush-v1"
    instance = load_task_file(os.path.join(ROOT, "tasks", "RobosuitePush-v1.hdf5"))[0]
    (tmp_path / "tasks").mkdir()
    write_task_file(str(tmp_path / "tasks" / "RobosuitePush-v1.hdf5"), task,
                    [dataclasses.replace(instance, initial_state=instance.goal_state)], suite_seed=0)
    runs = {}
    for stop in (True, False):
        runs[stop] = run(RunConfig(model="random", suite=(task,), seeds=(1,), tasks_dir=str(tmp_path / "tasks"),
                                   stop_at_success=stop, out=str(tmp_path / f"{stop}.jsonl"), progress=False))[0]
    assert runs[True]["success"] and runs[True]["steps_played"] == 0 and runs[True]["stopped_at_success"]
    assert runs[False]["success"] and runs[False]["steps_played"] == 15 and not runs[False]["stopped_at_success"]


def test_a_record_carries_the_actions_it_played_and_they_replay_to_its_final_score(tmp_path):
    from data_gen.task_sets import load_task_file
    from vp2_eval.suites import task_file

    task = "vp2/RobosuitePush-v2"
    [record] = run(RunConfig(model="random", suite=(task,), first_instances=1, seeds=(3,),
                             out=str(tmp_path / "r.jsonl"), progress=False))
    actions = np.array(record["actions"])
    assert actions.shape == (record["steps_played"] + 1, 4) and not actions[:2].any()  # reset's and first: zeros
    instance = load_task_file(task_file(task))[0]
    env = sim_envs.make(task).unwrapped
    env.reset(seed=instance.seed)
    env.set_state(instance.initial_state)
    for action in actions:
        env.step(action.astype(np.float32))
    assert env.score(instance.goal_state) == record["final_score"]  # the same episode, bit for bit
    env.close()


def test_records_name_their_robodesk_scoring_and_only_the_block_tasks_hash_it(tmp_path):
    upright = "vp2/RoboDesk-UprightBlockOffTable-v1"
    runs = {}
    for scoring in ("vp2", "strict"):
        for task in (upright, PUSH_RED):
            [record] = _run_random(tmp_path / f"{scoring}-{task.split('/')[1]}.jsonl", suite=(task,),
                                   first_instances=1, seeds=(1,), robodesk_scoring=scoring)
            assert record["scoring"] == scoring
            runs[scoring, task] = record["config_hash"]
    # scored as VP² runs it, a block task is a different experiment from the strict one (and from records made
    # before the option, which were strict); the buttons score the same either way and keep one hash
    assert runs["vp2", upright] != runs["strict", upright]
    assert runs["vp2", PUSH_RED] == runs["strict", PUSH_RED]
    with pytest.raises(ValueError, match="robodesk-scoring: unknown 'loose'; valid choices: vp2, strict"):
        _run_random(tmp_path / "bad.jsonl", robodesk_scoring="loose")


def test_each_plan_gets_the_current_state_and_the_one_its_last_action_started_from():
    """What VP²'s simulator model replays from: at every plan, the previous state stepped with the last action played
    is the current state (the first plan's last action is the episode's opening zero action)."""
    from data_gen.task_sets import load_task_file
    from vp2_eval.episode import run_episode
    from vp2_eval.suites import task_file

    task = "vp2/RobosuitePush-v1"
    instance = load_task_file(task_file(task))[0]
    env, replayer = sim_envs.make(task).unwrapped, sim_envs.make(task).unwrapped
    replayer.reset(seed=0)
    synced, rng = [], np.random.default_rng(0)

    def plan(context, previous, past_action):
        synced[-1] += (np.asarray(past_action, np.float32),)
        return rng.uniform(-1, 1, (10, 4)), {}

    result = run_episode(env, instance, plan, rng, sync=lambda now, before: synced.append((now, before)))
    assert len(synced) == 14 and not synced[0][2].any()
    for now, before, last_action in synced:
        replayer.set_state(before)
        replayer.step(last_action)
        np.testing.assert_array_equal(replayer.get_state(), now)
    assert result.steps_played == 15
    env.close()
    replayer.close()
