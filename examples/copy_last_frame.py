"""A user model for ``vp2-eval run --model copy_last_frame:CopyLastFrame`` (with ``examples/`` on PYTHONPATH):
the "nothing moves" baseline, and the smallest complete example of the planning-model interface.

    PYTHONPATH=examples vp2-eval run --model copy_last_frame:CopyLastFrame --suite RobosuitePush-v1 \
        --first-instances 2 --seeds 1 --out results/copy_last_frame.jsonl

vp2-eval builds the model once per task as ``CopyLastFrame(env_id=..., action_dim=..., checkpoint=...)``
(``checkpoint`` is the ``--checkpoint`` path, or None) and calls ``predict`` once per planning step with every
sampled action sequence in one batch.
"""
from __future__ import annotations

import numpy as np


class CopyLastFrame:
    def __init__(self, env_id: str, action_dim: int, checkpoint: str | None = None):
        self.env_id, self.action_dim = env_id, action_dim

    def predict(self, context_frames: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """context_frames (B, T, 64, 64, 3) float in [0, 1], the last T executed frames; actions (B, N, A) in
        [-1, 1], actions[:, 0] the one already taken between the last two context frames.
        Returns (B, N, 64, 64, 3) in [0, 1]: frame 0 the current frame, frame i the one after actions[:, i]."""
        assert actions.shape[2] == self.action_dim
        return np.repeat(context_frames[:, -1:], actions.shape[1], axis=1)
