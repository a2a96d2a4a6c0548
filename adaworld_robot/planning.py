"""Our adapted world models as vp2-eval planning models, registered under the ``vp2_eval.models`` entry points.

Each class is built as ``Class(env_id=, action_dim=, checkpoint=, threads=, sampling_steps=, precision=)`` and has
``predict(context_frames, actions) -> frames`` (vp2_eval.api's contract): frame 0 is the current frame, frames 1.. the
autoregressive rollout over ``actions[:, 1:]``. ``checkpoint`` is an adapted world model, or a folder of them per
action space (``robosuite_push/``, ``robodesk/``, ``metaworld/``). A checkpoint pretrained on another condition is
refused, since the model's name labels every record. ``precision`` "auto" uses bf16 autocast where the CPU has bf16
arithmetic, else fp32. ``fingerprint()`` is the EMA weights' hash. ``after_probe()`` restores the sampling generator
that vp2-eval's one-sample probe drew from, so the probe leaves the plans unchanged.
"""
from __future__ import annotations

import hashlib
import os

import numpy as np

# A checkpoint folder holds one adapted model per action space, under these names (or is one itself).
CHECKPOINT_FAMILIES = {"Robosuite": "robosuite_push", "RoboDesk": "robodesk", "MetaWorld": "metaworld"}
# each registered name, by the condition its world model was pretrained on (the checkpoint's action_condition)
CONDITION_OF_MODEL = {"adaworld": "latent", "adaworld-discrete": "discrete", "action-agnostic": "zeros",
                      "optical-flow": "flow"}


def checkpoint_for(checkpoint: str | None, env_id: str) -> str:
    """The adapted checkpoint for this task's action space: ``checkpoint`` itself, or its family subfolder."""
    from adaworld_robot import checkpoints

    if not checkpoint:
        raise ValueError("needs --checkpoint (an adapted world-model checkpoint, or a folder of them per action "
                         f"space: {', '.join(CHECKPOINT_FAMILIES.values())})")
    if not os.path.exists(checkpoint):
        raise ValueError(f"checkpoint {checkpoint!r} does not exist")
    if checkpoints.latest(checkpoint) or os.path.exists(os.path.join(checkpoint, checkpoints.CONFIG)):
        return checkpoint
    family = next((name for key, name in CHECKPOINT_FAMILIES.items() if key in env_id), None)
    path = os.path.join(checkpoint, family or "")
    if family is None or not os.path.exists(path):
        raise ValueError(f"checkpoint folder {checkpoint!r} has no {family or 'subfolder'}/ for {env_id}")
    return path


def check_condition(model: str, path: str) -> None:
    """Refuse a checkpoint pretrained on another condition than the model name ``model`` says."""
    from adaworld_robot import checkpoints

    condition = checkpoints.read_config(path).get("action_condition")
    if condition != CONDITION_OF_MODEL[model]:
        named = next((name for name, c in CONDITION_OF_MODEL.items() if c == condition), condition)
        raise ValueError(f"checkpoint {path} is an {named} model (action_condition {condition!r}), not {model}; "
                         f"use --model {named}")


def weights_hash(path: str) -> str:
    """The first 16 hex digits of the EMA weights' SHA-256 (what every record names the checkpoint by)."""
    from adaworld_robot import checkpoints

    digest = hashlib.sha256()
    with open(os.path.join(checkpoints.resolve(path), checkpoints.EMA), "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()[:16]


class WorldModelPlanner:
    """An adapted world model driven by raw actions, for any checkpoint whatever its condition (``name`` unset)."""

    name = ""  # a registered model's name: the condition its checkpoint must have

    def __init__(self, env_id: str, action_dim: int, checkpoint: str | None, threads: int | None = None,
                 sampling_steps: int | None = None, precision: str = "auto", seed: int = 0):
        import torch

        from adaworld_robot import loading
        from adaworld_robot.train import resolve_precision

        path = checkpoint_for(checkpoint, env_id)
        if self.name:
            check_condition(self.name, path)
        self.torch = torch
        self.autocast = resolve_precision(precision, torch.device("cpu"))
        self.precision = "bf16" if self.autocast is not None else "fp32"
        if threads:
            torch.set_num_threads(threads)
        # bf16 matmuls split their sums by thread, so a plan depends on the count: each record says it
        self.threads = torch.get_num_threads()
        self.path = path
        self.network = loading.load(path, expect="adapted_world_model")
        model_actions = self.network.adapter.config.action_dim
        if model_actions != action_dim:
            raise ValueError(f"checkpoint {path} was adapted to {model_actions}-D actions; this task's actions "
                             f"are {action_dim}-D")
        self.sampling_steps = sampling_steps or None
        self.generator = torch.Generator().manual_seed(seed)
        self._generator_at_start = self.generator.get_state()

    def predict(self, context_frames: np.ndarray, actions: np.ndarray) -> np.ndarray:
        torch = self.torch
        # the planner broadcasts one context over the batch (a read-only view): torch needs its own array
        context = torch.from_numpy(np.array(context_frames, dtype=np.float32))
        raw = torch.as_tensor(np.asarray(actions, dtype=np.float32))
        with torch.inference_mode(), torch.autocast("cpu", dtype=torch.bfloat16, enabled=self.autocast is not None):
            rolled = self.network.rollout(context, raw[:, 1:], self.sampling_steps, self.generator)
        return np.concatenate([np.asarray(context_frames[:, -1:], np.float32), rolled.float().numpy()], axis=1)

    def after_probe(self) -> None:
        self.generator.set_state(self._generator_at_start)

    def fingerprint(self) -> str:
        return weights_hash(self.path)


class AdaWorld(WorldModelPlanner):
    """The AdaWorld variant: a world model pretrained on continuous latent actions, adapted to raw actions."""
    name = "adaworld"


class AdaWorldDiscrete(WorldModelPlanner):
    """The discrete condition: pretrained on a vector-quantised latent action model's codes."""
    name = "adaworld-discrete"


class ActionAgnostic(WorldModelPlanner):
    """The action-agnostic twin: pretrained with no action input, the adapter its only action pathway."""
    name = "action-agnostic"


class OpticalFlow(WorldModelPlanner):
    """The optical-flow condition: pretrained on pooled optical flow in place of latent actions."""
    name = "optical-flow"
