"""``vp2-eval run``: plan with a model in every episode of a suite, judge success from simulator state, and append one
JSON line per finished episode; the same command after a kill skips what is done and loses nothing.
"""
from __future__ import annotations

import os
import time
from dataclasses import asdict, replace

import numpy as np

from vp2_eval.api import CONTEXT_FRAMES
from vp2_eval.results import (PROTOCOL_VERSION, ResultsError, append_record, cpu_model, episode_key,
                              read_records, repair_tail, stable_hash,
                              writer_lock)
from vp2_eval.run_config import RunConfig, env_kwargs, oracle_start_of, scoring_of, validate
from vp2_eval.suites import task_file
from vp2_eval.task_model import TaskModel, episode_rng


class TaskContexts:
    """The env and TaskModel of the task now running, in this process (the driver, or one Ray worker)."""

    def __init__(self, config: RunConfig, existing: list[dict] | None = None):
        self.config, self.existing = config, existing or []  # records already in the results file, checked
        self.task, self.env, self.model = None, None, None  # against each task's config hash before it runs

    def get(self, task: str, task_set_version: int | None = None):
        if (task, task_set_version) != self.task:
            import sim_envs

            self.close()
            kwargs = env_kwargs(self.config, task, task_set_version)
            self.env = sim_envs.make(task, **kwargs).unwrapped
            self.model = TaskModel(self.config, task, self.env.action_space.shape[0], kwargs)
            self.task = (task, task_set_version)
            check_same_config(self.existing, task, self.model.config_hash, self.config.out)
        return self.env, self.model

    def close(self) -> None:
        if self.model is not None:
            self.model.close()
            self.env.close()
        self.task, self.env, self.model = None, None, None


def run_one_episode(contexts: TaskContexts, item) -> tuple[dict, object]:
    """One episode of (task, instance, seed): its JSON record and the episode's frames."""
    from importlib.metadata import version

    from vp2_eval.episode import EPISODE_STEPS, run_episode

    task, instance, seed = item
    env, task_model = contexts.get(task, instance.task_set_version)
    config = contexts.config
    rng = episode_rng(task, instance.index, seed)
    start = time.perf_counter()
    context = task_model.model.context_frames if task_model.model is not None else CONTEXT_FRAMES
    result = run_episode(env, instance, task_model.planner(instance.goal_image, rng), rng, task_model.sync,
                         config.stop_at_success, context)
    seconds = time.perf_counter() - start
    record = {
        "protocol_version": PROTOCOL_VERSION, "task": task, "instance": instance.index, "seed": seed,
        "success": bool(result.success), "final_score": result.final_score, "best_score": result.best_score,
        "episode_seconds": round(seconds, 3), "unstable_step": result.unstable_step,
        "steps_played": result.steps_played,
        "stopped_at_success": bool(result.success and result.steps_played < EPISODE_STEPS
                                   and result.unstable_step is None),
        # to the microsecond: a light user model's planning call can take well under a millisecond
        "planning_seconds": round(float(np.sum(result.planning_seconds)), 6),
        "planning_call_seconds": round(float(np.mean(result.planning_seconds)), 6)
        if result.planning_seconds else 0.0,
        "model_seconds": round(task_model.timed.seconds, 6) if task_model.model is not None else 0.0,
        "model": config.model, "checkpoint_hash": task_model.checkpoint_hash,
        "precision": getattr(task_model.model, "precision", ""),  # a learned model's arithmetic, fp32 or bf16
        "torch_threads": getattr(task_model.model, "threads", 0),  # ... and its torch threads (0: no torch model)
        "cpu": cpu_model(),
        "config_hash": task_model.config_hash, "planner": config.planner if task_model.model else "none",
        "samples": task_model.planner_config.samples if task_model.model else 0,
        "first_noise_scale": config.first_noise_scale if task_model.model and config.planner == "mppi" else 0.0,
        "cost": task_model.cost_name if task_model.model else "none",
        "scoring": scoring_of(config, task),  # how success was judged (RoboDesk: vp2 or strict)
        "oracle_start": oracle_start_of(config),  # the oracle's: replay (VP²'s) or current; "" for other models
        "task_set_version": instance.task_set_version, "instance_seed": instance.seed,
        "instance_hash": instance.fingerprint(), "package_version": version("adaworld-robot"),
        # what was played (as the env got it, float32), the reset's zero action first: replaying it repeats the
        # episode exactly; benchmarks/parity_robosuite.py replays the oracle's
        "actions": np.asarray(result.actions, np.float32).astype(np.float64).tolist(),
    }
    return record, result


_RAY_WORKER_CONTEXTS: dict[str, TaskContexts] = {}  # per Ray worker process: its cached env and model, per run


def _run_in_ray_worker(config: RunConfig, item) -> tuple[dict, object]:
    key = stable_hash(asdict(config))
    if key not in _RAY_WORKER_CONTEXTS:
        for old in _RAY_WORKER_CONTEXTS.values():
            old.close()
        _RAY_WORKER_CONTEXTS.clear()
        _RAY_WORKER_CONTEXTS[key] = TaskContexts(config)
    return run_one_episode(_RAY_WORKER_CONTEXTS[key], item)


def check_same_config(existing: list[dict], task: str, config_hash: str, out: str) -> None:
    for old in existing:
        if old["task"] == task and old["config_hash"] != config_hash:
            raise ResultsError(
                f"{out}: {task} instance {old['instance']} seed {old['seed']} was run with another configuration "
                f"(config hash {old['config_hash']}, this run {config_hash}); use another --out")


def check_same_instances(existing: list[dict], task: str, instances: list, out: str) -> None:
    """A results file holds one task file's instances: refuse to add episodes once the file has been rebuilt."""
    fingerprints = {instance.index: instance.fingerprint() for instance in instances}
    for old in existing:
        if old["task"] == task and old["instance_hash"] != fingerprints.get(int(old["instance"])):
            raise ResultsError(
                f"{out}: {task} instance {old['instance']} seed {old['seed']} ran on another task file (instance hash "
                f"{old['instance_hash']}, the task file's now {fingerprints.get(int(old['instance']), 'none')}); "
                "use another --out, or the task file it ran on")


def run(config: RunConfig) -> list[dict]:
    """Every missing episode of the run; returns the records written now. One run per results file at a time
    (``writer_lock``); the output is checked writable, with room for an episode, before any episode."""
    tasks = validate(config)
    check_writable(config.out, EPISODE_ROOM_WITH_GIFS if config.extremes or config.gif else EPISODE_ROOM)
    if config.cooperate:  # one of several workers on this --out, each claiming episodes (vp2_eval.claims)
        from vp2_eval.claims import EpisodeClaims

        with EpisodeClaims(config.out) as claims:
            return _run_locked(config, tasks, claims)
    with writer_lock(config.out):
        return _run_locked(config, tasks)


EPISODE_ROOM = 64 * 1024  # one record with its actions: ~5 KB
EPISODE_ROOM_WITH_GIFS = 2**20  # and a best and a worst GIF (16 frames of 3 panels at 2x: 100-160 KB each)


def check_writable(out: str, room: int = EPISODE_ROOM) -> None:
    """Before any episode: the results file (and its folder, and the GIF folder beside it) can be written, and the
    disk has ``room`` bytes for an episode."""
    folder = os.path.dirname(os.path.abspath(out))
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError as error:
        raise ValueError(f"out: cannot create the folder {folder} ({error.strerror})") from None
    try:  # a real write: permissions alone miss a read-only file system, and root passes every permission check
        import tempfile

        with tempfile.NamedTemporaryFile(dir=folder, prefix=".tmp-writable-"):
            pass
        if os.path.exists(out):
            with open(out, "a"):
                pass
    except OSError as error:
        raise ValueError(f"out: {out} cannot be written ({error.strerror}); give another --out") from None
    from sim_envs.files import check_free_space

    check_free_space(folder, room, "an episode's record and GIFs")


def _run_locked(config: RunConfig, tasks: list[str], claims=None) -> list[dict]:
    from contextlib import nullcontext
    from functools import partial

    from tqdm import tqdm

    from data_gen.task_sets import load_task_file
    from sim_envs import parallel

    # appends (and, cooperating, claims) happen under this lock: no other writer is mid-line while it is held
    appending = claims.exclusive if claims is not None else nullcontext
    with appending():
        repair_tail(config.out)
        existing = read_records(config.out)
    done = {episode_key(r): r for r in existing}
    plan_of_task = {}
    for task in tasks:
        instances = load_task_file(task_file(task, config.tasks_dir))
        if config.instances:
            unknown = [i for i in config.instances if not 0 <= i < len(instances)]
            if unknown:
                raise ValueError(f"instances {unknown} do not exist for {task} (it has {len(instances)})")
            chosen = [instances[i] for i in config.instances]
        else:
            chosen = instances[:config.first_instances or None]
        plan_of_task[task] = chosen
        check_same_instances(existing, task, instances, config.out)
    items = [(task, rank, instance, seed) for task in tasks for rank, instance in enumerate(plan_of_task[task])
             for seed in config.seeds]
    if config.order == "instance":
        items.sort(key=lambda item: item[1])  # stable: the tasks in turn, then the seeds, within each rank
    todo = [(task, instance, seed) for task, _, instance, seed in items if (task, instance.index, seed) not in done]
    total = sum(len(plan_of_task[t]) for t in tasks) * len(config.seeds)
    written: list[dict] = []
    successes = [bool(r["success"]) for r in existing if r["task"] in tasks]
    bar = tqdm(total=total, initial=total - len(todo), desc=f"vp2-eval {config.model}", unit="episode",
               disable=not config.progress, mininterval=1.0)
    contexts = TaskContexts(config, existing)
    from vp2_eval.extremes import ExtremeEpisodes

    with appending():  # a cooperating worker may be between an episode's GIFs and its record: wait for it
        recorded = read_records(config.out) if claims is not None else existing  # others may have added some
        extremes = ExtremeEpisodes(config.out, recorded) if config.extremes else None
    if config.backend == "ray":  # each Ray worker simulates its episodes in its own process
        ray_config = replace(config, workers=1)
        episodes = ((item[:3], outcome) for item, outcome in parallel.imap_unordered(
            partial(_run_in_ray_worker, ray_config), todo, "ray", config.workers, config.address))
    else:  # cooperating: only the episodes this worker claims, each just before it plays it
        episodes = ((item, run_one_episode(contexts, item)) for item in todo
                    if claims is None or claims.claim((item[0], item[1].index, item[2])))
    try:
        for (task, instance, seed), outcome in episodes:
            if isinstance(outcome, parallel.WorkerDied):
                raise RuntimeError(f"{task} instance {instance.index} seed {seed}: {outcome.reason}")
            record, result = outcome
            if config.backend == "ray":  # locally, TaskContexts checked before the task's first episode
                check_same_config(existing, task, record["config_hash"], config.out)
            with appending():
                if claims is not None and extremes is not None:  # the other workers' episodes count too
                    extremes = ExtremeEpisodes(config.out, read_records(config.out))
                if extremes is not None:  # before the record: a kill between the two leaves the episode to be
                    extremes.update(record, result, instance.goal_image)  # rerun, never an index naming it
                append_record(config.out, record)
            written.append(record)
            if config.gif and result.executed:  # an episode that diverged at once has no frames
                name = f"{task.split('/')[-1]}_i{instance.index:03d}_s{seed}.gif"
                from vp2_eval.episode import write_episode_gif

                write_episode_gif(os.path.join(config.gif, name), result, instance.goal_image)
            successes.append(record["success"])
            bar.set_postfix(success_pct=f"{100.0 * np.mean(successes):.1f}")
            bar.update(1)
    finally:
        if hasattr(episodes, "close"):
            episodes.close()
        bar.close()
        contexts.close()
    return written
