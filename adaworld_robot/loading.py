"""Build a model from a checkpoint's config.json and load its EMA weights: the one way evaluation gets a model."""
from __future__ import annotations

import torch

from adaworld_robot import checkpoints
from adaworld_robot.adapt import ActionAdapter, AdaptedWorldModel, AdapterConfig
from adaworld_robot.lam import LAMConfig, LatentActionModel
from adaworld_robot.world_model import WorldModel, WorldModelConfig

KINDS = ("lam", "world_model", "adapted_world_model")
# Fields added after checkpoints were written: a config without one was trained before it, with this value.
LEGACY_LAM_FIELDS = {"difference_input": False, "position_scale": 1.0}
LEGACY_WORLD_MODEL_FIELDS = {"predict_change": False, "position_scale": 1.0, "action_tokens": False}


def build(config: dict) -> torch.nn.Module:
    kind = config.get("kind")
    if kind == "lam":
        return LatentActionModel(LAMConfig(**{**LEGACY_LAM_FIELDS, **config["model"]}))
    world_model_config = {**LEGACY_WORLD_MODEL_FIELDS, **config.get("model", {})}
    if kind == "world_model":
        return WorldModel(WorldModelConfig(**world_model_config))
    if kind == "adapted_world_model":
        return AdaptedWorldModel(WorldModel(WorldModelConfig(**world_model_config)),
                                 ActionAdapter(AdapterConfig(**config["adapter"])))
    raise checkpoints.CheckpointError(f"checkpoint kind {kind!r} is unknown; valid choices: {', '.join(KINDS)}")


def load(path: str, expect: str | tuple[str, ...] | None = None, weights: str = checkpoints.EMA) -> torch.nn.Module:
    """The model of a checkpoint (or of a run folder's latest one), in eval mode on the CPU."""
    config = checkpoints.read_config(path)
    expected = (expect,) if isinstance(expect, str) else expect
    if expected and config.get("kind") not in expected:
        raise checkpoints.CheckpointError(f"{path}: a {config.get('kind')} checkpoint, expected {' or '.join(expected)}")
    model = build(config)
    try:
        model.load_state_dict(checkpoints.load_weights(path, weights))
    except RuntimeError as error:
        first = str(error).splitlines()[0]
        raise checkpoints.CheckpointError(f"{path}: weights do not match its config.json ({first})") from None
    return model.eval()
