"""``vp2-eval run``: plan with a model in every episode of a suite, judge success from simulator state, and append one
JSON line per finished episode; the same command after a kill skips what is done and loses nothing.
"""
from __future__ import annotations

import os
import time
import zlib
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from vp2_eval.api import CONTEXT_FRAMES
from vp2_eval.results import (PROTOCOL_VERSION, ResultsError, WriterLock, append_record, cpu_model, episode_key,
                              file_hash, read_records, repair_tail, stable_hash)
from vp2_eval.suites import DEFAULT_TASKS_DIR, SUITES, protocol_mppi, resolve_tasks, task_file

BUILTIN_MODELS = ("simulator", "random", "adaworld", "adaworld-discrete", "action-agnostic", "optical-flow")
# the learned models, by the condition their world model was pretrained on (the checkpoint's action_condition)
LEARNED_MODELS = {"adaworld": "latent", "adaworld-discrete": "discrete", "action-agnostic": "zeros",
                  "optical-flow": "flow"}
PLANNERS = ("mppi", "cem")
EARLIER_FIRST_NOISE_SCALE = 0.5  # MPPI's first noise step before 2026-12-15, (1-β)·σ (VP²'s sampler: 1)
COSTS = ("protocol", "pixel_sse")
ORDERS = ("instance", "task")
PRECISIONS = ("auto", "fp32", "bf16")
# A checkpoint folder holds one adapted model per action space, under these names (or is one itself).
CHECKPOINT_FAMILIES = {"Robosuite": "robosuite_push", "RoboDesk": "robodesk", "MetaWorld": "metaworld"}


@dataclass(frozen=True)
class RunConfig:
    """Plan with a model on the benchmark's fixed task instances and append one JSON line per episode."""

    model: str = field(default="simulator", metadata={"help": f"{', '.join(BUILTIN_MODELS)}, or package.module:Class"})
    checkpoint: str = field(default="", metadata={
        "help": "adapted world-model checkpoint, or a folder of them per action space "
                f"({', '.join(CHECKPOINT_FAMILIES.values())}); for adaworld, action-agnostic and user models"})
    model_config: str = field(default="", metadata={
        "help": "with --model vp2:pkg.module:Class, the YAML / JSON / TOML of its constructor's keyword arguments "
                "(VP²'s own model config; --checkpoint, if given, becomes its checkpoint_dir)"})
    suite: tuple[str, ...] = field(default=("vp2",), metadata={
        "help": f"suites ({', '.join(SUITES)}) and/or task ids to run"})
    instances: tuple[int, ...] = field(default=(), metadata={"help": "instance indices to run (default: all)"})
    first_instances: int = field(default=0, metadata={"help": "run only the first N instances of each task (0: all)"})
    seeds: tuple[int, ...] = field(default=(1, 2, 3, 4), metadata={"help": "planner seeds, one episode each"})
    order: str = field(default="instance", metadata={
        "help": "instance: every task's i-th instance before any task's next, so a run stopped early leaves whole "
                "instances to tabulate; task: a task's instances before the next task's (the same episodes)"})
    planner: str = field(default="mppi", metadata={"help": f"{', '.join(PLANNERS)}"})
    samples: int = field(default=0, metadata={"help": "action sequences per plan (0: the protocol's 200, or 800 "
                                                     "for open_slide and open_drawer)"})
    first_noise_scale: float = field(default=1.0, metadata={
        "help": f"MPPI's first noise step n_0 = this·ε·σ: 1 as VP²'s sampler; {EARLIER_FIRST_NOISE_SCALE} reproduces "
                "(and resumes) results of this package before 2026-12-15"})
    cost: str = field(default="protocol", metadata={
        "help": "protocol (pixel SSE; RoboDesk adds its task's success classifier) or pixel_sse"})
    workers: int = field(default=2, metadata={
        "help": "simulator worker processes (oracle) or torch threads; with --backend ray and no --address, the CPUs "
                "of the Ray instance started here"})
    backend: str = field(default="local", metadata={
        "help": "local (episodes one after another here) or ray (one Ray task per episode, each simulating in its "
                "own process)"})
    address: str = field(default="", metadata={"help": "Ray cluster to join (auto: this machine's); default: start one"})
    sampling_steps: int = field(default=0, metadata={"help": "world-model denoising steps (0: the checkpoint's)"})
    precision: str = field(default="auto", metadata={
        "help": "world-model arithmetic: auto (bf16 autocast where the CPU has bf16, else fp32), fp32 or bf16; "
                "each record says which ran"})
    tasks_dir: str = field(default=DEFAULT_TASKS_DIR, metadata={"help": "folder of task-set files"})
    out: str = field(default="results/run.jsonl", metadata={"help": "results file (JSON lines), appended"})
    gif: str = field(default="", metadata={"help": "folder for a GIF per episode: executed | predicted | goal"})
    extremes: bool = field(default=True, metadata={
        "help": "keep GIFs of each task's best and worst episode beside the results file (<out>.episodes/), for "
                "vp2-eval report"})
    robodesk_scoring: str = field(default="vp2", metadata={
        "help": "RoboDesk block-off-table success: vp2 (as VP²'s code scores it: the block below 0.6 m) or strict "
                "(also the other two blocks within 1 cm of where they were at reset, as VP²'s text says)"})
    stop_at_success: bool = field(default=False, metadata={
        "help": "end each episode at its first solved state: the same success (it counts at any step), less time; "
                "the final score is then that state's"})
    progress: bool = field(default=True, metadata={"help": "show a progress bar"})


def checkpoint_for(config: RunConfig, task: str) -> str:
    if not config.checkpoint:
        raise ValueError(f"model {config.model!r} needs --checkpoint (an adapted world-model checkpoint)")
    from adaworld_robot import checkpoints

    if not os.path.exists(config.checkpoint):
        raise ValueError(f"checkpoint {config.checkpoint!r} does not exist")
    if checkpoints.latest(config.checkpoint) or os.path.exists(os.path.join(config.checkpoint, checkpoints.CONFIG)):
        return config.checkpoint
    family = next(name for key, name in CHECKPOINT_FAMILIES.items() if key in task)
    path = os.path.join(config.checkpoint, family)
    if not os.path.exists(path):
        raise ValueError(f"checkpoint folder {config.checkpoint!r} has no {family}/ for {task}")
    return path


def check_condition(model: str, path: str) -> None:
    """The model name labels every record: refuse a checkpoint pretrained on another condition."""
    from adaworld_robot import checkpoints

    condition = checkpoints.read_config(path).get("action_condition")
    if condition != LEARNED_MODELS[model]:
        named = next((name for name, c in LEARNED_MODELS.items() if c == condition), condition)
        raise ValueError(f"checkpoint {path} is an {named} model (action_condition {condition!r}), not {model}; "
                         f"use --model {named}")


def checkpoint_hash(path: str) -> str:
    from adaworld_robot import checkpoints

    return file_hash(os.path.join(checkpoints.resolve(path), checkpoints.EMA))


def env_kwargs(config: RunConfig, task: str) -> dict:
    """What the task's env is made with: a RoboDesk env takes the run's scoring."""
    return {"scoring": config.robodesk_scoring} if "RoboDesk" in task else {}


def scoring_of(config: RunConfig, task: str) -> str:
    """The scoring a record names: RoboDesk's chosen one; every other task scores as VP² does."""
    return config.robodesk_scoring if "RoboDesk" in task else "vp2"


def validate(config: RunConfig) -> list[str]:
    from vp2_eval.models import installed_models

    installed = installed_models()
    if config.model not in BUILTIN_MODELS and config.model not in installed and ":" not in config.model:
        raise ValueError(f"unknown model {config.model!r}; valid choices: {', '.join([*BUILTIN_MODELS, *installed])}, "
                         "package.module:Class, or vp2:package.module:Class (a model of VP²'s own interface)")
    if config.model_config and not config.model.startswith("vp2:"):
        raise ValueError("model-config: only for a VP²-interface model (--model vp2:package.module:Class)")
    if config.planner not in PLANNERS:
        raise ValueError(f"unknown planner {config.planner!r}; valid choices: {', '.join(PLANNERS)}")
    if config.cost not in COSTS:
        raise ValueError(f"unknown cost {config.cost!r}; valid choices: {', '.join(COSTS)}")
    if not config.seeds:
        raise ValueError("seeds: give at least one seed")
    if config.order not in ORDERS:
        raise ValueError(f"order: unknown {config.order!r}; valid choices: {', '.join(ORDERS)}")
    from sim_envs import parallel

    parallel.check_backend(config.backend)
    if config.precision not in PRECISIONS:
        raise ValueError(f"precision: unknown {config.precision!r}; valid choices: {', '.join(PRECISIONS)}")
    from sim_envs.robodesk import SCORINGS

    if config.robodesk_scoring not in SCORINGS:
        raise ValueError(f"robodesk-scoring: unknown {config.robodesk_scoring!r}; valid choices: {', '.join(SCORINGS)}")
    for name in ("samples", "first_instances", "sampling_steps"):
        if getattr(config, name) < 0:
            raise ValueError(f"{name} must be >= 0, got {getattr(config, name)}")
    if config.workers < 1:
        raise ValueError(f"workers must be >= 1, got {config.workers}")
    return resolve_tasks(config.suite)


class TaskModel:
    """The model, planner and cost of one task, and the hash of everything that shapes its episodes."""

    def __init__(self, config: RunConfig, task: str, action_dim: int):
        from vp2_eval.costs import pixel_sse
        from vp2_eval.memory import keep_freed_memory
        from vp2_eval.planners import CEMConfig

        keep_freed_memory()  # this process plans: its batches' memory is needed again at the next call
        self.config, self.task, self.sync = config, task, None
        self.checkpoint_hash = ""
        mppi = protocol_mppi(task, action_dim)
        if config.samples:
            mppi = replace(mppi, samples=config.samples)
        mppi = replace(mppi, first_noise_scale=config.first_noise_scale)
        self.planner_config = mppi if config.planner == "mppi" else CEMConfig(
            samples=mppi.samples, initial_std=mppi.noise_std)
        self.cost, self.cost_name = pixel_sse, "pixel_sse"
        if config.cost == "protocol" and "RoboDesk" in task and config.model != "random":
            from vp2_eval.classifier import classifier_path, load_classifier
            from vp2_eval.costs import ClassifierCost

            self.cost = ClassifierCost(load_classifier(config.tasks_dir, task))
            self.cost_name = f"pixel_sse+classifier:{file_hash(classifier_path(config.tasks_dir, task))}"
        self.model = None
        if config.model == "simulator":
            from vp2_eval.models import SimulatorModel

            self.model = SimulatorModel(task, workers=max(1, config.workers), env_kwargs=env_kwargs(config, task))
            self.sync = self.model.sync
        elif config.model in LEARNED_MODELS:
            from vp2_eval.models import WorldModelPlanningModel

            path = checkpoint_for(config, task)
            check_condition(config.model, path)
            self.checkpoint_hash = checkpoint_hash(path)
            self.model = WorldModelPlanningModel(path, action_dim, threads=config.workers or None,
                                                 sampling_steps=config.sampling_steps or None,
                                                 precision=config.precision)
        elif config.model != "random":
            from vp2_eval.api import CheckedModel
            from vp2_eval.models import VP2_PREFIX, VP2InterfaceModel, installed_models, load_user_model

            # the checkpoint is opaque to vp2-eval: a file, a folder or none, passed as given; only the model reads it
            if config.checkpoint and not os.path.exists(config.checkpoint):
                raise ValueError(f"checkpoint {config.checkpoint!r} does not exist")
            if config.model.startswith(VP2_PREFIX):
                user_model = VP2InterfaceModel(config.model.removeprefix(VP2_PREFIX), task, action_dim,
                                               config.checkpoint or None, config.model_config)
            else:  # a registered name (entry point) or package.module:Class
                spec = installed_models().get(config.model, config.model)
                user_model = load_user_model(spec, task, action_dim, config.checkpoint or None)
            self.model = CheckedModel(user_model, name=config.model)
            self.model.probe(action_dim, self.planner_config.horizon + 1)  # a broken model fails here, not mid-episode
            self.checkpoint_hash = self.model.fingerprint()
        if self.model is not None and not hasattr(self.model, "probe"):
            from vp2_eval.api import CheckedModel

            self.model = CheckedModel(self.model, name=config.model)  # ours are checked like anyone's
        planner = None if self.model is None else config.planner
        hashed_planner = asdict(self.planner_config) if planner else None
        if hashed_planner and hashed_planner.get("first_noise_scale") == EARLIER_FIRST_NOISE_SCALE:
            del hashed_planner["first_noise_scale"]  # hashed as before the field: those runs resume into their files
        hashed = {
            "protocol_version": PROTOCOL_VERSION, "model": config.model, "checkpoint": self.checkpoint_hash,
            "planner": planner, "planner_config": hashed_planner, "cost": self.cost_name,
            "sampling_steps": config.sampling_steps}
        if task.startswith("vp2/RoboDesk-") and "BlockOffTable" in task and config.robodesk_scoring == "vp2":
            # the only tasks the scoring changes; earlier records were scored strictly and hash as strict runs do
            hashed["scoring"] = "vp2"
        if config.model_config:  # a VP² model's constructor arguments shape its episodes too
            hashed["model_config"] = file_hash(config.model_config)
        self.config_hash = stable_hash(hashed)

    def planner(self, goal_image: np.ndarray, rng: np.random.Generator):
        if self.model is None:
            return None
        from vp2_eval.episode import TimedModel
        from vp2_eval.planners import cem_plan, mppi_plan

        self.timed = TimedModel(self.model)
        goal = goal_image.astype(np.float32) / 255.0
        optimise = mppi_plan if self.config.planner == "mppi" else cem_plan

        def plan(context, previous, past_action):
            return optimise(self.timed, context, goal, self.cost, self.planner_config, rng, previous, past_action)
        return plan

    def close(self) -> None:
        if hasattr(self.model, "close"):
            self.model.close()


def episode_rng(task: str, instance: int, seed: int) -> np.random.Generator:
    return np.random.default_rng([seed, zlib.crc32(task.encode()), instance])


def write_episode_gif(path: str, result, goal_image: np.ndarray) -> None:
    """Per step: the executed frame, the frame the chosen plan predicted for it, and the goal."""
    import imageio.v2 as imageio

    from sim_envs.cli import write_atomically

    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    blank = np.zeros_like(goal_image)
    rows = []
    for step, frame in enumerate(result.executed):
        plan = step - 2  # plans start at the second agent step (after the reset's and the first zero action)
        predicted = result.predicted[plan][1] if 0 <= plan < len(result.predicted) else None
        predicted = blank if predicted is None else (np.clip(predicted, 0, 1) * 255).round().astype(np.uint8)
        rows.append(np.concatenate([frame, predicted, goal_image], axis=1))
    write_atomically(path, lambda tmp: imageio.mimsave(tmp, [np.kron(r, np.ones((2, 2, 1), np.uint8)) for r in rows],
                                                      format="GIF", duration=0.4, loop=0))


class TaskContexts:
    """The env and TaskModel of the task now running, in this process (the driver, or one Ray worker)."""

    def __init__(self, config: RunConfig, existing: list[dict] | None = None):
        self.config, self.existing = config, existing or []  # records already in the results file, checked
        self.task, self.env, self.model = None, None, None  # against each task's config hash before it runs

    def get(self, task: str):
        if task != self.task:
            import sim_envs

            self.close()
            self.env = sim_envs.make(task, **env_kwargs(self.config, task)).unwrapped
            self.model = TaskModel(self.config, task, self.env.action_space.shape[0])
            self.task = task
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
    env, task_model = contexts.get(task)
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
    (``WriterLock``); the output is checked writable before any episode."""
    tasks = validate(config)
    check_writable(config.out)
    with WriterLock(config.out):
        return _run_locked(config, tasks)


def check_writable(out: str) -> None:
    """Before any episode: the results file (and its folder, and the GIF folder beside it) can be written."""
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


def _run_locked(config: RunConfig, tasks: list[str]) -> list[dict]:
    from functools import partial

    from tqdm import tqdm

    from data_gen.task_sets import load_task_file
    from sim_envs import parallel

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

    extremes = ExtremeEpisodes(config.out) if config.extremes else None
    if config.backend == "ray":  # each Ray worker simulates its episodes in its own process
        ray_config = replace(config, workers=1)
        episodes = ((item[:3], outcome) for item, outcome in parallel.imap_unordered(
            partial(_run_in_ray_worker, ray_config), todo, "ray", config.workers, config.address))
    else:
        episodes = ((item, run_one_episode(contexts, item)) for item in todo)
    try:
        for (task, instance, seed), outcome in episodes:
            if isinstance(outcome, parallel.WorkerDied):
                raise RuntimeError(f"{task} instance {instance.index} seed {seed}: {outcome.reason}")
            record, result = outcome
            if config.backend == "ray":  # locally, TaskContexts checked before the task's first episode
                check_same_config(existing, task, record["config_hash"], config.out)
            if extremes is not None:  # before the record: a kill between the two leaves the episode to be rerun,
                extremes.update(record, result, instance.goal_image)  # never an index naming an unrecorded one
            append_record(config.out, record)
            written.append(record)
            if config.gif and result.executed:  # an episode that diverged at once has no frames
                name = f"{task.split('/')[-1]}_i{instance.index:03d}_s{seed}.gif"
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
