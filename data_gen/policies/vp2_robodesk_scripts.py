"""VP²'s own scripted RoboDesk policies, for ``vp2/RoboDesk-*-v2``: what makes the benchmark's goals and its 35K
training trajectories (s-tian/vp2, ``envs/scripted_policies``), re-implemented on our env's readouts.

Every step the xyz action is a proportional step towards a target read from simulator state, ``k · (target − hand)``,
not clipped (the package moves the hand 1 cm × action per repeat whatever its size); a step shorter than 0.1 is
stretched to ``k / |d| · 0.1 · d`` (the original's arithmetic). The wrist and gripper actions stay 0 (the package maps
0 to the middle of their ranges: a half-open hand), except the drawer's wrist turn. What each task's target is:

- push_{color}: the button's body centre, k = 5, every step;
- open_slide: 15 cm left of the handle plus a per-episode shift (x, z ~ U(−0.1, 0.1), U(−0.05, 0.05)) until the hand
  is within 10 cm of it and 5 cm in y; from then on (2 (1 − slide qpos), 0.1, 0);
- open_drawer: over the handle, then down to it, then pull (0, −0.1, −0.06) once and (0, −0.2, −0.06) after;
- {upright,flat}_block_off_table: 15 cm behind the block (−x), 5 mm (flat) or 5 cm (upright) below its centre; once
  there, 15 cm beyond it in +x (k = 3), the block pushed off the desk's +x edge.

Noise (``Perturbed`` with ``clip=False``) is VP²'s NoisyPolicyWrapper: white Gaussian on all five dimensions.
"""
from __future__ import annotations

import numpy as np

from data_gen.policies.base import Policy

MIN_STEP = 0.1  # the original's min_magnitude
APPROACH_GAINS = (5.0, 5.0 * 0.75, 5.0)  # the slide's and the blocks' approach: slower in y


def proportional_step(start: np.ndarray, end: np.ndarray, gain=5.0, min_step: float = MIN_STEP) -> np.ndarray:
    """The original's ``compute_prop_action``: gain × (end − start); if that is shorter than ``min_step``, the
    scaled vector divided by the unscaled distance, times ``min_step`` (so a scalar gain k gives length k · min_step)."""
    offset = np.asarray(end, np.float64) - np.asarray(start, np.float64)
    distance = float(np.linalg.norm(offset))
    step = offset * np.asarray(gain, np.float64)
    if np.linalg.norm(step) < min_step:
        step = step / distance * min_step
    return step


class VP2RoboDeskScript(Policy):
    """One task's script; ``act`` returns the 5-D action (unclipped)."""

    tasks: tuple[str, ...] = ()

    def __init__(self, task: str):
        self.task = task

    def act(self, env, observation):
        desk = env.unwrapped
        action = np.zeros(5)
        action[:3], action[3] = self.xyz_and_wrist(desk)
        return action

    def xyz_and_wrist(self, desk) -> tuple[np.ndarray, float]:
        raise NotImplementedError


class ButtonScript(VP2RoboDeskScript):
    def xyz_and_wrist(self, desk):
        button = desk.body_position(f"{self.task.removeprefix('push_')}_button")
        return proportional_step(desk.end_effector_position(), button), 0.0


class SlideScript(VP2RoboDeskScript):
    def reset(self, env, rng, episode_index):
        super().reset(env, rng, episode_index)
        self.reached = False
        shift_x, shift_z = rng.uniform(-0.1, 0.1), rng.uniform(-0.05, 0.05)  # drawn in the original's order
        self.shift = np.array([shift_x, 0.0, shift_z])

    def xyz_and_wrist(self, desk):
        target = desk.site_position("slide_handle") - np.array([0.15, 0.0, 0.0]) + self.shift
        hand = desk.end_effector_position()
        if not self.reached and (np.linalg.norm(target - hand) > 0.1 or abs(target[1] - hand[1]) > 0.05):
            return proportional_step(hand, target, APPROACH_GAINS), 0.0
        self.reached = True
        return np.array([(1.0 - desk.joint_position("slide_joint")) * 2.0, 0.1, 0.0]), 0.0


class DrawerScript(VP2RoboDeskScript):
    def reset(self, env, rng, episode_index):
        super().reset(env, rng, episode_index)
        self.phase, self.pulls = 0, 0

    def xyz_and_wrist(self, desk):
        opening = desk.joint_position("drawer_joint")
        handle = desk.geom_position("drawer_handle")
        if abs(opening) > 0.05:
            target = handle - np.array([-0.05, opening / 2.0, 0.02])
        else:
            target = handle - np.array([0.05, 0.05, 0.02])
        hand = desk.end_effector_position()
        if self.phase == 0 and np.linalg.norm((target - hand)[:2]) < 0.05:
            self.phase = 1
        elif self.phase == 1 and abs(target[2] - hand[2]) < 0.03:
            self.phase = 2
        if self.phase == 0:
            wrist = (np.pi - desk.joint_position("panda0_joint7")) * 0.5
            return proportional_step(hand, target, (3.0, 3.0, 1.5)), wrist
        if self.phase == 1:
            return proportional_step(hand, target, (3.0, 3.0, 3.0), min_step=0.5), 0.0
        self.pulls += 1
        return np.array([0.0, -0.1 if self.pulls == 1 else -0.2, -0.06]), 0.0


class PushOffTableScript(VP2RoboDeskScript):
    def reset(self, env, rng, episode_index):
        super().reset(env, rng, episode_index)
        self.reached = False
        rng.uniform(-0.2, -0.1)  # the original draws an x offset here and then overwrites it with -0.15
        self.block = self.task.removesuffix("_off_table")
        self.offset = np.array([-0.15, 0.0, -0.005 if self.block == "flat_block" else -0.05])

    def xyz_and_wrist(self, desk):
        block = desk.body_position(self.block)
        target = block + self.offset
        hand = desk.end_effector_position()
        if not self.reached and (np.linalg.norm(target - hand) > 0.1 or abs(target[2] - hand[2]) > 0.05):
            return proportional_step(hand, target, APPROACH_GAINS), 0.0
        self.reached = True
        if block[2] > 0.1:  # (always, on the desk or falling past its top)
            return proportional_step(hand, block - 2.0 * self.offset, 3.0), 0.0
        return np.zeros(3), 0.0


SCRIPTS = {
    "push_red": ButtonScript, "push_green": ButtonScript, "push_blue": ButtonScript,
    "open_slide": SlideScript, "open_drawer": DrawerScript,
    "upright_block_off_table": PushOffTableScript, "flat_block_off_table": PushOffTableScript,
}


def vp2_robodesk_script(task: str) -> VP2RoboDeskScript:
    if task not in SCRIPTS:
        raise ValueError(f"no VP² RoboDesk script for {task!r}; valid tasks: {', '.join(SCRIPTS)}")
    return SCRIPTS[task](task)
