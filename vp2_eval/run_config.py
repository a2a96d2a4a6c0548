"""What ``vp2-eval run`` is asked to do (``RunConfig``, each field's help its ``--flag``'s), checked before any
work: ``validate`` names the bad field and its valid choices, and returns the tasks to run.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field

from vp2_eval.suites import DEFAULT_TASKS_DIR, SUITES, resolve_tasks

BUILTIN_MODELS = ("simulator", "random")  # the rest come from packages, as entry points (vp2-eval models)
PLANNERS = ("mppi", "cem")
EARLIER_FIRST_NOISE_SCALE = 0.5  # MPPI's first noise step before 2026-12-15, (1-β)·σ (VP²'s sampler: 1)
COSTS = ("protocol", "pixel_sse", "true_success")
ORDERS = ("instance", "task")
PRECISIONS = ("auto", "fp32", "bf16")

@dataclass(frozen=True)
class RunConfig:
    """Plan with a model on the benchmark's fixed task instances and append one JSON line per episode."""

    model: str = field(default="simulator", metadata={
        "help": f"{', '.join(BUILTIN_MODELS)}, an installed model (vp2-eval models: adaworld, action-agnostic, ...), "
                "package.module:Class, or vp2:package.module:Class (a model of VP²'s own interface)"})
    checkpoint: str = field(default="", metadata={
        "help": "the model's checkpoint: a file, a folder or nothing, passed to the model as given (adaworld and its "
                "conditions: an adapted checkpoint, or a folder of them per action space)"})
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
                "(and resumes: an oracle's with --oracle-start current) results of this package before 2026-12-15"})
    cost: str = field(default="protocol", metadata={
        "help": "protocol (pixel SSE; RoboDesk adds its task's success classifier), pixel_sse, or true_success "
                "(the oracle only: RoboDesk's classifier replaced by the simulator's own success of each frame)"})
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
    oracle_start: str = field(default="replay", metadata={
        "help": "where the simulator oracle's samples start: replay (as VP²'s simulator model: one step back, a zero "
                "action, the last action again, then the plan) or current (the exact current state)"})
    stop_at_success: bool = field(default=False, metadata={
        "help": "end each episode at its first solved state: the same success (it counts at any step), less time; "
                "the final score is then that state's"})
    cooperate: bool = field(default=False, metadata={
        "help": "join the other --cooperate runs on this --out (processes here, or machines sharing the disk): each "
                "claims episodes none has claimed, so together they play every episode once; without it a second "
                "run on the same --out refuses"})
    progress: bool = field(default=True, metadata={"help": "show a progress bar"})


def env_kwargs(config: RunConfig, task: str, task_set_version: int | None = None) -> dict:
    """What the task's env is made with: a RoboDesk env takes the run's scoring; an older task file may need the env
    it was rendered with (data_gen.task_sets.env_options)."""
    from data_gen.task_sets import TASK_SET_VERSION, env_options

    kwargs = {"scoring": config.robodesk_scoring} if "RoboDesk" in task else {}
    return {**kwargs, **env_options(task, task_set_version or TASK_SET_VERSION)}


def oracle_start_of(config: RunConfig) -> str:
    """The start a record names: the oracle's (replay or current); "" for every other model."""
    return config.oracle_start if config.model == "simulator" else ""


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
    if config.cost == "true_success" and config.model != "simulator":
        raise ValueError(f"cost: true_success reads each predicted frame's simulator state, so only --model "
                         f"simulator plans with it; got --model {config.model}")
    if not config.seeds:
        raise ValueError("seeds: give at least one seed")
    if config.order not in ORDERS:
        raise ValueError(f"order: unknown {config.order!r}; valid choices: {', '.join(ORDERS)}")
    from sim_envs import parallel

    parallel.check_backend(config.backend)
    if config.cooperate and config.backend != "local":
        raise ValueError(f"cooperate: only with --backend local (each worker is one process); got {config.backend!r}")
    if config.precision not in PRECISIONS:
        raise ValueError(f"precision: unknown {config.precision!r}; valid choices: {', '.join(PRECISIONS)}")
    from sim_envs.robodesk import SCORINGS

    if config.robodesk_scoring not in SCORINGS:
        raise ValueError(f"robodesk-scoring: unknown {config.robodesk_scoring!r}; valid choices: {', '.join(SCORINGS)}")
    from vp2_eval.models import SIMULATOR_STARTS

    if config.oracle_start not in SIMULATOR_STARTS:
        raise ValueError(f"oracle-start: unknown {config.oracle_start!r}; valid choices: {', '.join(SIMULATOR_STARTS)}")
    for name in ("samples", "first_instances", "sampling_steps"):
        if getattr(config, name) < 0:
            raise ValueError(f"{name} must be >= 0, got {getattr(config, name)}")
    if config.workers < 1:
        raise ValueError(f"workers must be >= 1, got {config.workers}")
    tasks = resolve_tasks(config.suite)
    if config.cost == "protocol" and config.model != "random":  # every classifier the run will need, before any work
        from vp2_eval.classifier import classifier_path

        missing = [t for t in tasks if "RoboDesk" in t and not os.path.exists(classifier_path(config.tasks_dir, t))]
        if missing:
            raise ValueError(f"cost: no success classifier for {', '.join(missing)} in "
                             f"{os.path.join(config.tasks_dir, 'classifiers')} (the protocol's RoboDesk cost needs "
                             "one per task); train it with: vp2-eval train-classifier --task <task> --data <data-gen "
                             "RoboDesk dataset>, or plan with --cost true_success (the oracle) or --cost pixel_sse")
    return tasks
