"""Benchmark task sets: fixed instances (env id, seed, initial state, goal state, goal image) in one file per env.

An instance is made by resetting the env with its seed and running the noise-free scripted policy for one episode
(15 steps; longer for the slide, the slowest RoboDesk task, see GOAL_SEARCH_STEPS): the final state of an accepted push, or
the first solved state of a success-defined task, is the goal, so every goal is reachable, and the goal image is
rendered from it. The benchmark's push (vp2/RobosuitePush-v2) follows VP² instead: its instance starts partway along
one trajectory of the protocol's pusher, noise included, and the goal is that trajectory's last state (see
PARTWAY_STARTS for where the start lies, and why); so does RoboDesk v2 (vp2/RoboDesk-*-v2): its instance starts at the
reset and its goal is the last state of VP²'s own noisy script (VP2_SCRIPTED_GOALS). Everything derives from the suite seed, the env id and the instance index, so the same command
writes the same states and images. Files carry TASK_SET_VERSION and the env id with its -vN suffix; loading refuses a
file whose version or env no longer matches. Each instance's fingerprint names it in vp2-eval's records.
"""
from __future__ import annotations

import hashlib
import os
import zlib
from dataclasses import dataclass, field

import h5py
import numpy as np

from sim_envs.base import EPISODE_STEPS, SimulationUnstableError

TASK_SET_FORMAT = "adaworld-robot/task-set"
# 7: RobosuitePush-v2 goal images with the fork's own object textures (the states are task set 5's);
# 6: RoboDesk-*-v2 instances as VP² builds them (VP2_SCRIPTED_GOALS); 5: RobosuitePush-v2 instances whose goal the
# script reaches after the protocol's pause; 4: RobosuitePush-v2, start indices; 3: RoboDesk-*-v1 (limit-aware IK),
# scripted drawer goals
TASK_SET_VERSION = 7
READABLE_VERSIONS = (3, 4, 5, 6, 7)  # earlier files' instances stay valid ones of their envs; records name the version

ROBOSUITE = ("vp2/RobosuitePush-v2",)
LEGACY_ROBOSUITE = ("vp2/RobosuitePush-v1",)  # kept so its task file and old records still load
ROBODESK = tuple(f"vp2/RoboDesk-{name}-v1" for name in (
    "PushRed", "PushGreen", "PushBlue", "OpenSlide", "OpenDrawer", "UprightBlockOffTable", "FlatBlockOffTable"))
ROBODESK_V2 = tuple(env_id.replace("-v1", "-v2") for env_id in ROBODESK)  # the package's physics, bit for bit
METAWORLD = tuple(f"vp2/MetaWorld-{name}-v0" for name in (
    "Push", "PushWall", "ButtonPress", "ButtonPressTopdown", "ButtonPressWall"))
# suite -> {env id: instances}
SUITES: dict[str, dict[str, int]] = {
    "vp2": {**{e: 100 for e in ROBOSUITE}, **{e: 30 for e in ROBODESK}, **{e: 30 for e in METAWORLD}},
    "robosuite": {e: 100 for e in ROBOSUITE},
    "robosuite-v1": {e: 100 for e in LEGACY_ROBOSUITE},
    "robodesk": {e: 30 for e in ROBODESK},
    "robodesk-v2": {e: 30 for e in ROBODESK_V2},
    "metaworld": {e: 30 for e in METAWORLD},
}


class TaskSetError(ValueError):
    pass


@dataclass
class TaskInstance:
    env_id: str
    index: int
    seed: int
    initial_state: np.ndarray
    goal_state: np.ndarray
    goal_image: np.ndarray  # (64, 64, 3) uint8
    start_index: int = 0  # the initial state's step along the scripted trajectory whose last state is the goal
    task_set_version: int = TASK_SET_VERSION  # of the file the instance was read from

    def fingerprint(self) -> str:
        """What the instance is, as 16 hex digits: every episode record carries it, so results on a rebuilt task
        file (another script, suite seed or package) are never mixed with, or normalized by, results on the old one,
        which the task-set version alone cannot tell apart."""
        digest = hashlib.sha256(f"{self.env_id}/{self.index}/{self.seed}".encode())
        for array, dtype in ((self.initial_state, np.float64), (self.goal_state, np.float64),
                             (self.goal_image, np.uint8)):
            digest.update(np.ascontiguousarray(array, dtype=dtype).tobytes())
        return digest.hexdigest()[:16]


@dataclass
class TasksConfig:
    """Build the fixed benchmark task sets: one file of instances per env, from the noise-free scripted policy."""

    suite: str = field(default="vp2", metadata={"help": f"task suite: {', '.join(SUITES)}"})
    envs: tuple[str, ...] = field(default=(), metadata={
        "flag": "--env", "repeat": True, "help": "only these env ids of the suite (repeat --env)"})
    instances: int = field(default=0, metadata={"help": "instances per env (0: the suite's count)"})
    seed: int = field(default=0, metadata={"help": "suite seed; instance seeds derive from it and the env id"})
    max_attempts: int = field(default=400, metadata={"help": "seeds tried per instance for a usable goal"})
    out: str = field(default="tasks", metadata={"help": "folder for one task file per env"})
    progress: bool = field(default=True, metadata={"help": "show a progress bar"})


def env_options(env_id: str, task_set_version: int) -> dict:
    """What the env must be made with for a task file's goal images to be its own frames: RobosuitePush-v2 files
    before version 7 were rendered with robosuite's stock object textures."""
    if env_id == "vp2/RobosuitePush-v2" and task_set_version < 7:
        from sim_envs.robosuite_push_v2 import RobosuitePushV2Config

        return {"config": RobosuitePushV2Config(textures="stock")}
    return {}


def task_file_name(env_id: str) -> str:
    return env_id.split("/", 1)[1] + ".hdf5"


def instance_seed(suite_seed: int, env_id: str, index: int, attempt: int) -> int:
    return int(np.random.SeedSequence([suite_seed, zlib.crc32(env_id.encode()), index, attempt]).generate_state(1)[0])


# (start index, trajectory steps) of the tasks whose instances start partway along a scripted trajectory.
# The push: VP²'s goals file stores a start_index per instance and takes the goal from the trajectory's last state;
# the file is not public, so the start is inferred. The pusher's steps 1-9 bring the hand behind the object and
# steps 11-15 lower it to push height (it reaches it by step 14); VP²'s episode plans 14 actions with a 10-step
# horizon, and its simulator solves 93.5 % (its models 55-83 %). Measured here: from the end of the approach (index 9,
# goal 14 steps on) the pixel cost over a horizon prefers lifting the hand out of view to the script's own push in
# 7 of 12 trajectories, and the oracle fails; with the goal one horizon (10 steps) on, the script's push is the
# cheaper plan in 11-12 of 12 (benchmarks/push_start_index.py). So an instance starts at push height (index 14) and
# its goal is 10 scripted steps on; an instance whose start already solves its goal is skipped. VP²'s starts were
# labelled by hand (the fork's add_start_indices.py reads them from a file); our stand-in for the labeller keeps an
# instance only if the script's own remaining actions, played after the two zero actions every episode begins with,
# still reach the goal: in 10 of the first 15 oracle failures on version 4 they did not (the hand's descent onto an
# object's rim decides the push, and a 1 s pause changes its outcome; benchmarks/push_oracle_failures.py).
PARTWAY_STARTS = {"vp2/RobosuitePush-v2": (14, 24)}

# RoboDesk as VP² builds it (vp2/RoboDesk-*-v2): the start is the reset (VP²'s robodesk config: traj_start_idx 0), and
# the goal is the last state of one trajectory of VP²'s own script for the task, perturbed with the protocol's
# noise; no goal is filtered for success (the goals file is not public). (steps, noise std): 30 steps, the length
# of VP²'s run_scripted_trajectory.py, and 0.1, the lower of its two training noise levels. How often such a last
# state is itself solved, per task, beside VP²'s simulator rate (results/robodesk_v2_goal_length.md): it does not
# track that rate at any length or noise (the drawer's script never opens it, the flat block's mostly pushes it off,
# against VP²'s 77 % and 13 %), so the goals do not decide VP²'s RoboDesk rates; the success classifier in the cost
# does, and the choice of length and noise rests on VP²'s code alone.
VP2_SCRIPTED_GOALS = {env_id: (30, 0.1) for env_id in ROBODESK_V2}
PROTOCOL_PAUSE = 2  # zero actions before an episode's first planned one: the reset's and the first agent step's

# Tasks whose scripts need longer than an episode to reach success (the slide's friction slows the hand to ~4 cm
# per step): their goals are searched over this many steps.
GOAL_SEARCH_STEPS = {"vp2/RoboDesk-OpenSlide-v1": 2 * EPISODE_STEPS}


def scripted_run(env, policy, seed: int, index: int, steps: int):
    """The noise-free scripted run an instance is made from: reset with the seed, then up to ``steps`` scripted
    steps, ending at the first solved state of a success-defined task. Yields (observation, action) after the
    reset (action None) and after every step; the env holds the matching state at each yield."""
    observation, _ = env.reset(seed=seed)
    policy.reset(env, np.random.default_rng(seed), index)
    yield observation, None
    for _ in range(steps):
        action = np.asarray(policy.act(env, observation), dtype=np.float32)
        observation, *_ = env.step(action)
        yield observation, action
        if not env.unwrapped.goal_conditioned and env.unwrapped.success():
            return


def make_instance(env, policy, env_id: str, suite_seed: int, index: int, max_attempts: int) -> TaskInstance:
    """The first seed whose scripted run gives a usable goal. Goal-conditioned tasks (robosuite push) take the final
    state if the policy accepts the push; success-defined tasks take the first solved state, so the goal image
    always shows the task solved (a button can be pressed and spring back before the episode ends)."""
    unwrapped = env.unwrapped
    if env_id in VP2_SCRIPTED_GOALS:
        return vp2_scripted_instance(env, env_id, suite_seed, index, max_attempts)
    start_index, steps = PARTWAY_STARTS.get(env_id, (0, GOAL_SEARCH_STEPS.get(env_id, EPISODE_STEPS)))
    for attempt in range(max_attempts):
        seed = instance_seed(suite_seed, env_id, index, attempt)
        run = scripted_run(env, policy, seed, index, steps)
        next(run)
        reset_state = initial = unwrapped.get_state()
        remaining = []  # the script's actions after the start
        try:
            for step, (_, action) in enumerate(run, start=1):
                if step > start_index:
                    remaining.append(action)
                if step == start_index:
                    initial = unwrapped.get_state()
        except SimulationUnstableError:
            continue  # never a goal: try the next seed
        usable = policy.accept(env, reset_state) if unwrapped.goal_conditioned else unwrapped.success()
        if usable and start_index:  # partway: the start must not already solve the goal
            usable = not unwrapped.success(initial)  # the goal (this state) is not within reach of the start's
        if usable:
            goal, goal_image = unwrapped.get_state(), env.render()
            if start_index and not reached_after_pause(unwrapped, initial, goal, remaining):
                continue
            return TaskInstance(env_id, index, seed, initial, goal, goal_image, start_index)
    raise TaskSetError(f"{env_id} instance {index}: the scripted policy found no usable goal in {max_attempts} seeds")


def vp2_scripted_instance(env, env_id: str, suite_seed: int, index: int, max_attempts: int) -> TaskInstance:
    """Start at the reset; goal = the last state of VP²'s noisy script after VP2_SCRIPTED_GOALS steps. A seed whose
    simulation goes unstable is redrawn."""
    from data_gen.policies import NoiseConfig, make_policy

    steps, noise = VP2_SCRIPTED_GOALS[env_id]
    unwrapped = env.unwrapped
    for attempt in range(max_attempts):
        seed = instance_seed(suite_seed, env_id, index, attempt)
        policy = make_policy("scripted", env_id, NoiseConfig(std=noise))
        observation, _ = env.reset(seed=seed)
        initial = unwrapped.get_state()
        policy.reset(env, np.random.default_rng(seed), index)
        try:
            for _ in range(steps):
                observation = unwrapped.step(policy.act(env, observation))[0]
        except SimulationUnstableError:
            continue
        return TaskInstance(env_id, index, seed, initial, unwrapped.get_state(), unwrapped.render(), 0)
    raise TaskSetError(f"{env_id} instance {index}: every one of {max_attempts} seeds went unstable")


def reached_after_pause(env, initial: np.ndarray, goal: np.ndarray, remaining: list[np.ndarray]) -> bool:
    """Whether the script's remaining actions, played from the start after the protocol's zero actions, solve the
    goal at some step (as an episode counts success)."""
    env.set_state(initial)
    zero = np.zeros(env.action_space.shape, np.float32)
    try:
        for action in [zero] * PROTOCOL_PAUSE + list(remaining):
            env.step(np.asarray(action, np.float32))
            if env.success(goal):
                return True
    except SimulationUnstableError:
        return False
    return False


def write_task_file(path: str, env_id: str, instances: list[TaskInstance], suite_seed: int) -> None:
    from importlib.metadata import version

    tmp = path + ".tmp"
    with h5py.File(tmp, "w") as f:
        f.attrs.update({"format": TASK_SET_FORMAT, "task_set_version": TASK_SET_VERSION, "env_id": env_id,
                        "suite_seed": suite_seed, "package_version": version("adaworld-robot")})
        f["seeds"] = np.array([i.seed for i in instances], dtype=np.int64)
        f["initial_states"] = np.stack([i.initial_state for i in instances])
        f["goal_states"] = np.stack([i.goal_state for i in instances])
        f["start_indices"] = np.array([i.start_index for i in instances], dtype=np.int64)
        f.create_dataset("goal_images", data=np.stack([i.goal_image for i in instances]), compression="gzip",
                         compression_opts=9, shuffle=True, chunks=(1, 64, 64, 3))
    os.replace(tmp, path)


def build_tasks(config: TasksConfig) -> list[str]:
    from tqdm import tqdm

    import sim_envs
    from data_gen.policies import NoiseConfig, make_policy

    if config.suite not in SUITES:
        raise ValueError(f"unknown suite {config.suite!r}; valid choices: {', '.join(SUITES)}")
    suite = SUITES[config.suite]
    for env_id in config.envs:
        if env_id not in suite:
            raise ValueError(f"env {env_id!r} is not in suite {config.suite!r}; valid choices: {', '.join(suite)}")
    if config.instances < 0:
        raise ValueError(f"instances must be >= 0, got {config.instances}")
    os.makedirs(config.out, exist_ok=True)
    written = []
    for env_id in config.envs or tuple(suite):
        count = config.instances or suite[env_id]
        env = sim_envs.make(env_id)
        policy = make_policy("scripted", env_id, NoiseConfig())
        progress = tqdm(range(count), desc=env_id, unit="task", disable=not config.progress, mininterval=1.0)
        instances = [make_instance(env, policy, env_id, config.seed, i, config.max_attempts) for i in progress]
        env.close()
        path = os.path.join(config.out, task_file_name(env_id))
        write_task_file(path, env_id, instances, config.seed)
        written.append(path)
        print(f"wrote {path} ({count} instances)")
    return written


def is_task_file(path: str) -> bool:
    try:
        with h5py.File(path, "r") as f:
            return f.attrs.get("format") == TASK_SET_FORMAT
    except OSError:
        return False


def load_task_file(path: str) -> list[TaskInstance]:
    """Instances of one task file; refuses other versions, unknown envs and state sizes the env no longer has."""
    import sim_envs

    if not os.path.exists(path):
        raise TaskSetError(f"{path}: no such task file (build it with: data-gen tasks --out {os.path.dirname(path)})")
    try:
        f = h5py.File(path, "r")
    except OSError:
        raise TaskSetError(f"{path}: not a readable HDF5 task file") from None
    with f:
        if f.attrs.get("format") != TASK_SET_FORMAT:
            raise TaskSetError(f"{path}: not a task-set file (no '{TASK_SET_FORMAT}' format attribute)")
        version = int(f.attrs["task_set_version"])
        if version not in READABLE_VERSIONS:
            raise TaskSetError(f"{path}: task-set version {version}, this package reads "
                               f"{', '.join(map(str, READABLE_VERSIONS))}; rebuild it with data-gen tasks")
        env_id = str(f.attrs["env_id"])
        if env_id not in (*sim_envs.ENV_IDS, *sim_envs.CANDIDATE_ENV_IDS):
            family = env_id.rsplit("-v", 1)[0]
            current = [e for e in sim_envs.ENV_IDS if e.rsplit("-v", 1)[0] == family]
            raise TaskSetError(f"{path}: made for {env_id}, which is no longer registered"
                               + (f" (now {current[0]}); rebuild it with data-gen tasks" if current else ""))
        seeds = f["seeds"][()]
        initial, goal, images = f["initial_states"][()], f["goal_states"][()], f["goal_images"][()]
        starts = f["start_indices"][()] if "start_indices" in f else np.zeros(len(seeds), np.int64)
    return [TaskInstance(env_id, i, int(seeds[i]), initial[i], goal[i], images[i], int(starts[i]), version)
            for i in range(len(seeds))]


def preview_sheet(path: str, max_instances: int = 16) -> np.ndarray:
    """A grid with, per instance, the initial image beside the goal image."""
    import sim_envs

    instances = load_task_file(path)[:max_instances]
    env = sim_envs.make(instances[0].env_id)
    pairs = []
    for instance in instances:
        env.reset(seed=instance.seed)
        env.unwrapped.set_state(instance.initial_state)
        pairs.append(np.concatenate([env.render(), instance.goal_image, np.full((64, 4, 3), 255, np.uint8)], axis=1))
    env.close()
    columns = 4
    rows = -(-len(pairs) // columns)
    sheet = np.full((rows * 68, columns * pairs[0].shape[1], 3), 255, np.uint8)
    for i, pair in enumerate(pairs):
        r, c = divmod(i, columns)
        sheet[r * 68:r * 68 + 64, c * pair.shape[1]:(c + 1) * pair.shape[1]] = pair
    return sheet
