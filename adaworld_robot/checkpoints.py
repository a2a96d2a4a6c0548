"""Checkpoints: one folder per save (written under a temporary name, then renamed), so a kill never leaves a
half-written one. Each holds ``config.json``, the EMA weights (``ema.safetensors``, what evaluation loads), the raw
weights and the trainer state (optimizer, RNG states, step) that ``--resume`` needs to continue bit for bit.
"""
from __future__ import annotations

import json
import os
import shutil

import torch
from safetensors.torch import load_file, save_file

CONFIG = "config.json"
EMA = "ema.safetensors"
WEIGHTS = "weights.safetensors"
TRAINER_STATE = "trainer_state.pt"


class CheckpointError(ValueError):
    pass


def step_dir(run_dir: str, step: int) -> str:
    return os.path.join(run_dir, f"step_{step:07d}")


def completed_steps(run_dir: str) -> list[int]:
    if not os.path.isdir(run_dir):
        return []
    steps = []
    for name in os.listdir(run_dir):
        if name.startswith("step_") and os.path.exists(os.path.join(run_dir, name, CONFIG)):
            steps.append(int(name[len("step_"):]))
    return sorted(steps)


def latest(run_dir: str) -> str | None:
    steps = completed_steps(run_dir)
    return step_dir(run_dir, steps[-1]) if steps else None


def _contiguous(state: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    return {k: v.detach().contiguous().cpu() for k, v in state.items()}


def save(run_dir: str, step: int, config: dict, ema_state: dict, weights_state: dict | None = None,
         trainer_state: dict | None = None, keep: int = 2, protected: tuple[int, ...] = ()) -> str:
    """Write step ``step`` of a run, then prune all but the last ``keep`` checkpoints, except the ``protected``
    steps (an adaptation curve scores several steps of one run)."""
    final = step_dir(run_dir, step)
    tmp = os.path.join(run_dir, f".tmp-step_{step:07d}")
    shutil.rmtree(tmp, ignore_errors=True)
    os.makedirs(tmp)
    save_file(_contiguous(ema_state), os.path.join(tmp, EMA))
    if weights_state is not None:
        save_file(_contiguous(weights_state), os.path.join(tmp, WEIGHTS))
    if trainer_state is not None:
        torch.save(trainer_state, os.path.join(tmp, TRAINER_STATE))
    with open(os.path.join(tmp, CONFIG), "w") as f:  # written last: a folder with a config is complete
        json.dump({**config, "step": step}, f, indent=1)
    shutil.rmtree(final, ignore_errors=True)
    os.replace(tmp, final)
    for old in completed_steps(run_dir)[:-keep]:
        if old not in protected:
            shutil.rmtree(step_dir(run_dir, old), ignore_errors=True)
    return final


def read_config(path: str) -> dict:
    """The config of a checkpoint folder, or of a run folder's latest checkpoint."""
    folder = resolve(path)
    with open(os.path.join(folder, CONFIG)) as f:
        return json.load(f)


def resolve(path: str) -> str:
    """A checkpoint folder from a checkpoint folder or a run folder (its latest save)."""
    if os.path.exists(os.path.join(path, CONFIG)):
        return path
    found = latest(path)
    if found is None:
        raise CheckpointError(f"{path}: no checkpoint (no {CONFIG} in it or in a step_* folder below it)")
    return found


def load_weights(path: str, name: str = EMA) -> dict[str, torch.Tensor]:
    folder = resolve(path)
    file = os.path.join(folder, name)
    if not os.path.exists(file):
        raise CheckpointError(f"{folder}: no {name}")
    return {k: v.float() for k, v in load_file(file).items()}


def load_trainer_state(path: str) -> dict:
    file = os.path.join(resolve(path), TRAINER_STATE)
    if not os.path.exists(file):
        raise CheckpointError(f"{path}: no {TRAINER_STATE}; a released checkpoint cannot be resumed, only finetuned")
    return torch.load(file, weights_only=False)
