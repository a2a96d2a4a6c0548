"""Planning costs on predicted frames (the planner maximises R = -cost)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# The true success signal's stand-in for a classifier's logit: a classifier 99 % sure, either way.
TRUE_SUCCESS_LOGIT = float(np.log(0.99 / 0.01))


def pixel_sse(predicted: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Sum of squared RGB error between every predicted frame and the goal image, frames in [0, 1]:
    (B, N, H, W, 3), (H, W, 3) -> (B,). The protocol's cost for robosuite (and our Meta-World tasks)."""
    if goal.shape != predicted.shape[2:]:
        raise ValueError(f"goal image has shape {goal.shape}; predicted frames are {predicted.shape[2:]}")
    difference = predicted.astype(np.float32) - goal.astype(np.float32)[None, None]
    return np.einsum("bnhwc,bnhwc->b", difference, difference)


@dataclass(frozen=True)
class ClassifierCostConfig:
    """The protocol's RoboDesk cost: R = -sse_weight · SSE + classifier_weight · Σ_t logit(frame_t)."""

    sse_weight: float = 0.5
    classifier_weight: float = 10.0


class ClassifierCost:
    """Pixel SSE to the goal plus a learned task-success classifier's logits over every predicted frame."""

    def __init__(self, classifier, config: ClassifierCostConfig | None = None):
        self.classifier, self.config = classifier, config or ClassifierCostConfig()

    def __call__(self, predicted: np.ndarray, goal: np.ndarray) -> np.ndarray:
        import torch

        b, n = predicted.shape[:2]
        with torch.inference_mode():
            frames = torch.as_tensor(np.asarray(predicted, np.float32).reshape(b * n, *predicted.shape[2:]))
            logits = torch.cat([self.classifier(chunk) for chunk in frames.split(1024)]).reshape(b, n).sum(1).numpy()
        c = self.config
        return c.sse_weight * pixel_sse(predicted, goal) - c.classifier_weight * logits.astype(np.float64)


class TrueSuccessCost:
    """The protocol's RoboDesk cost with the simulator's own success of every predicted frame in place of the
    classifier's logit (±TRUE_SUCCESS_LOGIT): what the oracle scores with a perfect classifier, beside what it scores
    with the learned one. Reads the successes of the oracle's latest prediction (``last_successes``, (B, N))."""

    def __init__(self, oracle, config: ClassifierCostConfig | None = None):
        self.oracle, self.config = oracle, config or ClassifierCostConfig()
        oracle.judge_success = True

    def __call__(self, predicted: np.ndarray, goal: np.ndarray) -> np.ndarray:
        solved = np.asarray(self.oracle.last_successes)
        if solved.shape != predicted.shape[:2]:
            raise ValueError(f"the oracle's successes have shape {solved.shape}; predicted frames {predicted.shape[:2]}")
        logits = np.where(solved, TRUE_SUCCESS_LOGIT, -TRUE_SUCCESS_LOGIT).sum(1)
        c = self.config
        return c.sse_weight * pixel_sse(predicted, goal) - c.classifier_weight * logits
