"""Sampling-based planners over batched model rollouts, pure functions of (model, context, goal, config, generator).

MPPI exactly as the VP² protocol runs it: one sampling round per replan, fixed per-dimension noise std, noise
correlated in time (n_t = β·n_{t-1} + (1-β)·ε_t·σ), samples clipped to [-1, 1], weights exp(γ·(R - max R)),
the new mean the weighted average of the samples, warm-started from the previous mean shifted by one step with the
last action repeated. CEM (samples, iterations, elite fraction) is the alternative.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from vp2_eval.api import PlanningModel  # the contract (vp2_eval/api.py)


CostFunction = Callable[[np.ndarray, np.ndarray], np.ndarray]  # (predicted (B, N, H, W, 3), goal (H, W, 3)) -> (B,)


@dataclass(frozen=True)
class MPPIConfig:
    samples: int = 200
    horizon: int = 10
    noise_std: tuple[float, ...] = (0.5, 0.5, 0.5, 0.0)  # robosuite: the gripper never moves
    noise_beta: float = 0.5
    first_noise_scale: float = 1.0  # n_0 = this·ε_0·σ (VP²'s: 1; before 2026-12-15 this package drew 1-β = 0.5)
    gamma: float = 0.05
    action_low: float = -1.0
    action_high: float = 1.0


@dataclass(frozen=True)
class CEMConfig:
    samples: int = 200
    horizon: int = 10
    iterations: int = 3
    elite_fraction: float = 0.05
    initial_std: tuple[float, ...] = (0.5, 0.5, 0.5, 0.0)
    action_low: float = -1.0
    action_high: float = 1.0


def warm_start(previous_mean: np.ndarray | None, horizon: int, action_dim: int) -> np.ndarray:
    """The previous plan shifted by one step with its last action repeated; zeros before the first plan."""
    if previous_mean is None:
        return np.zeros((horizon, action_dim))
    return np.concatenate([previous_mean[1:], previous_mean[-1:]], axis=0)


def correlated_noise(rng: np.random.Generator, samples: int, horizon: int, std: np.ndarray, beta: float,
                     first_scale: float = 1.0) -> np.ndarray:
    """(samples, horizon, A) noise with n_0 = first_scale·ε_0·σ, then n_t = β·n_{t-1} + (1-β)·ε_t·σ. VP²'s sampler
    draws the first step at the full σ (first_scale 1): its samples reach twice as far in the first steps as a
    recursion started from n_{-1} = 0 (first_scale 1-β, what this package drew before 2026-12-15)."""
    epsilon = rng.standard_normal((samples, horizon, len(std)))
    noise = np.zeros_like(epsilon)
    previous = first_scale * epsilon[:, 0] * std
    noise[:, 0] = previous
    for t in range(1, horizon):
        previous = beta * previous + (1 - beta) * epsilon[:, t] * std
        noise[:, t] = previous
    return noise


def mppi_weights(rewards: np.ndarray, gamma: float) -> np.ndarray:
    """exp(γ·(R - max R)), normalised to sum to 1."""
    weights = np.exp(gamma * (rewards - rewards.max()))
    return weights / weights.sum()


def mppi_samples(mean: np.ndarray, config: MPPIConfig, rng: np.random.Generator) -> np.ndarray:
    """One round's (samples, horizon, A) action sequences around ``mean``, clipped to the action bounds."""
    std = np.asarray(config.noise_std, dtype=np.float64)
    noise = correlated_noise(rng, config.samples, config.horizon, std, config.noise_beta, config.first_noise_scale)
    return np.clip(mean[None] + noise, config.action_low, config.action_high)


def evaluate_sequences(model: PlanningModel, context: np.ndarray, past_action: np.ndarray, sequences: np.ndarray,
                       goal: np.ndarray, cost: CostFunction) -> tuple[np.ndarray, np.ndarray]:
    """Rewards (-cost) of the sequences and the frames the model predicts for them, after the action already taken."""
    batch = len(sequences)
    contexts = np.broadcast_to(context[None], (batch, *context.shape))
    actions = np.concatenate([np.broadcast_to(past_action, (batch, 1, sequences.shape[2])), sequences], axis=1)
    predicted = model.predict(contexts, actions)
    return -cost(predicted, goal), predicted


def mppi_plan(model: PlanningModel, context: np.ndarray, goal: np.ndarray, cost: CostFunction, config: MPPIConfig,
              rng: np.random.Generator, previous_mean: np.ndarray | None = None,
              past_action: np.ndarray | None = None) -> tuple[np.ndarray, dict]:
    """One replanning round. context (T, H, W, 3) in [0, 1]; goal (H, W, 3) in [0, 1].
    Returns the new mean plan (horizon, A), whose first action is executed, and diagnostics."""
    action_dim = len(config.noise_std)
    mean = warm_start(previous_mean, config.horizon, action_dim)
    sequences = mppi_samples(mean, config, rng)
    past = np.zeros(action_dim) if past_action is None else np.asarray(past_action, dtype=np.float64)
    rewards, predicted = evaluate_sequences(model, context, past, sequences, goal, cost)
    weights = mppi_weights(rewards, config.gamma)
    new_mean = np.einsum("s,sha->ha", weights, sequences)
    best = int(np.argmax(rewards))
    # a copy: a view would keep the whole batch's frames alive as long as the episode keeps its best prediction
    return new_mean, {"rewards": rewards, "best_reward": float(rewards[best]),
                      "best_prediction": predicted[best].copy()}


def cem_plan(model: PlanningModel, context: np.ndarray, goal: np.ndarray, cost: CostFunction, config: CEMConfig,
             rng: np.random.Generator, previous_mean: np.ndarray | None = None,
             past_action: np.ndarray | None = None) -> tuple[np.ndarray, dict]:
    """Cross-entropy method: sample, keep the elite fraction, refit mean and std, for ``iterations`` rounds."""
    std = np.tile(np.asarray(config.initial_std, dtype=np.float64), (config.horizon, 1))
    mean = warm_start(previous_mean, config.horizon, std.shape[1])
    past = np.zeros(std.shape[1]) if past_action is None else np.asarray(past_action, dtype=np.float64)
    elites = max(1, int(round(config.samples * config.elite_fraction)))
    best_reward, best_prediction = -np.inf, None
    for _ in range(config.iterations):
        sequences = np.clip(mean[None] + rng.standard_normal((config.samples, *mean.shape)) * std,
                            config.action_low, config.action_high)
        rewards, predicted = evaluate_sequences(model, context, past, sequences, goal, cost)
        order = np.argsort(rewards)[::-1][:elites]
        mean, std = sequences[order].mean(axis=0), sequences[order].std(axis=0)
        if rewards[order[0]] > best_reward:
            best_reward, best_prediction = float(rewards[order[0]]), predicted[order[0]].copy()  # see mppi_plan
    return mean, {"best_reward": best_reward, "best_prediction": best_prediction}
