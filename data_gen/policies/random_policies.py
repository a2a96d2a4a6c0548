"""Action-free exploration: uniform random actions, and the AdaWorld paper's biased action sampling."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from data_gen.policies.base import Policy


class UniformRandom(Policy):
    def act(self, env, observation):
        return self.rng.uniform(-1.0, 1.0, size=env.action_space.shape)


@dataclass(frozen=True)
class BiasedSamplingConfig:
    min_period: int = 3  # steps one bias lasts
    max_period: int = 8
    bias: float = 0.7  # share of the action that follows the current bias direction


class BiasedRandom(Policy):
    """Raise the probability of one action direction for a short period, then switch to another (the paper's
    appendix "Data Collection and Generation"): the arm travels further than under uniform noise, so the video
    covers more of the scene."""

    def __init__(self, config: BiasedSamplingConfig | None = None):
        self.config = config or BiasedSamplingConfig()

    def reset(self, env, rng, episode_index):
        super().reset(env, rng, episode_index)
        self._steps_left = 0

    def act(self, env, observation):
        cfg = self.config
        if self._steps_left == 0:
            direction = self.rng.normal(size=env.action_space.shape)
            self._direction = direction / (np.linalg.norm(direction) + 1e-12)
            self._steps_left = int(self.rng.integers(cfg.min_period, cfg.max_period + 1))
        self._steps_left -= 1
        uniform = self.rng.uniform(-1.0, 1.0, size=env.action_space.shape)
        return np.clip(cfg.bias * self._direction / np.abs(self._direction).max() + (1 - cfg.bias) * uniform, -1, 1)
