"""The benchmark's scripted pusher for vp2/RobosuitePush-v1 (the VP² protocol's "Training data" section).

The target object cycles through the four with the episode index; the push direction is drawn uniformly on the half
circle facing away from the robot; the first 9 steps bring the gripper 0.22 m behind the object (gain 5), then it
pushes towards a point 0.3 m beyond the object (gain 3, clamped to ±0.35 m), descending to the table while above
0.85 m. A trajectory is kept only if some object moved more than 0.08 m and none fell off the table.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from data_gen.policies.base import Policy
from sim_envs.robosuite_scene import TABLE_TOP_Z


@dataclass(frozen=True)
class PusherConfig:
    approach_steps: int = 9
    approach_distance_m: float = 0.22
    approach_gain: float = 5.0
    push_distance_m: float = 0.3
    push_gain: float = 3.0
    push_clamp_m: float = 0.35
    descend_above_m: float = 0.85
    min_object_motion_m: float = 0.08  # acceptance: some object moved this far
    fell_below_m: float = TABLE_TOP_Z - 0.05  # acceptance: no object ended below this height


class RobosuitePusher(Policy):
    def __init__(self, config: PusherConfig | None = None):
        self.config = config or PusherConfig()

    def reset(self, env, rng, episode_index):
        super().reset(env, rng, episode_index)
        scene = env.unwrapped
        self.target_object = episode_index % len(scene.object_positions())
        angle = rng.uniform(-np.pi / 2, np.pi / 2)
        self.direction = np.array([np.cos(angle), np.sin(angle), 0.0])
        self._t = 0

    def act(self, env, observation):
        cfg = self.config
        hand = observation["state"][:3]
        obj = env.unwrapped.object_positions()[self.target_object]
        action = np.zeros(4)
        if self._t < cfg.approach_steps:
            behind = obj - cfg.approach_distance_m * self.direction
            action[:2] = cfg.approach_gain * (behind[:2] - hand[:2])
        else:
            goal = np.clip(obj + cfg.push_distance_m * self.direction, -cfg.push_clamp_m, cfg.push_clamp_m)
            action[:2] = cfg.push_gain * (goal[:2] - hand[:2])
            if hand[2] > cfg.descend_above_m:
                action[2] = -1.0
        self._t += 1
        return np.clip(action, -1.0, 1.0)

    def accept(self, env, initial_state):
        scene = env.unwrapped
        moved = np.linalg.norm(scene.object_positions() - scene.object_positions(initial_state), axis=1)
        on_table = scene.object_positions()[:, 2] > self.config.fell_below_m
        return bool(moved.max() > self.config.min_object_motion_m and on_table.all())
