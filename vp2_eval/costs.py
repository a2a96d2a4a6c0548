"""Planning costs on predicted frames (the planner maximises R = -cost)."""
from __future__ import annotations

import numpy as np


def pixel_sse(predicted: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Sum of squared RGB error between every predicted frame and the goal image, frames in [0, 1]:
    (B, N, H, W, 3), (H, W, 3) -> (B,). The protocol's cost for robosuite (and our Meta-World tasks)."""
    if goal.shape != predicted.shape[2:]:
        raise ValueError(f"goal image has shape {goal.shape}; predicted frames are {predicted.shape[2:]}")
    difference = predicted.astype(np.float32) - goal.astype(np.float32)[None, None]
    return np.einsum("bnhwc,bnhwc->b", difference, difference)
