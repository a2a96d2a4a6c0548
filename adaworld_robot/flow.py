"""Optical flow as the world model's condition: the paper's third pretraining condition (Table "condition types":
action-agnostic, optical flow, discrete and continuous latent actions).

Dense Farnebäck flow (OpenCV) between consecutive 64×64 frames, averaged down to 16×16 cells and flattened: a
512-d condition (x and y displacement per cell, in pixels) in place of the 32-d latent action. Like the latent action
it needs no labels, and adaptation fits the raw-action MLP onto it the same way.
"""
from __future__ import annotations

import numpy as np

FLOW_GRID = 16
FLOW_DIM = FLOW_GRID * FLOW_GRID * 2


def flow_condition(frame: np.ndarray, next_frame: np.ndarray) -> np.ndarray:
    """(64, 64, 3) uint8 twice -> (512,) float32: the flow from frame to next_frame, 16×16 cell means of (dx, dy)."""
    import cv2

    before = cv2.cvtColor(frame, cv2.COLOR_RGB2GRAY)
    after = cv2.cvtColor(next_frame, cv2.COLOR_RGB2GRAY)
    flow = cv2.calcOpticalFlowFarneback(before, after, None, pyr_scale=0.5, levels=2, winsize=9, iterations=3,
                                        poly_n=5, poly_sigma=1.1, flags=0)
    cells = cv2.resize(flow, (FLOW_GRID, FLOW_GRID), interpolation=cv2.INTER_AREA)
    return cells.reshape(-1).astype(np.float32)


def infer_flow_conditions(frames_per_demo: list[np.ndarray], progress: bool = True) -> list[np.ndarray]:
    """The flow condition of every transition, per demo (T, 512): the world model's pretraining labels (a minute or
    two over the pretraining corpus on one core, hence the progress bar)."""
    from tqdm import tqdm

    return [np.stack([flow_condition(frames[t], frames[t + 1]) for t in range(len(frames) - 1)])
            for frames in tqdm(frames_per_demo, desc="optical flow", unit="demo", disable=not progress,
                               mininterval=2.0)]
