"""``data-gen collect``: scripted, perturbed or random trajectories, collected in parallel into one dataset file.

Every episode's seeds derive from (run seed, episode index, attempt) alone, so the same command writes the same
content whatever the worker count, and a resumed run continues exactly where the killed one stopped, once the
earliest stored episode of each env has replayed bit for bit (an env changed since would mix two envs in one file).
"""
from __future__ import annotations

import json
import os
import shutil
import sys
import time
from collections import OrderedDict
from dataclasses import asdict, dataclass, field
from functools import partial

import numpy as np

from data_gen import dataset
from data_gen.policies import NoiseConfig
from sim_envs import parallel
from sim_envs.base import SimulationUnstableError
from sim_envs.files import OutputLock, check_free_space, free_bytes, is_disk_full, human_bytes

RUN_FILE = "run.json"
# Fields that define a collection's content: a resume must match them exactly.
CONTENT_FIELDS = ("envs", "policy", "mix", "episodes", "steps", "noise", "noise_beta", "seed", "max_attempts")


@dataclass
class CollectConfig:
    """Collect scripted, perturbed or random trajectories in parallel into one robomimic-style HDF5 file."""

    envs: tuple[str, ...] = field(default=("vp2/RobosuitePush-v1",), metadata={
        "flag": "--env", "repeat": True, "help": "env id; repeat --env to alternate several envs episode by episode"})
    policy: str = field(default="scripted", metadata={"help": "scripted, random or biased"})
    mix: str = field(default="", metadata={
        "help": "a named mix of envs and policies (e.g. pretrain) instead of --env/--policy"})
    episodes: int = field(default=100, metadata={"help": "trajectories to keep"})
    steps: int = field(default=30, metadata={"help": "actions per trajectory"})
    noise: float = field(default=0.0, metadata={"help": "std of the Gaussian action noise, in action units"})
    noise_beta: float = field(default=0.5, metadata={"help": "time correlation of the noise (0: independent)"})
    seed: int = field(default=0, metadata={"help": "run seed; every episode's seeds derive from it"})
    workers: int = field(default=2, metadata={
        "help": "worker processes (spawned; 1 collects in this process); with --backend ray and no --address, the "
                "CPUs of the Ray instance started here"})
    backend: str = field(default="local", metadata={"help": "local (a spawn pool) or ray (Ray tasks)"})
    address: str = field(default="", metadata={"help": "Ray cluster to join (auto: this machine's); default: start one"})
    max_attempts: int = field(default=50, metadata={
        "help": "tries per episode slot before giving up when the policy rejects its trajectories"})
    out: str = field(default="data/trajectories.hdf5", metadata={"help": "output HDF5 file"})
    resume: bool = field(default=False, metadata={"help": "finish an interrupted run of the same command"})
    overwrite: bool = field(default=False, metadata={"help": "replace an existing output file"})
    progress: bool = field(default=True, metadata={"help": "show a progress bar"})


class CollectError(RuntimeError):
    pass


def episode_seeds(run_seed: int, index: int, attempt: int) -> tuple[int, int]:
    """(env reset seed, policy generator seed) of one attempt at one episode slot."""
    reset_seed, policy_seed = np.random.SeedSequence([run_seed, index, attempt]).generate_state(2)
    return int(reset_seed), int(policy_seed)


def source_for_episode(config: CollectConfig, index: int) -> tuple[str, str]:
    """(env id, policy) of one episode slot: --env ids alternate, or the mix draws from its weighted sources."""
    if config.mix:
        from data_gen.mixes import resolve_mix, source_for_episode as mix_source

        return mix_source(resolve_mix(config.mix), config.seed, index)
    return config.envs[index % len(config.envs)], config.policy


def validate(config: CollectConfig) -> None:
    import sim_envs
    from data_gen.policies import make_policy

    if config.mix:
        from data_gen.mixes import resolve_mix

        sources = [(env_id, policy) for envs, policy, _ in resolve_mix(config.mix) for env_id in envs]
    else:
        if not config.envs:
            raise ValueError("envs: give at least one env id")
        sources = [(env_id, config.policy) for env_id in config.envs]
    for env_id, policy in sources:
        sim_envs.registry.check_env_id(env_id)
        make_policy(policy, env_id, NoiseConfig(config.noise, config.noise_beta))
    parallel.check_backend(config.backend)
    for name in ("episodes", "steps", "workers", "max_attempts"):
        if getattr(config, name) <= 0:
            raise ValueError(f"{name} must be > 0, got {getattr(config, name)}")
    if config.noise < 0 or not 0 <= config.noise_beta < 1:
        raise ValueError(f"noise must be >= 0 and noise_beta in [0, 1), got {config.noise}, {config.noise_beta}")
    if config.resume and config.overwrite:
        raise ValueError("resume and overwrite exclude each other")
    directory = os.path.dirname(os.path.abspath(config.out)) or "."
    try:
        os.makedirs(directory, exist_ok=True)
    except OSError as error:
        raise ValueError(f"out: cannot create {directory} ({error.strerror})") from None
    if not os.access(directory, os.W_OK):
        raise ValueError(f"out: cannot write to {directory}")


# --- one episode, in whichever process runs it ------------------------------------------------------------------
_WORKER_ENVS: "OrderedDict[str, object]" = OrderedDict()
MAX_OPEN_ENVS = 6  # per process: a mixed corpus spans ~100 envs, each with its own scene and GL context


def _env(env_id: str):
    """The process's env for ``env_id``, built once; the least recently used one is closed past MAX_OPEN_ENVS."""
    import sim_envs

    if env_id in _WORKER_ENVS:
        _WORKER_ENVS.move_to_end(env_id)
    else:
        if len(_WORKER_ENVS) >= MAX_OPEN_ENVS:
            _, oldest = _WORKER_ENVS.popitem(last=False)
            oldest.close()
        _WORKER_ENVS[env_id] = sim_envs.make(env_id)
    return _WORKER_ENVS[env_id]


def collect_episode(config: CollectConfig, index: int) -> dataset.Episode:
    """Run attempts at slot ``index`` until the policy accepts one; the trajectory and its seeds."""
    from data_gen.policies import make_policy

    env_id, policy_name = source_for_episode(config, index)
    env = _env(env_id)
    policy = make_policy(policy_name, env_id, NoiseConfig(config.noise, config.noise_beta))
    for attempt in range(config.max_attempts):
        reset_seed, policy_seed = episode_seeds(config.seed, index, attempt)
        observation, _ = env.reset(seed=reset_seed)
        policy.reset(env, np.random.default_rng(policy_seed), index)
        initial = env.unwrapped.get_state()
        actions, states, images, observation_states = [], [initial], [observation["image"]], [observation["state"]]
        solved, unstable = False, False
        for _ in range(config.steps):
            action = np.asarray(policy.act(env, observation), dtype=np.float32)
            try:
                observation, *_ = env.step(action)
            except SimulationUnstableError:
                unstable = True  # MuJoCo reset the scene mid-episode: retry this slot with the next attempt's seeds
                break
            actions.append(action)
            states.append(env.unwrapped.get_state())
            images.append(observation["image"])
            observation_states.append(observation["state"])
            solved = solved or (not env.unwrapped.goal_conditioned and env.unwrapped.success())
        if not unstable and policy.accept(env, initial):
            return dataset.Episode(env_id, index, reset_seed, np.stack(actions), np.stack(states), np.stack(images),
                                   np.stack(observation_states), attempts=attempt + 1, solved=bool(solved),
                                   policy=policy_name)
    raise CollectError(f"episode {index} ({env_id}): the policy rejected all {config.max_attempts} attempts "
                       f"(last reset seed {reset_seed})")


def _collect_reporting_failure(config: CollectConfig, index: int) -> dataset.Episode | CollectError:
    """The episode, or the error that names its slot and seed (returned, so the other episodes carry on)."""
    try:
        return collect_episode(config, index)
    except CollectError as error:
        return error
    except Exception as error:
        reset_seed, _ = episode_seeds(config.seed, index, 0)
        return CollectError(f"episode {index} (first reset seed {reset_seed}) failed: "
                            f"{error.__class__.__name__}: {error}")


# --- the run -----------------------------------------------------------------------------------------------------
def _content(config: CollectConfig) -> dict:
    values = asdict(config)
    if config.mix:  # the mix names the envs and policies; --env/--policy (and their defaults) are unused
        values["envs"], values["policy"] = None, None
    return {name: list(values[name]) if isinstance(values[name], tuple) else values[name] for name in CONTENT_FIELDS}


def _prepare_output(config: CollectConfig, parts_dir: str) -> bool:
    """Check --resume/--overwrite against what is on disk; True when the output is already complete."""
    content = _content(config)
    if os.path.isdir(parts_dir) and not any(name == RUN_FILE or name.endswith(".hdf5") and not name.startswith(".tmp-")
                                            for name in os.listdir(parts_dir)):
        # no run record and no shard: a finished merge killed before removing its folder, or a start that failed
        # before its run record was in place (a full disk): nothing to resume there
        shutil.rmtree(parts_dir)
    if os.path.exists(config.out) and not os.path.isdir(parts_dir):
        if config.overwrite:
            os.unlink(config.out)
        elif config.resume:
            dataset.remove_stale_temporaries(None, config.out)  # a merge killed before its rename left one
            with dataset.open_dataset(config.out) as f:
                recorded = dataset.file_attributes(f).get("collection", {})
            _check_same_content(recorded, content, config.out)
            return True
        else:
            raise ValueError(f"out: {config.out} exists; pass --resume to finish it or --overwrite to replace it")
    if os.path.isdir(parts_dir):
        if config.overwrite:
            shutil.rmtree(parts_dir)
        elif not config.resume:
            raise ValueError(f"out: an interrupted run of {config.out} is in {parts_dir}; pass --resume to finish it "
                             "or --overwrite to start again")
        else:
            run_file = os.path.join(parts_dir, RUN_FILE)
            try:
                with open(run_file) as f:
                    recorded = json.load(f)
            except (OSError, json.JSONDecodeError) as error:
                raise dataset.DatasetError(f"{run_file}: unreadable run record ({error})") from None
            _check_same_content(recorded, content, parts_dir)
            dataset.remove_stale_temporaries(parts_dir, config.out)
            return False
    os.makedirs(parts_dir)
    tmp = os.path.join(parts_dir, RUN_FILE + ".tmp")
    try:
        with open(tmp, "w") as f:
            json.dump(content, f, indent=1)
        os.replace(tmp, os.path.join(parts_dir, RUN_FILE))
    except OSError as error:
        shutil.rmtree(parts_dir)  # nothing collected yet: the next start begins afresh
        if is_disk_full(error):
            raise dataset.DiskFullError(f"{tmp}: the disk is full before the first episode; free some space and "
                                        "rerun the same command") from None
        raise
    return False


def _check_same_content(recorded: dict, content: dict, where: str) -> None:
    differing = [name for name in CONTENT_FIELDS if recorded.get(name) != content[name]]
    if differing:
        details = ", ".join(f"{name}: {recorded.get(name)!r} there, {content[name]!r} now" for name in differing)
        raise ValueError(f"resume: {where} was collected with other settings ({details})")


def file_attributes(config: CollectConfig, command_line: str) -> dict:
    from importlib.metadata import version

    import sim_envs

    env_ids = sorted({source_for_episode(config, i)[0] for i in range(config.episodes)})
    policies = sorted({source_for_episode(config, i)[1] for i in range(config.episodes)})
    attributes = {
        "collection": _content(config),
        "env_ids": env_ids,
        "env_versions": {env_id: env_id.rsplit("-v", 1)[1] if "-v" in env_id else "" for env_id in env_ids},
        "policy": policies[0] if len(policies) == 1 else policies,
        "noise": config.noise,
        "noise_beta": config.noise_beta,
        "seed": config.seed,
        "steps": config.steps,
        "package_version": version("adaworld-robot"),
        "gl_backend": sim_envs.GL_BACKEND.name,
        "command_line": command_line,
        "created_unix": int(time.time()),
    }
    if config.mix:
        from data_gen.mixes import mix_record

        attributes["mix"] = mix_record(config.mix)
    return attributes


def collect(config: CollectConfig, command_line: str | None = None) -> str:
    """Collect (or finish collecting) ``config.out``; ``command_line`` is recorded in the file."""
    validate(config)
    with OutputLock(config.out, "data-gen collect", "wait for it to end, or give this run another --out",
                    dataset.DatasetError):
        return _collect_locked(config, command_line)


def shard_room(config: CollectConfig) -> int:
    """An upper bound on one episode's shard: its frames uncompressed, and a margin for states and actions."""
    return (config.steps + 1) * 64 * 64 * 3 + 2**18


def _collect_locked(config: CollectConfig, command_line: str | None) -> str:
    parts_dir = config.out + ".parts"
    folder = os.path.dirname(os.path.abspath(config.out))
    if _prepare_output(config, parts_dir):
        print(f"{config.out} is already complete ({config.episodes} episodes)")
        return config.out
    done = dataset.finished_indices(parts_dir)
    if done and len(done) < config.episodes:
        check_stored_episodes_replay(config, parts_dir, done)
    if len(done) < config.episodes:
        check_free_space(folder, shard_room(config), "one episode's shard")
    attributes = file_attributes(config, command_line or " ".join(sys.argv))
    # Grouped by env, so each worker builds few scenes; the content does not depend on the order.
    todo = sorted((i for i in range(config.episodes) if i not in done), key=lambda i: (source_for_episode(config, i), i))
    failures = _run_episodes(config, parts_dir, todo, already_done=len(done))
    if failures:
        for message in failures:
            print(f"data-gen: {message}", file=sys.stderr)
        raise CollectError(f"{len(failures)} episode(s) failed; the {config.episodes - len(failures)} others are kept "
                           f"in {parts_dir}; rerun with --resume to retry the failed ones")
    needed = dataset.merge_room(parts_dir, config.episodes)
    if free_bytes(folder) < needed:
        raise dataset.DiskFullError(f"out: {folder} has {human_bytes(free_bytes(folder))} free; merging the "
                                    f"{config.episodes} shards into {config.out} needs about {human_bytes(needed)}; "
                                    f"they are kept in {parts_dir}; free some space and rerun with --resume")
    dataset.merge_shards(parts_dir, config.out, config.episodes, attributes)
    return config.out


def check_stored_episodes_replay(config: CollectConfig, parts_dir: str, done: set[int]) -> None:
    """Before a resume adds episodes: the earliest stored episode of each env, played again in the workers, must come
    out bit for bit as stored. Otherwise the env changed (its dynamics, look or reset) since those shards were written,
    and the file would mix two envs' episodes."""
    earliest: dict[str, int] = {}
    for index in sorted(done):
        earliest.setdefault(source_for_episode(config, index)[0], index)
    env_of = {index: env_id for env_id, index in earliest.items()}
    results = parallel.imap_unordered(partial(_collect_reporting_failure, config), sorted(env_of),
                                      config.backend, config.workers, config.address)
    changed = []
    try:
        for index, episode in results:
            stored = dataset.read_shard(parts_dir, index)
            same = isinstance(episode, dataset.Episode) and all(
                np.array_equal(getattr(episode, name), stored[name]) for name in ("actions", "states", "images"))
            if not same:
                changed.append(f"episode {index} ({env_of[index]})")
    finally:
        results.close()
    if changed:
        raise ValueError(f"resume: {parts_dir} holds episodes the env no longer plays the same way "
                         f"({', '.join(sorted(changed))}): the env changed since they were collected; "
                         "pass --overwrite to collect them all again")


def _run_episodes(config: CollectConfig, parts_dir: str, todo: list[int], already_done: int) -> list[str]:
    """Workers collect, this process writes each finished episode's shard (so Ray workers on other machines need
    no shared disk)."""
    from tqdm import tqdm

    bar = tqdm(total=config.episodes, initial=already_done, unit="ep", desc="collecting", disable=not config.progress,
               dynamic_ncols=True, smoothing=0.05, mininterval=1.0)
    failures: list[str] = []
    results = parallel.imap_unordered(partial(_collect_reporting_failure, config), todo, config.backend,
                                      config.workers, config.address)
    try:
        for index, episode in results:
            if isinstance(episode, CollectError):  # the slot stays missing; the others carry on
                failures.append(str(episode))
            elif isinstance(episode, parallel.WorkerDied):
                reset_seed, _ = episode_seeds(config.seed, index, 0)
                failures.append(f"episode {index} (first reset seed {reset_seed}): {episode.reason}")
            else:
                dataset.write_shard(parts_dir, episode)
            bar.update(1)
    finally:
        results.close()
        bar.close()
    return failures
