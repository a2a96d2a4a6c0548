"""The whole contract a planning model implements for vp2-eval, and the check of it at the boundary.

A model has ``predict(context_frames, actions) -> frames``:
- ``context_frames`` (B, C, 64, 64, 3) float32 in [0, 1], the last C executed frames (C = ``context_frames`` below);
- ``actions`` (B, N, A) float in [-1, 1]: ``actions[:, 0]`` the action already taken between the last two context
  frames, ``actions[:, 1:]`` the planned ones (N = 11 under the protocol);
- returns (B, N, 64, 64, 3) float in [0, 1]: frame 0 the current frame (the last context frame), frame i the frame
  after ``actions[:, i]``. The planning cost compares every returned frame with the goal image.
Optional: ``context_frames`` (an int attribute, default 2, the protocol's), ``close()``, ``fingerprint() -> str``
(recorded with each episode, in place of a checkpoint hash), ``after_probe()`` (called after the one-sample probe: a
model that samples restores its generator there). Every result is checked before the cost sees it; a
model that breaks the contract stops the run with one line naming the model, what was expected and what came back.
"""
from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

CONTEXT_FRAMES = 2  # the protocol's
FRAME_SHAPE = (64, 64, 3)
RANGE_TOLERANCE = 1e-4  # float round-off at the ends of [0, 1]


class ModelError(RuntimeError):
    """A model broke the contract, or could not be built: one line naming the model and the fault."""


@runtime_checkable
class PlanningModel(Protocol):
    def predict(self, context_frames: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """See the module docstring: (B, C, 64, 64, 3), (B, N, A) -> (B, N, 64, 64, 3), all in [0, 1] / [-1, 1]."""


def context_length(model) -> int:
    length = getattr(model, "context_frames", CONTEXT_FRAMES)
    if not isinstance(length, int) or isinstance(length, bool) or length < 1:
        raise ModelError(f"model {model_name(model)}: context_frames must be an int >= 1, got {length!r}")
    return length


def model_name(model) -> str:
    return getattr(model, "name", None) or type(model).__name__


def check_prediction(name: str, frames, batch: int, steps: int) -> np.ndarray:
    """``frames`` as the contract promises, or ModelError naming what differs."""
    expected = f"({batch}, {steps}, 64, 64, 3) floats in [0, 1]"
    if not isinstance(frames, np.ndarray):
        raise ModelError(f"model {name}: predict returned {type(frames).__name__}; expected a numpy array of {expected}")
    if frames.shape != (batch, steps, *FRAME_SHAPE):
        raise ModelError(f"model {name}: predict returned shape {frames.shape}; expected {expected}")
    if not np.issubdtype(frames.dtype, np.floating):
        raise ModelError(f"model {name}: predict returned {frames.dtype} frames; expected {expected} (uint8 frames "
                         "in 0-255 must be divided by 255)")
    low, high = float(frames.min()), float(frames.max())  # NaN if any value is: two passes over the batch, not three
    if not (np.isfinite(low) and np.isfinite(high)):
        bad = int((~np.isfinite(frames)).sum())
        raise ModelError(f"model {name}: predict returned {bad} NaN or infinite values; expected {expected}")
    if low < -RANGE_TOLERANCE or high > 1 + RANGE_TOLERANCE:
        raise ModelError(f"model {name}: predict returned values in [{low:.3g}, {high:.3g}]; expected {expected}")
    return frames


class CheckedModel:
    """A model behind the contract's check: every ``predict`` result is checked, and ``probe`` runs a one-sample
    call before any episode, so a constructor or shape mistake fails in the first second."""

    def __init__(self, model, name: str | None = None):
        self.model, self.name = model, name or model_name(model)
        self.context_frames = context_length(model)

    def predict(self, context_frames: np.ndarray, actions: np.ndarray) -> np.ndarray:
        try:
            frames = self.model.predict(context_frames, actions)
        except ModelError:
            raise
        except Exception as error:  # the model's own failure: one line, not its traceback
            raise ModelError(f"model {self.name}: predict raised {type(error).__name__}: {error}") from error
        return check_prediction(self.name, frames, actions.shape[0], actions.shape[1])

    def probe(self, action_dim: int, steps: int) -> None:
        """One sample of mid-grey context and zero actions, checked like every call."""
        context = np.full((1, self.context_frames, *FRAME_SHAPE), 0.5, np.float32)
        self.predict(context, np.zeros((1, steps, action_dim), np.float32))
        if callable(getattr(self.model, "after_probe", None)):
            self.model.after_probe()  # the probe's random draws must not change the plans

    def fingerprint(self) -> str:
        fingerprint = getattr(self.model, "fingerprint", None)
        return str(fingerprint()) if callable(fingerprint) else ""

    def close(self) -> None:
        if callable(getattr(self.model, "close", None)):
            self.model.close()

    def __getattr__(self, attribute):  # sync (the oracle's) and anything else a model offers
        if attribute == "model":  # not set yet (e.g. while unpickling): no recursion
            raise AttributeError(attribute)
        return getattr(self.model, attribute)
