"""Meta-World's own scripted experts (``metaworld.policies``), driving ``vp2/MetaWorld-*`` and ``mw/<task>`` envs.

The experts are proportional controllers written for Meta-World's single step (hand target moves 0.01 m × action);
here each of their actions is held for the env's action repeat (10 Meta-World steps), so they are asked once per
env step, from the 39-D observation they were written for (``metaworld_observation``). Their success within the
protocol's 15 steps differs per task: see benchmarks/bench_metaworld_experts.py.
"""
from __future__ import annotations

import warnings

import numpy as np

from data_gen.policies.base import Policy


def metaworld_task_of(env_id: str) -> str:
    """The Meta-World task name behind a ``vp2/MetaWorld-*`` or ``mw/<task>`` id."""
    from sim_envs.registry import METAWORLD_TASKS, METAWORLD_V3_TASKS

    namespace, name = env_id.split("/", 1) if "/" in env_id else ("", env_id)
    if namespace == "mw" and name in METAWORLD_V3_TASKS:
        return name
    benchmark = {f"MetaWorld-{key}-v0": task for key, task in METAWORLD_TASKS.items()}
    if namespace == "vp2" and name in benchmark:
        return benchmark[name]
    raise ValueError(f"{env_id!r} is not a Meta-World env id (vp2/MetaWorld-<Task>-v0 or mw/<task>-v3)")


class MetaWorldExpert(Policy):
    """The library's expert for one task; stateless between steps, so one instance serves every episode."""

    def __init__(self, task: str):
        from metaworld.policies import ENV_POLICY_MAP

        if task not in ENV_POLICY_MAP:
            raise ValueError(f"Meta-World has no scripted expert for {task!r}")
        self.task = task
        self.expert = ENV_POLICY_MAP[task]()

    def act(self, env, observation: dict) -> np.ndarray:
        with warnings.catch_warnings():
            # Its move() warns whenever a gain saturates the action ("Constant(s) may be too high"): by design.
            warnings.simplefilter("ignore", UserWarning)
            action = self.expert.get_action(env.unwrapped.metaworld_observation())
        return np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
