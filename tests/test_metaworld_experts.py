"""Meta-World's scripted experts on the benchmark and corpus envs; the mw/<task> corpus ids; a task-set CLI smoke run."""
from __future__ import annotations

import sim_envs  # noqa: F401  (fixes the GL backend before mujoco loads)

import numpy as np
import pytest

from data_gen.cli import main as data_gen_main
from data_gen.policies import NoiseConfig, Perturbed, make_policy, scripted_env_ids
from data_gen.policies.metaworld_experts import MetaWorldExpert, metaworld_task_of
from data_gen.task_sets import load_task_file, task_file_name
from sim_envs.base import EPISODE_STEPS
from sim_envs.registry import METAWORLD_TASKS, METAWORLD_V3_TASKS

BENCHMARK_IDS = [f"vp2/MetaWorld-{name}-v0" for name in METAWORLD_TASKS]
SAMPLE_CORPUS_IDS = ["mw/reach-v3", "mw/door-open-v3", "mw/drawer-close-v3"]
SOLVED_SEED = 1  # the noise-free expert solves all five benchmark tasks from this seed (7-11 steps)


def run_expert(env, policy, seed: int) -> tuple[list[np.ndarray], bool]:
    """One noise-free episode: its frames and whether Meta-World's success held at some step."""
    observation, _ = env.reset(seed=seed)
    policy.reset(env, np.random.default_rng(seed), 0)
    frames, solved = [observation["image"]], False
    for _ in range(EPISODE_STEPS):
        observation, *_ = env.step(np.asarray(policy.act(env, observation), dtype=np.float32))
        frames.append(observation["image"])
        solved = solved or env.unwrapped.success()
    return frames, solved


def test_the_registered_metaworld_tasks_are_the_librarys():
    from metaworld.env_dict import ALL_V3_ENVIRONMENTS

    assert METAWORLD_V3_TASKS == tuple(ALL_V3_ENVIRONMENTS)
    assert {f"mw/{task}" for task in METAWORLD_V3_TASKS} <= set(sim_envs.CORPUS_ENV_IDS)


def test_every_metaworld_id_has_the_librarys_expert():
    from metaworld.policies import ENV_POLICY_MAP

    metaworld_ids = BENCHMARK_IDS + [f"mw/{task}" for task in METAWORLD_V3_TASKS]
    assert set(metaworld_ids) <= set(scripted_env_ids())
    for env_id in metaworld_ids:
        policy = make_policy("scripted", env_id, NoiseConfig())
        assert isinstance(policy, MetaWorldExpert)
        assert isinstance(policy.expert, ENV_POLICY_MAP[metaworld_task_of(env_id)])
    assert isinstance(make_policy("scripted", "mw/reach-v3", NoiseConfig(std=0.1)), Perturbed)
    with pytest.raises(ValueError, match="no scripted policy"):
        make_policy("scripted", "dmc/walker-walk", NoiseConfig())


@pytest.mark.parametrize("env_id", BENCHMARK_IDS)
def test_expert_solves_the_benchmark_task_within_an_episode(env_id):
    env = sim_envs.make(env_id)
    _, solved = run_expert(env, make_policy("scripted", env_id, NoiseConfig()), SOLVED_SEED)
    env.close()
    assert solved


@pytest.mark.parametrize("env_id", SAMPLE_CORPUS_IDS)
def test_corpus_env_runs_the_expert_and_repeats_its_seed(env_id):
    env = sim_envs.make(env_id)
    policy = make_policy("scripted", env_id, NoiseConfig())
    frames, solved = run_expert(env, policy, seed=3)
    first = frames[0]
    assert first.shape == (64, 64, 3) and first.dtype == np.uint8 and first.std() > 5
    assert not np.array_equal(first, frames[-1])  # the arm moved
    assert solved  # the three samples are among the tasks the expert solves on every measured seed
    again, _ = env.reset(seed=3)  # after a whole episode: the previous one leaves no trace
    np.testing.assert_array_equal(again["image"], first)
    other, _ = env.reset(seed=4)
    assert not np.array_equal(other["image"], first)
    with pytest.raises(ValueError, match="benchmark tasks"):
        env.unwrapped.score(env.unwrapped.get_state())
    env.close()


def test_data_gen_tasks_builds_metaworld_instances(tmp_path):
    env_id = "vp2/MetaWorld-ButtonPressTopdown-v0"
    assert data_gen_main(["tasks", "--suite", "metaworld", "--env", env_id, "--instances", "2",
                          "--out", str(tmp_path), "--no-progress"]) == 0
    instances = load_task_file(str(tmp_path / task_file_name(env_id)))
    assert len(instances) == 2 and instances[0].seed != instances[1].seed
    env = sim_envs.make(env_id)
    env.reset(seed=0)
    for instance in instances:
        env.unwrapped.set_state(instance.goal_state)
        assert env.unwrapped.success()
        np.testing.assert_array_equal(env.render(), instance.goal_image)
    env.close()
