"""One evaluation episode as the VP² protocol runs it: restore the instance, one zero action (the original's reset
takes it), then 15 agent steps, the first of them zeros and the other 14 each the first action of a fresh MPPI plan
over the last two frames; success if the task is solved at any of the 16 recorded states, judged from simulator state.
An episode whose simulation goes unstable ends there (recorded in the results).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from data_gen.task_sets import TaskInstance
from sim_envs.base import SimulationUnstableError
from vp2_eval.api import CONTEXT_FRAMES  # the protocol's; a model may declare its own

EPISODE_STEPS = 15  # agent steps; the first is a zero action


@dataclass
class EpisodeResult:
    success: bool
    final_score: float
    best_score: float
    planning_seconds: list[float] = field(default_factory=list)  # per planning call
    model_seconds: float = 0.0  # inside model.predict, summed over the episode
    executed: list[np.ndarray] = field(default_factory=list)  # the 16 recorded frames, uint8
    actions: list[np.ndarray] = field(default_factory=list)  # the actions played, the reset's zero action first
    predicted: list[np.ndarray] = field(default_factory=list)  # per plan: the best sequence's predicted frames
    unstable_step: int | None = None  # the agent step at which the simulation went unstable, ending the episode
    steps_played: int = 0  # agent steps executed (fewer than 15 where the episode stopped at success)


class TimedModel:
    """Counts the seconds a model spends in ``predict`` (planning time minus this is the planner's own)."""

    def __init__(self, model):
        self.model, self.seconds = model, 0.0

    def predict(self, context_frames: np.ndarray, actions: np.ndarray) -> np.ndarray:
        start = time.perf_counter()
        frames = self.model.predict(context_frames, actions)
        self.seconds += time.perf_counter() - start
        return frames


# (context (T, 64, 64, 3) in [0, 1], previous plan or None, last action) -> (plan (H, A), info with best_prediction)
Planner = Callable[[np.ndarray, np.ndarray | None, np.ndarray], tuple[np.ndarray, dict]]


def judge(env, instance: TaskInstance) -> tuple[bool, float]:
    """Success and score from simulator state: against the goal state where the task is a goal arrangement
    (robosuite push), the task's own condition otherwise."""
    goal = instance.goal_state if env.goal_conditioned else None
    return bool(env.success(goal)), float(env.score(goal))


def run_episode(env, instance: TaskInstance, plan: Planner | None, rng: np.random.Generator,
                sync: Callable[[np.ndarray], None] | None = None, stop_at_success: bool = False,
                context_frames: int = CONTEXT_FRAMES) -> EpisodeResult:
    """``env`` is the unwrapped env of the instance's task. ``plan`` None acts uniformly at random (the floor).
    ``sync`` receives the simulator state before each plan and the state the last action started from (the oracle
    plays its samples from them).
    ``stop_at_success`` ends the episode at its first solved state: success counts at any step, so the success
    is the same as the full episode's, and the steps after it (the oracle's most expensive part) are saved; the
    final score is then the score at that state. ``context_frames``: how many of the last frames each plan sees
    (the model's own count; before there are that many, the first frame is repeated)."""
    env.reset(seed=instance.seed)
    env.set_state(instance.initial_state)
    zero = np.zeros(env.action_space.shape, np.float32)
    _, initial_score = judge(env, instance)
    try:
        frames = [env.step(zero)[0]["image"]]  # the reset's zero action: the first recorded state
        reset_action = [zero.astype(np.float64)]
    except SimulationUnstableError:  # the initial state itself diverges: nothing of the episode was played
        result = EpisodeResult(False, initial_score, initial_score)
        result.unstable_step = 0
        return result
    success, score = judge(env, instance)
    best = score
    result = EpisodeResult(success, score, best, actions=reset_action)
    previous_plan, action = None, zero.astype(np.float64)
    state_before_action = None  # the state the last action started from (for sync)
    for step in range(EPISODE_STEPS):
        if result.success and stop_at_success:
            break
        if step > 0:
            if plan is None:
                action = rng.uniform(-1.0, 1.0, size=zero.shape)
            else:
                if sync is not None:
                    sync(env.get_state(), state_before_action)
                recent = frames[-context_frames:]
                recent = [recent[0]] * (context_frames - len(recent)) + recent
                context = np.stack(recent).astype(np.float32) / 255.0
                start = time.perf_counter()
                previous_plan, info = plan(context, previous_plan, action)
                result.planning_seconds.append(time.perf_counter() - start)
                action = previous_plan[0]
                if info.get("best_prediction") is not None:
                    result.predicted.append(np.asarray(info["best_prediction"]))
        if sync is not None:
            state_before_action = env.get_state()
        try:
            frames.append(env.step(np.asarray(action, np.float32))[0]["image"])
            result.actions.append(np.asarray(action, np.float64).copy())
        except SimulationUnstableError:
            # MuJoCo reset the diverged state: nothing after this is the episode any more. It ends, unsolved
            # unless it was solved before (rare: the RoboDesk IK against a button under extreme actions).
            result.unstable_step = step + 1
            break
        result.steps_played = step + 1
        solved, score = judge(env, instance)
        result.success |= solved
        best = min(best, score)
    result.final_score, result.best_score, result.executed = score, best, frames
    return result


def write_episode_gif(path: str, result, goal_image: np.ndarray) -> None:
    """Per step: the executed frame, the frame the chosen plan predicted for it, and the goal."""
    import os

    import imageio.v2 as imageio

    from sim_envs.files import write_atomically

    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    blank = np.zeros_like(goal_image)
    rows = []
    for step, frame in enumerate(result.executed):
        plan = step - 2  # plans start at the second agent step (after the reset's and the first zero action)
        predicted = result.predicted[plan][1] if 0 <= plan < len(result.predicted) else None
        predicted = blank if predicted is None else (np.clip(predicted, 0, 1) * 255).round().astype(np.uint8)
        rows.append(np.concatenate([frame, predicted, goal_image], axis=1))
    write_atomically(path, lambda tmp: imageio.mimsave(tmp, [np.kron(r, np.ones((2, 2, 1), np.uint8)) for r in rows],
                                                      format="GIF", duration=0.4, loop=0))
