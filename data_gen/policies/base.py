"""What every data-collection policy is: reset with an explicit generator, then one action per observation."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


class Policy:
    """A policy sees the env (scripted ones read privileged simulator state) and the latest observation."""

    def reset(self, env, rng: np.random.Generator, episode_index: int) -> None:
        self.rng = rng
        self.episode_index = episode_index

    def act(self, env, observation: dict) -> np.ndarray:
        raise NotImplementedError

    def accept(self, env, initial_state: np.ndarray) -> bool:
        """Whether a finished trajectory is kept; a rejected one is recollected with the next attempt's seed."""
        return True


@dataclass(frozen=True)
class NoiseConfig:
    std: float = 0.0  # per-dimension standard deviation, in action units ([-1, 1])
    beta: float = 0.0  # time correlation: n_t = β n_{t-1} + (1 - β) ε_t σ (0 gives plain Gaussian noise)


class Perturbed(Policy):
    """Adds (optionally time-correlated) Gaussian noise to another policy's actions, clipped to the action box unless
    ``clip`` is off (VP²'s RoboDesk noise wrapper does not clip, nor does the package)."""

    def __init__(self, policy: Policy, noise: NoiseConfig, clip: bool = True):
        self.policy, self.noise, self.clip = policy, noise, clip

    def reset(self, env, rng, episode_index):
        super().reset(env, rng, episode_index)
        self.policy.reset(env, rng, episode_index)
        self._previous = np.zeros(env.action_space.shape)

    def act(self, env, observation):
        action = self.policy.act(env, observation)
        epsilon = self.rng.normal(size=action.shape)
        self._previous = self.noise.beta * self._previous + (1.0 - self.noise.beta) * epsilon * self.noise.std
        noisy = action + self._previous
        return np.clip(noisy, -1.0, 1.0) if self.clip else noisy

    def accept(self, env, initial_state):
        return self.policy.accept(env, initial_state)
