"""Trajectory clips from data-gen's HDF5 files (robomimic-style layout), loaded into memory once.

Only the layout is assumed (``data/demo_N/{actions, obs/image}``, ``mask/{train,valid}``), so any file in that layout
works; nothing here imports a simulator.
"""
from __future__ import annotations

import os
from dataclasses import dataclass

import h5py
import numpy as np

FRAME_SHAPE = (64, 64, 3)


class DataError(ValueError):
    pass


@dataclass
class Trajectories:
    frames: list[np.ndarray]  # per demo (T+1, 64, 64, 3) uint8
    actions: list[np.ndarray] | None  # per demo (T, A) float32, or None when the files hold none / mixed sizes
    env_ids: list[str]
    sources: list[str]  # "file:demo_N" per demo

    @property
    def transitions(self) -> int:
        return sum(len(f) - 1 for f in self.frames)

    @property
    def action_dim(self) -> int:
        if self.actions is None:
            raise DataError("these trajectories carry no actions of one size (an action-free or mixed corpus)")
        return self.actions[0].shape[1]


def _demo_names(f: h5py.File, split: str | None) -> list[str]:
    if split is None:
        return sorted(f["data"].keys(), key=lambda n: int(n.split("_")[1]))
    if "mask" not in f or split not in f["mask"]:
        raise DataError(f"{f.filename}: no mask/{split} split")
    return [n.decode() if isinstance(n, bytes) else str(n) for n in f["mask"][split][()]]


def load_trajectories(paths: list[str] | tuple[str, ...], split: str | None = "train", env_id: str | None = None,
                      limit: int | None = None, shard: tuple[int, int] = (0, 1)) -> Trajectories:
    """Demos of the given split from one or more files, optionally only one env's, at most ``limit`` of them;
    ``shard`` (index, count) keeps every count-th of those, from the index on (one data-parallel process's share)."""
    shard_index, shard_count = shard
    frames, actions, env_ids, sources = [], [], [], []
    seen = 0
    for path in paths:
        if not os.path.exists(path):
            raise DataError(f"{path}: no such dataset file")
        try:
            f = h5py.File(path, "r")
        except OSError:
            raise DataError(f"{path}: not a readable HDF5 file") from None
        with f:
            if "data" not in f:
                raise DataError(f"{path}: no 'data' group; not a trajectory dataset")
            for name in _demo_names(f, split):
                demo = f["data"][name]
                demo_env = str(demo.attrs.get("env_id", ""))
                if env_id is not None and demo_env != env_id:
                    continue
                if limit is not None and seen >= limit:
                    break
                seen += 1
                if (seen - 1) % shard_count != shard_index:
                    continue
                images = demo["obs"]["image"][()]
                if images.dtype != np.uint8 or images.shape[1:] != FRAME_SHAPE:
                    raise DataError(f"{path}:{name}: frames are {images.dtype} {images.shape[1:]}, expected uint8 "
                                    f"{FRAME_SHAPE}")
                frames.append(images)
                actions.append(demo["actions"][()].astype(np.float32) if "actions" in demo else None)
                env_ids.append(demo_env)
                sources.append(f"{path}:{name}")
    if not frames:
        raise DataError(f"no demos found in {', '.join(paths)} (split {split!r}"
                        + (f", env {env_id!r})" if env_id else ")"))
    same_size = all(a is not None for a in actions) and len({a.shape[1] for a in actions}) == 1
    return Trajectories(frames, actions if same_size else None, env_ids, sources)


class ClipSampler:
    """Uniformly random windows of ``length`` consecutive frames (and the actions between them)."""

    def __init__(self, trajectories: Trajectories, length: int):
        self.trajectories = trajectories
        self.length = length
        self._starts = [(d, t) for d, f in enumerate(trajectories.frames) for t in range(len(f) - length + 1)]
        if not self._starts:
            raise DataError(f"no trajectory has {length} frames")

    def __len__(self) -> int:
        return len(self._starts)

    def sample(self, rng: np.random.Generator, batch: int) -> dict[str, np.ndarray]:
        picks = rng.integers(len(self._starts), size=batch)
        return self.gather([self._starts[i] for i in picks])

    def gather(self, starts: list[tuple[int, int]]) -> dict[str, np.ndarray]:
        tr = self.trajectories
        out = {"frames": np.stack([tr.frames[d][t:t + self.length] for d, t in starts]),
               "demo": np.array([d for d, _ in starts]), "start": np.array([t for _, t in starts])}
        if tr.actions is not None:
            out["actions"] = np.stack([tr.actions[d][t:t + self.length - 1] for d, t in starts])
        return out
