"""Planning models behind one interface, ``predict(context_frames, actions) -> frames`` on batched arrays.

context (B, T, 64, 64, 3) in [0, 1]; actions (B, N, A) with actions[:, 0] the action already taken between the last
two context frames; returns (B, N, 64, 64, 3) in [0, 1], frame i the one after action i (frame 0 is the current
frame). A model that needs the simulator's state (the oracle) also has ``sync(state, previous_state)``, called
before each plan with the current state and the one before the last action.
"""
from __future__ import annotations

import multiprocessing
import os

import numpy as np

_WORKER_ENV = None


def _worker_init(env_id: str, parent_pid: int | None = None, env_kwargs: dict | None = None) -> None:
    global _WORKER_ENV
    import sim_envs
    from sim_envs.parallel import die_with_parent
    from vp2_eval.memory import keep_freed_memory

    if parent_pid is not None:
        die_with_parent(parent_pid)  # a killed evaluation takes its workers with it

    keep_freed_memory()  # every call's frames again (see vp2_eval.memory)
    _close_worker_env()
    _WORKER_ENV = sim_envs.make(env_id, **(env_kwargs or {})).unwrapped


def _close_worker_env() -> None:
    """Close the in-process env explicitly: under OSMesa, a GL context freed later by the garbage collector breaks
    the context current at that moment (the next env's frames came back as garbage)."""
    global _WORKER_ENV
    if _WORKER_ENV is not None:
        _WORKER_ENV.close()
        _WORKER_ENV = None


def play_sequences(env, state: np.ndarray, actions: np.ndarray, goal_state: np.ndarray | None = None,
                   judge: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Restore ``state`` before each sequence and render the frames it leads to: (S, N, A) -> frames
    (S, N, H, W, 3) uint8, and the task's score and success at each of those frames, (S, N) each, judged from
    simulator state (against ``goal_state`` where the task is a goal arrangement: NaN and False without it, or
    when ``judge`` is off: planning needs only the frames)."""
    from sim_envs.base import SimulationUnstableError

    frames = np.empty((len(actions), actions.shape[1], 64, 64, 3), np.uint8)
    scores = np.full(actions.shape[:2], np.nan)
    solved = np.zeros(actions.shape[:2], bool)
    judged = judge and (goal_state is not None or not env.goal_conditioned)

    def judge(s: int, t: int) -> None:
        if judged:  # microseconds: positions read from the state
            scores[s, t], solved[s, t] = env.score(goal_state), env.success(goal_state)

    for s, sequence in enumerate(actions):
        env.set_state(state)
        frames[s, 0] = env.render() if s == 0 else frames[0, 0]  # every sequence starts from the same frame
        judge(s, 0)
        for t in range(1, actions.shape[1]):
            try:
                frames[s, t] = env.step(sequence[t].astype(np.float32))[0]["image"]
            except SimulationUnstableError:  # a diverging sample: its frames stop changing where it diverged
                frames[s, t:], scores[s, t:], solved[s, t:] = frames[s, t - 1], scores[s, t - 1], False
                break
            judge(s, t)
    return frames, scores, solved


def _play_in_worker(state: np.ndarray, actions: np.ndarray, goal_state: np.ndarray | None, judge: bool):
    return play_sequences(_WORKER_ENV, state, actions, goal_state, judge)


def _advance_in_worker(state: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """The state ``actions`` lead to from ``state``."""
    _WORKER_ENV.set_state(state)
    for action in actions:
        _WORKER_ENV.step(np.asarray(action, np.float32))
    return _WORKER_ENV.get_state()


SIMULATOR_STARTS = ("replay", "current")  # where the oracle's samples start; the first is VP²'s


class SimulatorModel:
    """The ground-truth oracle: every sampled sequence is played in the simulator, the batch split across spawned
    worker processes (a process that rendered must not fork).

    ``start`` "replay" plays as VP²'s simulator model does (s-tian/vp2 ``models/simulator_model.py``): each sample
    starts one step back, at the state before the last action, plays one zero action, replays the last action, then
    the plan, so its frame 0 is a paused copy of the present. "current" plays from the exact current state. Without
    a previous state (``sync(state)`` alone) both play from the current state."""

    def __init__(self, env_id: str, workers: int = 2, env_kwargs: dict | None = None, start: str = "replay"):
        if start not in SIMULATOR_STARTS:
            raise ValueError(f"oracle-start: unknown {start!r}; valid choices: {', '.join(SIMULATOR_STARTS)}")
        self.env_id, self.workers, self.start = env_id, workers, start
        self._state: np.ndarray | None = None
        self._previous_state: np.ndarray | None = None
        self.judge_success = False  # predict also keeps each frame's success (last_successes), for TrueSuccessCost
        self.last_successes: np.ndarray | None = None
        if workers > 1:
            self._pool = multiprocessing.get_context("spawn").Pool(workers, _worker_init,
                                                                   (env_id, os.getpid(), env_kwargs))
        else:
            _worker_init(env_id, None, env_kwargs)
            self._pool = None

    def sync(self, state: np.ndarray, previous_state: np.ndarray | None = None) -> None:
        self._state = np.asarray(state, dtype=np.float64).copy()
        self._previous_state = None if previous_state is None else np.asarray(previous_state, np.float64).copy()

    def predict(self, context_frames: np.ndarray, actions: np.ndarray) -> np.ndarray:
        start = None
        if self.start == "replay" and self._previous_state is not None:
            # the zero action and the last action again are the same for every sample: played once, in one worker
            lead = np.stack([np.zeros(actions.shape[2]), actions[0, 0]])
            start = (_advance_in_worker(self._previous_state, lead) if self._pool is None
                     else self._pool.apply(_advance_in_worker, (self._previous_state, lead)))
        frames, _, solved = self.play(actions, judge=self.judge_success, state=start)
        self.last_successes = solved if self.judge_success else None
        return frames.astype(np.float32) / 255.0

    def play(self, actions: np.ndarray, goal_state: np.ndarray | None = None, judge: bool = True,
             state: np.ndarray | None = None):
        """Every sequence played from ``state`` (default: the synced state): frames (S, N, H, W, 3) uint8, scores and
        successes (S, N)."""
        if self._state is None:
            raise RuntimeError("SimulatorModel.predict before sync(state): the oracle plays from the env's state")
        state = self._state if state is None else state
        if self._pool is None:
            return _play_in_worker(state, actions, goal_state, judge)
        chunks = np.array_split(actions, self.workers)
        parts = self._pool.starmap(_play_in_worker, [(state, c, goal_state, judge) for c in chunks])
        return tuple(np.concatenate(arrays) for arrays in zip(*parts))

    def close(self) -> None:
        if self._pool is not None:
            self._pool.terminate()
            self._pool = None
        else:
            _close_worker_env()


# run options a model's constructor may take by keyword (vp2-eval passes those its signature names), and their
# "not set" values: a set option that the model does not take is refused
MODEL_OPTIONS = {"threads": None, "sampling_steps": None, "precision": "auto"}


def load_user_model(spec: str, env_id: str, action_dim: int, checkpoint: str | None, options: dict | None = None,
                    name: str | None = None):
    """``my_pkg.module:MyModel``: the class is called as MyModel(env_id=..., action_dim=..., checkpoint=...), plus
    each of ``options`` (MODEL_OPTIONS) that its signature names, and must have ``predict(context_frames, actions)
    -> frames`` (see vp2_eval.api). ``name`` labels errors (the registered name, else the spec)."""
    name = name or spec
    factory = _import_factory(spec)
    attribute = spec.partition(":")[2]
    kwargs = dict(env_id=env_id, action_dim=action_dim, checkpoint=checkpoint)
    kwargs.update(_options_taken(factory, name, options or {}))
    try:
        model = factory(**kwargs)
    except ValueError as error:  # bad input it names itself (a missing or mismatched checkpoint): exit 2
        raise ValueError(f"model {name}: {error}") from error
    except Exception as error:  # its own failure, or a constructor without the documented keywords: one line
        from vp2_eval.api import ModelError

        shown = ", ".join(f"{key}={value!r}" for key, value in kwargs.items())
        raise ModelError(f"model {name}: {attribute}({shown}) raised {type(error).__name__}: {error}") from error
    if not callable(getattr(model, "predict", None)):
        raise ValueError(f"model {name!r}: the object has no predict(context_frames, actions) method")
    return model


def _options_taken(factory, name: str, options: dict) -> dict:
    """The options the constructor names (all of them if it takes **kwargs); a set one it does not take: an error."""
    import inspect

    try:
        parameters = inspect.signature(factory).parameters
    except (TypeError, ValueError):  # a builtin or C extension: no signature to read
        parameters = {}
    takes_any = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in parameters.values())
    taken = {}
    for option, value in options.items():
        if takes_any or option in parameters:
            taken[option] = value
        elif option != "threads" and value != MODEL_OPTIONS[option]:
            raise ValueError(f"{option.replace('_', '-')}: model {name} does not take it (its constructor has no "
                             f"{option} keyword)")
    return taken


VP2_PREFIX = "vp2:"  # --model vp2:pkg.module:Class: a model written for VP²'s own interface


def read_model_config(path: str) -> dict:
    """Keyword arguments for a VP² model's constructor: a YAML (as VP²'s hydra configs), JSON or TOML mapping."""
    if not path:
        return {}
    if not os.path.isfile(path):
        raise ValueError(f"model-config: no such file {path}")
    with open(path, "rb") as f:
        if path.endswith((".yaml", ".yml")):
            try:
                import yaml
            except ImportError:
                raise ValueError("model-config: a YAML file needs PyYAML (pip install pyyaml); or give JSON or TOML")
            data = yaml.safe_load(f)
        elif path.endswith(".toml"):
            import tomllib

            data = tomllib.load(f)
        elif path.endswith(".json"):
            import json

            data = json.load(f)
        else:
            raise ValueError(f"model-config: {path} is not .yaml, .yml, .json or .toml")
    if not isinstance(data, dict):
        raise ValueError(f"model-config: {path} holds a {type(data).__name__}, not a mapping of keyword arguments")
    data.pop("_target_", None)  # hydra's class path: the --model spec names the class
    return data


class VP2InterfaceModel:
    """A model written for VP²'s own interface (its ``VideoPredictionModel``: ``model(batch) -> predictions``),
    evaluated unchanged. The batch is VP²'s: ``video`` (B, num_context, 64, 64, 3) in [0, 1], ``actions``
    (B, num_context - 1 + horizon, A), ``state_obs`` (empty: only the simulator reads it); the predictions' ``rgb``
    (B, T, 64, 64, 3), numpy or torch, frame i the one after action i, as this package's contract."""

    def __init__(self, spec: str, env_id: str, action_dim: int, checkpoint: str | None, config_path: str = ""):
        kwargs = read_model_config(config_path)
        if checkpoint:
            kwargs["checkpoint_dir"] = checkpoint  # VP²'s models take their weights as checkpoint_dir
        factory = _import_factory(spec)
        try:
            self.model = factory(**kwargs)
        except Exception as error:
            from vp2_eval.api import ModelError

            raise ModelError(f"model {VP2_PREFIX}{spec}: {spec.partition(':')[2]}(**{sorted(kwargs)}) from "
                             f"{config_path or 'no --model-config'} raised {type(error).__name__}: {error}") from error
        if not callable(self.model):
            raise ValueError(f"model {VP2_PREFIX}{spec}: the object is not callable as VP²'s model(batch)")
        self.context_frames = int(getattr(self.model, "num_context", 2))
        self.name = VP2_PREFIX + spec

    def predict(self, context_frames: np.ndarray, actions: np.ndarray) -> np.ndarray:
        predictions = self.model({"video": context_frames, "actions": actions, "state_obs": []})
        if not isinstance(predictions, dict) or "rgb" not in predictions:
            from vp2_eval.api import ModelError

            raise ModelError(f"model {self.name}: VP²'s model(batch) must return a dict with 'rgb'; got "
                             f"{type(predictions).__name__}")
        rgb = predictions["rgb"]
        rgb = rgb.detach().cpu().numpy() if hasattr(rgb, "detach") else rgb
        return np.asarray(rgb)

    def close(self) -> None:
        if callable(getattr(self.model, "close", None)):
            self.model.close()


def _import_factory(spec: str):
    import importlib

    module_name, _, attribute = spec.partition(":")
    if not module_name or not attribute:
        raise ValueError(f"model {spec!r}: a user model is given as package.module:ClassName")
    try:
        return getattr(importlib.import_module(module_name), attribute)
    except (ImportError, AttributeError) as error:
        raise ValueError(f"model {spec!r}: cannot import it ({error})") from None


ENTRY_POINT_GROUP = "vp2_eval.models"  # a package registers its model as NAME = "pkg.module:Class"


def installed_models() -> dict[str, str]:
    """Models other packages register under the entry-point group: name -> ``pkg.module:Class``."""
    from importlib.metadata import entry_points

    return {point.name: point.value for point in entry_points(group=ENTRY_POINT_GROUP)}
