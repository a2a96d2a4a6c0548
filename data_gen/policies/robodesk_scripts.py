"""Scripted proportional controllers for the seven RoboDesk tasks (the VP² protocol's per-task scripts, run with
Gaussian action noise for training data and noise-free for task goals).

Each script is a short list of fingertip waypoints computed from privileged simulator state (button, handle and block
positions), walked in order: every step the action is the gain times the remaining offset, clipped to [-1, 1]; the
next waypoint starts once the fingertips are within its tolerance, and the last is held. The gripper stays closed and
the wrist still unless a waypoint says otherwise.

Invariants: a script's actions are a function of the simulator state it reads (the same reset, the same noise-free
actions). How each task is solved, and why each waypoint is where it is (the slide's friction, the drawer's
grasp, the flat block's push line, the upright block's grasp): docs/decisions/robodesk-scripts.md.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from data_gen.policies.base import Policy
from sim_envs.robodesk_scene import BLOCKS

TASK_OF_ENV_ID = {
    "vp2/RoboDesk-PushRed-v1": "push_red",
    "vp2/RoboDesk-PushGreen-v1": "push_green",
    "vp2/RoboDesk-PushBlue-v1": "push_blue",
    "vp2/RoboDesk-OpenSlide-v1": "open_slide",
    "vp2/RoboDesk-OpenDrawer-v1": "open_drawer",
    "vp2/RoboDesk-UprightBlockOffTable-v1": "upright_block_off_table",
    "vp2/RoboDesk-FlatBlockOffTable-v1": "flat_block_off_table",
}

DESK_TOP_Z = 0.76  # the desk top's upper face
DESK_FRONT_Y = 0.575  # the desk top's front edge (the robot stands at lower y)
DESK_RIGHT_X = 0.6  # the desk top's +x edge


@dataclass(frozen=True)
class Waypoint:
    position: tuple[float, float, float]  # fingertip target, metres
    tolerance_m: float = 0.02  # the next waypoint starts once the fingertips are this close ...
    settle_steps: int = 0  # ... and have stayed this many more steps (e.g. for the fingers to close)
    gripper: float = -1.0  # -1 closed (the narrowest hand), 1 open
    speed: float = 1.0  # largest |action| per axis on the way here
    fingers_across: tuple[float, float, float] | None = None  # turn the wrist so the fingers open across this axis
    lift_bias: float = 0.0  # added to the z action: carrying a block, the arm's servo sags by about this much action


@dataclass(frozen=True)
class RoboDeskScriptConfig:
    gain: float = 10.0  # action per metre of remaining offset
    wrist_rad_per_action: float = 0.64  # how far action[3] = 1 turns the wrist in one step
    edge_clearance_m: float = 0.05  # below DESK_TOP_Z + this, the hand stays in front of the desk's edge
    edge_margin_m: float = 0.02  # ... by this much
    # push_*: approach height above the button's top, and how far below its top the hand aims while pressing
    button_approach_m: float = 0.1
    button_press_m: float = 0.08  # deep enough that the press saturates the action
    button_sunk_m: float = 0.0  # fingertip centre this far below the button's rest top: pressed
    button_hold_speed: float = 0.3  # |action| while holding it down
    # open_slide: start in front of the handle and to its left, then push it along +x
    slide_start_x_m: float = 0.06
    slide_start_y_m: float = 0.06
    slide_start_tolerance_m: float = 0.05
    slide_line_tolerance_m: float = 0.02
    slide_height_m: float = 0.0  # above the handle site (the handle bar spans ±8 cm)
    # the push line lies this far behind the bar's centre (towards the slide's panel): the hand drifts in y under
    # the push, and on the bar's front it slides off in front (30/40 noise-free seeds solved in 40 steps at 0, 40/40
    # from 0.015 to 0.03); behind the centre it stays on the bar or slips into the gap, where the upper strut
    # catches the hand
    slide_line_behind_m: float = 0.02
    slide_contact_x_m: float = 0.03  # fingertip centre to the handle's centre while pushing
    slide_open_qpos: float = 0.6  # push until the slide joint would be here (success needs > 0.55)
    # open_drawer: grasp the handle's bar from above, fingers open across it, then pull
    # fingertips below the bar's centre; solved of 50 seeds at -0.005: 27, -0.01: 48, -0.015: 50, -0.02: 50
    drawer_grasp_z_m: float = -0.015
    drawer_approach_m: float = 0.08  # above the grasp point before descending
    drawer_pull_z_m: float = 0.0  # the pull aims this far below the grasp: pulling towards the robot lifts the hand
    drawer_pull_speed: float = 1.0
    drawer_open_qpos: float = -0.3  # pull until the drawer joint would be here (success needs < -0.2)
    # flat_block_off_table: pre-push clearance on the block's -x side, approach height, push overshoot
    block_contact_x_m: float = 0.04
    block_approach_m: float = 0.1
    push_beyond_edge_m: float = 0.2
    # (fingertip height above the desk before the push, its tolerance, the push's target height): the push aims
    # low because the extending arm lifts the hand (by ~3 cm towards the desk's edge, enough to ride over the 3 cm
    # block)
    flat_block_heights: tuple[float, float, float] = (0.012, 0.015, -0.01)
    # flat_block_off_table: the push line moves across the block's -x face against its yaw ...
    block_steer_m_per_rad: float = 0.15  # ... by this much per radian of yaw ...
    block_steer_margin_m: float = 0.01  # ... up to the face's half-width less this
    block_clear_y_m: float = 0.03  # and keeps this far (plus its half-width) from the upright block's reset y
    # upright_block_off_table: grasped from above and carried off the edge (see the module docstring)
    upright_grasp_depth_m: float = 0.04  # the pinch point below the block's top
    upright_grasp_insert_m: float = 0.03  # the tips this far beyond the pinch point along the fingers
    upright_grasp_approach_m: float = 0.18  # above the grasp point before descending (lower, the fingers hit the top)
    upright_approach_tolerance_m: float = 0.1  # the descent starts this close to it: saves a step of the 15
    upright_carry_lift_m: float = 0.15  # the carry aims this far above the grasp height at rest ...
    upright_carry_lift_bias: float = 0.6  # ... with this z action added: holding the block, the arm's servo sags
    upright_carry_beyond_edge_m: float = 0.15  # ... and this far beyond the desk's +x edge, ...
    upright_release_beyond_edge_m: float = 0.03  # ... until the block's centre is this far beyond it: let go


class RoboDeskScript(Policy):
    """The noise-free scripted controller of one RoboDesk task (see the module docstring)."""

    def __init__(self, task: str, config: RoboDeskScriptConfig | None = None):
        if task not in PLANNERS:
            raise ValueError(f"no RoboDesk script for {task!r}; valid tasks: {', '.join(PLANNERS)}")
        self.task = task
        self.config = config or RoboDeskScriptConfig()

    def reset(self, env, rng, episode_index):
        super().reset(env, rng, episode_index)
        self._current, self._settled = 0, 0

    def act(self, env, observation):
        cfg, desk = self.config, env.unwrapped
        # Re-planned every step from the current state, so a pushed block's line is followed; the handles' push
        # and pull targets are the same from any state (handle position minus joint position is constant).
        self.waypoints = PLANNERS[self.task](desk, cfg)
        tips = fingertips(desk)
        while self._current < len(self.waypoints) - 1:
            waypoint = self.waypoints[self._current]
            if np.linalg.norm(np.subtract(waypoint.position, tips)) >= waypoint.tolerance_m:
                break
            if self._settled < waypoint.settle_steps:
                self._settled += 1
                break
            self._current, self._settled = self._current + 1, 0
        waypoint = self.waypoints[self._current]
        action = np.zeros(5)
        push = cfg.gain * np.subtract(waypoint.position, tips)
        if tips[2] < DESK_TOP_Z + cfg.edge_clearance_m and tips[1] < DESK_FRONT_Y:
            # Low and in front of the desk (as after some resets): rise before moving in over the edge.
            push[1] = min(push[1], cfg.gain * (DESK_FRONT_Y - cfg.edge_margin_m - tips[1]))
        action[:3] = np.clip(push, -waypoint.speed, waypoint.speed)
        action[2] += waypoint.lift_bias
        if waypoint.fingers_across is not None:
            action[3] = wrist_turn(desk, np.asarray(waypoint.fingers_across, dtype=float)) / cfg.wrist_rad_per_action
        action[4] = waypoint.gripper
        return np.clip(action, -1.0, 1.0)


def wrist_turn(desk, across: np.ndarray) -> float:
    """Wrist angle (rad) that makes the finger-opening axis perpendicular to ``across``: one Newton step on
    f·across, where turning the wrist by dθ about its joint axis k moves the finger axis f by (k × f) dθ."""
    model, data = desk.model, desk.data
    fingers = data.xpos[model.body("panda0_leftfinger").id] - data.xpos[model.body("panda0_rightfinger").id]
    fingers /= np.linalg.norm(fingers)
    axis = hand_axis(desk)
    rate = float(np.cross(axis, fingers) @ across)
    error = float(fingers @ across)
    if abs(rate) < 1e-3:  # the hand points along ``across``: turning the wrist cannot help
        return 0.0
    return -error / rate


def hand_axis(desk) -> np.ndarray:
    """The wrist joint's axis: the unit vector along which the fingers point (tilted by the reset, not the action)."""
    return desk.data.xaxis[desk.model.joint("panda0_joint7").id].copy()


def fingertips(desk) -> np.ndarray:
    """Midpoint of the two fingertip capsules: the point that touches things, ~5 cm beyond the end-effector site
    along the hand (the hand's tilt varies from reset to reset, so the site's offset to the tips does too).
    An action moves it as it moves the site: over one step the hand's orientation hardly changes."""
    model, data = desk.model, desk.data
    tips = []
    for finger in ("panda0_leftfinger", "panda0_rightfinger"):
        body = model.body(finger).id
        geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] == body and model.geom_contype[g]]
        tips.append(data.geom_xpos[max(geoms, key=lambda g: model.geom_pos[g][2])])  # furthest along the finger
    return (tips[0] + tips[1]) / 2.0


# --- per-task waypoints, from the current state ----------------------------------------------------------------------
def _body_position(desk, name: str) -> np.ndarray:
    return desk.data.xpos[desk.model.body(name).id].copy()


def _site_position(desk, name: str) -> np.ndarray:
    return desk.data.site_xpos[desk.model.site(name).id].copy()


def _joint_qpos(desk, name: str) -> float:
    return float(desk.data.qpos[desk.model.joint(name).qposadr[0]])


def _button_top(desk, color: str) -> np.ndarray:
    """Top centre of the button's collision cylinder at rest (unpressed), on the body its joint moves."""
    model, data = desk.model, desk.data
    joint = model.joint(f"{color}_button")
    body = model.jnt_bodyid[joint.id]
    geom = next(g for g in range(model.ngeom) if model.geom_bodyid[g] == body and model.geom_contype[g])
    pressed = float(data.qpos[joint.qposadr[0]]) * model.jnt_axis[joint.id]  # how far it sank
    return data.geom_xpos[geom] - pressed + np.array([0.0, 0.0, model.geom_size[geom][1]])


def _plan_push_button(color: str):
    def plan(desk, cfg: RoboDeskScriptConfig) -> list[Waypoint]:
        top = _button_top(desk, color)
        press = top - [0.0, 0.0, cfg.button_press_m]
        # Once the fingertips are below the rest top (the button sunk), press on gently: a full press drives the
        # arm along its null space (at the far red button into a wrist limit) until the hand tilts off the button,
        # and no press at all lets the button's spring lift the hand.
        pressed_tolerance = cfg.button_press_m - cfg.button_sunk_m
        return [Waypoint(tuple(top + [0.0, 0.0, cfg.button_approach_m]), 0.03),
                Waypoint(tuple(press), pressed_tolerance),
                Waypoint(tuple(press), speed=cfg.button_hold_speed)]
    return plan


def _plan_open_slide(desk, cfg: RoboDeskScriptConfig) -> list[Waypoint]:
    handle = _site_position(desk, "slide_handle") + [0.0, cfg.slide_line_behind_m, 0.0]
    behind = handle + [-cfg.slide_start_x_m, 0.0, cfg.slide_height_m]  # in line with the handle, on its -x side
    travel = cfg.slide_open_qpos - _joint_qpos(desk, "slide_joint")  # slide_joint moves along +x
    # Reach the line from in front (lower y), clear of the handle, then push along it.
    return [Waypoint(tuple(behind - [0.0, cfg.slide_start_y_m, 0.0]), cfg.slide_start_tolerance_m),
            Waypoint(tuple(behind), cfg.slide_line_tolerance_m),
            Waypoint(tuple(handle + [travel - cfg.slide_contact_x_m, 0.0, cfg.slide_height_m]))]


def _drawer_bar(desk) -> np.ndarray:
    """Centre of the handle's bar: the drawer capsule that lies furthest towards the robot (lowest y)."""
    model, data = desk.model, desk.data
    body = model.body("drawer").id
    capsules = [g for g in range(model.ngeom) if model.geom_bodyid[g] == body
                and model.geom_type[g] == 3 and model.geom_contype[g]]  # 3: mjGEOM_CAPSULE
    return data.geom_xpos[min(capsules, key=lambda g: data.geom_xpos[g][1])].copy()


def _plan_open_drawer(desk, cfg: RoboDeskScriptConfig) -> list[Waypoint]:
    grasp = _drawer_bar(desk) + [0.0, 0.0, cfg.drawer_grasp_z_m]
    travel = cfg.drawer_open_qpos - _joint_qpos(desk, "drawer_joint")  # drawer_joint moves along +y
    across_bar = (1.0, 0.0, 0.0)  # the bar lies along x
    return [Waypoint(tuple(grasp + [0.0, 0.0, cfg.drawer_approach_m]), 0.03, gripper=1.0, fingers_across=across_bar),
            Waypoint(tuple(grasp), 0.015, gripper=1.0, fingers_across=across_bar),
            Waypoint(tuple(grasp), 0.03, settle_steps=1, gripper=-1.0),
            Waypoint(tuple(grasp + [0.0, travel, cfg.drawer_pull_z_m]), speed=cfg.drawer_pull_speed)]


def _block_half_sizes(desk, block: str) -> np.ndarray:
    model = desk.model
    body = model.body(block).id
    geom = next(g for g in range(model.ngeom) if model.geom_bodyid[g] == body and model.geom_contype[g])
    return model.geom_size[geom].copy()


def _block_axes(desk, block: str) -> np.ndarray:
    """(3, 3) the block's body axes as columns, in world coordinates."""
    return desk.data.xmat[desk.model.body(block).id].reshape(3, 3).copy()


def _push_face(desk, block: str) -> tuple[np.ndarray, float, float]:
    """The block's body axis closest to world +x (turned to point along +x), the half-size along it, and the
    half-size across it in the desk plane: the pushed face is the one at -axis · half."""
    axes, half = _block_axes(desk, block), _block_half_sizes(desk, block)
    along = int(np.argmax(np.abs(axes[0])))
    across = max((i for i in range(3) if i != along), key=lambda i: abs(axes[1, i]))
    return axes[:, along] * np.sign(axes[0, along]), float(half[along]), float(half[across])


def _flat_push_line_y(desk, cfg: RoboDeskScriptConfig) -> float:
    """The y at which to push the flat block's -x face: the face's centre, moved across it against the block's
    yaw. A push at the centre of a yawed face turns the block further and steers it sideways (until the hand
    slips past it or it sweeps into the upright block); pushing on the side the face leads by turns it back. The
    line never comes within the upright block's half-width plus a clearance of that block's reset y (the upright
    block lies at higher y: reset y 0.785-0.835 against the flat block's 0.635-0.705)."""
    position = _body_position(desk, "flat_block")
    axis, half_along, half_across = _push_face(desk, "flat_block")
    yaw = float(np.arctan2(axis[1], axis[0]))
    limit = max(0.0, half_across - cfg.block_steer_margin_m)
    y = float(position[1] - half_along * axis[1]) + float(np.clip(cfg.block_steer_m_per_rad * yaw, -limit, limit))
    upright_y = float(desk.reset_block_positions[BLOCKS.index("upright_block")][1])
    return min(y, upright_y - _block_half_sizes(desk, "upright_block")[1] - cfg.block_clear_y_m)


def _plan_flat_block_off_table(desk, cfg: RoboDeskScriptConfig) -> list[Waypoint]:
    position = _body_position(desk, "flat_block")
    contact_z, tolerance, push_z = cfg.flat_block_heights
    _, half_along, _ = _push_face(desk, "flat_block")  # the face the push meets, however the block has turned
    y = _flat_push_line_y(desk, cfg)
    contact = np.array([position[0] - half_along - cfg.block_contact_x_m, y, DESK_TOP_Z + contact_z])
    beyond = np.array([DESK_RIGHT_X + cfg.push_beyond_edge_m, y, DESK_TOP_Z + push_z])
    return [Waypoint(tuple(contact + [0.0, 0.0, cfg.block_approach_m]), 0.03),
            Waypoint(tuple(contact), tolerance),
            Waypoint(tuple(beyond))]


def _plan_upright_block_off_table(desk, cfg: RoboDeskScriptConfig) -> list[Waypoint]:
    """Grasp from above with the fingers opening level, lift while carrying over the edge, let go past it."""
    position = _body_position(desk, "upright_block")
    half_height = _block_half_sizes(desk, "upright_block")[2]
    rest = desk.reset_block_positions[BLOCKS.index("upright_block")]
    # The pinch point on the block's axis, and the tips beyond it along the fingers, so the block sits between the
    # pads rather than at the very tips (where it slid out along the tilted fingers).
    pinch = np.array([position[0], position[1], position[2] + half_height - cfg.upright_grasp_depth_m])
    grasp = pinch + cfg.upright_grasp_insert_m * hand_axis(desk)
    carry = np.array([DESK_RIGHT_X + cfg.upright_carry_beyond_edge_m, position[1],
                      rest[2] + half_height - cfg.upright_grasp_depth_m + cfg.upright_carry_lift_m])
    if position[0] > DESK_RIGHT_X + cfg.upright_release_beyond_edge_m:
        carry = fingertips(desk)  # the block's centre is past the edge: the carry is done, let go here
    level = (0.0, 0.0, 1.0)  # fingers opening across z: both tips at one height, whatever the hand's tilt
    return [Waypoint(tuple(grasp + [0.0, 0.0, cfg.upright_grasp_approach_m]), cfg.upright_approach_tolerance_m,
                     gripper=1.0, fingers_across=level),
            Waypoint(tuple(grasp), 0.03, gripper=1.0, fingers_across=level),
            Waypoint(tuple(grasp), 0.03, settle_steps=1, gripper=-1.0),
            Waypoint(tuple(carry), 0.03, lift_bias=cfg.upright_carry_lift_bias),
            Waypoint(tuple(carry), gripper=1.0)]


PLANNERS = {
    "push_red": _plan_push_button("red"),
    "push_green": _plan_push_button("green"),
    "push_blue": _plan_push_button("blue"),
    "open_slide": _plan_open_slide,
    "open_drawer": _plan_open_drawer,
    "upright_block_off_table": _plan_upright_block_off_table,
    "flat_block_off_table": _plan_flat_block_off_table,
}
