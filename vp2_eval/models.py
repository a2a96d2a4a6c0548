"""Planning models behind one interface, ``predict(context_frames, actions) -> frames`` on batched arrays.

context (B, T, 64, 64, 3) in [0, 1]; actions (B, N, A) with actions[:, 0] the action already taken between the last
two context frames; returns (B, N, 64, 64, 3) in [0, 1], frame i the one after action i (frame 0 is the current
frame). A model that needs the simulator's state (the oracle) also has ``sync(state)``, called before each plan.
"""
from __future__ import annotations

import multiprocessing

import numpy as np

_WORKER_ENV = None


def _worker_init(env_id: str) -> None:
    global _WORKER_ENV
    import sim_envs

    _WORKER_ENV = sim_envs.make(env_id).unwrapped


def play_sequences(env, state: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """Restore ``state`` before each sequence and render the frames it leads to: (S, N, A) -> (S, N, H, W, 3) uint8."""
    frames = np.empty((len(actions), actions.shape[1], 64, 64, 3), np.uint8)
    for s, sequence in enumerate(actions):
        env.set_state(state)
        frames[s, 0] = env.render()
        for t in range(1, actions.shape[1]):
            frames[s, t] = env.step(sequence[t].astype(np.float32))[0]["image"]
    return frames


def _play_in_worker(state: np.ndarray, actions: np.ndarray) -> np.ndarray:
    return play_sequences(_WORKER_ENV, state, actions)


class SimulatorModel:
    """The ground-truth oracle: every sampled sequence is played in the simulator from the episode's current state,
    the batch split across spawned worker processes (a process that rendered must not fork)."""

    def __init__(self, env_id: str, workers: int = 2):
        self.env_id, self.workers = env_id, workers
        self._state: np.ndarray | None = None
        if workers > 1:
            self._pool = multiprocessing.get_context("spawn").Pool(workers, _worker_init, (env_id,))
        else:
            _worker_init(env_id)
            self._pool = None

    def sync(self, state: np.ndarray) -> None:
        self._state = np.asarray(state, dtype=np.float64).copy()

    def predict(self, context_frames: np.ndarray, actions: np.ndarray) -> np.ndarray:
        if self._state is None:
            raise RuntimeError("SimulatorModel.predict before sync(state): the oracle plays from the env's state")
        if self._pool is None:
            frames = _play_in_worker(self._state, actions)
        else:
            chunks = np.array_split(actions, self.workers)
            frames = np.concatenate(self._pool.starmap(_play_in_worker, [(self._state, c) for c in chunks]))
        return frames.astype(np.float32) / 255.0

    def close(self) -> None:
        if self._pool is not None:
            self._pool.terminate()
            self._pool = None
