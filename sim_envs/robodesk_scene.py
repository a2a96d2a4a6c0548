"""The RoboDesk scene (the ``robodesk`` package's ``desk.xml``, loaded with plain mujoco) and its arm controller.

The model is changed only for speed: implicit-fast integration at a coarser timestep, fewer collision pairs (pairs
that never touched in the original), gravity compensation inside ``mj_step``, collision hulls drawn for the arm, and
coarser tessellation of round geoms. The controller is the original's action conversion with its inverse kinematics
replaced by one damped least-squares step per control update, which respects the arm's joint limits (the original's
ignored them, and no script could open the drawer).

Invariants: the commanded hand motion per action is the original's calibration; an IK step never pushes a joint
further past its limit.
Why each change, and what it measured: docs/decisions/robodesk-env.md.
"""
from __future__ import annotations

import importlib.util
import os
from dataclasses import dataclass

import mujoco
import numpy as np

ARM_JOINTS = tuple(f"panda0_joint{i}" for i in range(1, 8))
IK_JOINTS = ARM_JOINTS[:6]  # the original's IK moves joints 1-6; the wrist (joint 7) follows action[3]
NUM_ROBOT_JOINTS = 9  # seven arm joints and two fingers, each driven by one position actuator
END_EFFECTOR_SITE = "end_effector"
BLOCKS = ("ball", "upright_block", "flat_block")  # free bodies, each with a free joint of the same name
ARTICULATIONS = ("drawer_joint", "slide_joint", "red_light", "green_light", "blue_light")
ROBOT_INIT_QPOS = np.array([-0.30, -0.4, 0.28, -2.5, 0.13, 1.87, 0.91, 0.01, 0.01])
ROBOT_COLOR = (0.95, 0.99, 0.92, 1.0)  # the visual meshes' colour, given to the hulls drawn in their place
RENDER_GROUP_ROBOT = 0  # where the robot's drawn geoms go (the original draws groups 0-2)
HIDDEN_GROUP = 5  # never drawn
ROBOT_CONTYPE = 2  # a contact bit of the robot's own, so that its links skip testing each other


def desk_xml_path() -> str:
    """``assets/desk.xml`` of the installed ``robodesk`` package, found without importing it (it imports ``gym``)."""
    spec = importlib.util.find_spec("robodesk")
    if spec is None or not spec.submodule_search_locations:
        raise ModuleNotFoundError(
            "the RoboDesk scene needs the robodesk package's assets: pip install --no-deps robodesk==1.0.0")
    return os.path.join(spec.submodule_search_locations[0], "assets", "desk.xml")


@dataclass
class DeskScene:
    model: mujoco.MjModel
    end_effector_site: int
    ik_dofs: np.ndarray  # (6,) dof indices of joints 1-6
    robot_body_ids: np.ndarray
    block_body_ids: np.ndarray  # (3,) in BLOCKS order
    block_qpos_addresses: np.ndarray  # (3,) start of each free joint's 7 qpos
    articulation_qpos_addresses: np.ndarray  # (5,) in ARTICULATIONS order

    def qpos_address(self, joint: str) -> int:
        return int(self.model.joint(joint).qposadr[0])


def build_desk_scene(physics_timestep: float, as_package: bool = False) -> DeskScene:
    """``as_package``: the physics of desk.xml untouched (its 2 ms Euler steps, every collision pair, no gravcomp:
    the package's controller cancels gravity itself); only the drawing changes."""
    spec = mujoco.MjSpec.from_file(desk_xml_path())
    if not as_package:
        for body in spec.bodies:
            if body.name.startswith("panda0_"):
                body.gravcomp = 1.0  # set before compiling: the compiler decides whether gravcomp runs at all
        for guided in ("drawer", "slide"):  # they run in guides and never touch the desk frame
            exclude = spec.add_exclude()
            exclude.bodyname1, exclude.bodyname2 = "desk", guided
    model = spec.compile()
    robot_bodies = [b for b in range(model.nbody) if model.body(b).name.startswith("panda0_")]
    if not as_package:
        model.opt.timestep = physics_timestep
        model.opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        for geom in range(model.ngeom):
            if model.geom_bodyid[geom] in robot_bodies and (model.geom_contype[geom] or model.geom_conaffinity[geom]):
                # Robot geoms touch everything else but not each other: (2 & 1) | (1 & 2) = 0 between two of them.
                model.geom_contype[geom], model.geom_conaffinity[geom] = ROBOT_CONTYPE, 1
    _draw_robot_with_hulls(model, set(robot_bodies))
    model.vis.quality.numslices, model.vis.quality.numstacks = 16, 8  # coarser cylinders and spheres: 6 -> 4 ms a frame
    return DeskScene(
        model=model,
        end_effector_site=model.site(END_EFFECTOR_SITE).id,
        ik_dofs=np.array([model.joint(name).dofadr[0] for name in IK_JOINTS]),
        robot_body_ids=np.array(robot_bodies),
        block_body_ids=np.array([model.body(name).id for name in BLOCKS]),
        block_qpos_addresses=np.array([model.joint(name).qposadr[0] for name in BLOCKS]),
        articulation_qpos_addresses=np.array([model.joint(name).qposadr[0] for name in ARTICULATIONS]),
    )


def _draw_robot_with_hulls(model: mujoco.MjModel, robot_bodies: set[int]) -> None:
    """Swap each heavy robot visual mesh for the collision hull of the same link (same pose, same colour)."""
    for geom in range(model.ngeom):
        if model.geom_bodyid[geom] not in robot_bodies or model.geom_type[geom] != mujoco.mjtGeom.mjGEOM_MESH:
            continue
        mesh_name = model.mesh(model.geom_dataid[geom]).name
        if mesh_name.endswith("_viz") and mesh_name != "finger_viz":
            model.geom_group[geom] = HIDDEN_GROUP
        elif mesh_name.endswith("_col"):
            model.geom_group[geom] = RENDER_GROUP_ROBOT
            model.geom_rgba[geom] = ROBOT_COLOR


def inverse_3x3(matrix: np.ndarray) -> np.ndarray:
    """The inverse of an invertible 3×3 matrix by cofactors. Not np.linalg.inv: a LAPACK call through a multithreaded
    OpenBLAS took 5 ms instead of 12 µs whenever the cores were busy (its threads wait for a free core), which made
    a RoboDesk step 10× slower (138 vs 14 ms) beside a training job; the IK inverts 20 of these per action."""
    (a, b, c), (d, e, f), (g, h, i) = matrix
    cofactors = np.array([[e * i - f * h, c * h - b * i, b * f - c * e],
                          [f * g - d * i, a * i - c * g, c * d - a * f],
                          [d * h - e * g, b * g - a * h, a * e - b * d]])
    return cofactors / (a * cofactors[0, 0] + b * cofactors[1, 0] + c * cofactors[2, 0])


@dataclass(frozen=True)
class ArmControllerConfig:
    end_effector_step_m: float = 0.01  # target offset per control update at |action| = 1 (the original's scale)
    wrist_step: float = 0.02  # the wrist target moves by this share of its range per control update
    ik_damping: float = 1e-3  # damped least squares: keeps the step bounded near singular arm poses
    # Joint limits (the original's IK ignored them: with the elbow folded against its limit, a target towards the
    # robot moved the other joints by their share of a step the elbow could not take, and the hand rose instead):
    limit_margin: float = 0.15  # rad: within this of a limit the null space pulls the joint back ...
    limit_gain: float = 0.05  # ... by up to this many rad per control update, without moving the hand
    limit_lock_tolerance: float = 0.01  # rad: a joint this close to a limit, stepping further, is held out of the step


class ArmController:
    """The original's ``_convert_action``: an end-effector target 1 cm × action[:3] from where the hand is now,
    the wrist nudged by action[3], the fingers set absolutely by action[4]; the IK step respects joint limits."""

    def __init__(self, scene: DeskScene, config: ArmControllerConfig):
        self.scene, self.config = scene, config
        model = scene.model
        self._ctrl_low, self._ctrl_high = model.actuator_ctrlrange[:NUM_ROBOT_JOINTS].T.copy()
        self._jac_pos = np.zeros((3, model.nv))
        ik_joints = model.dof_jntid[scene.ik_dofs]
        if not (model.jnt_qposadr[ik_joints] == np.arange(6)).all() or not (scene.ik_dofs == np.arange(6)).all():
            raise ValueError("the arm's IK joints must come first in qpos and qvel, as in desk.xml")
        self._joint_low, self._joint_high = model.jnt_range[ik_joints].T.copy()

    def _limit_pull(self, q: np.ndarray) -> np.ndarray:
        """Joint velocities away from nearby limits: zero outside the margin, growing linearly to the gain at it."""
        cfg = self.config
        low_depth = np.clip((self._joint_low + cfg.limit_margin - q) / cfg.limit_margin, 0.0, 1.0)
        high_depth = np.clip((q - (self._joint_high - cfg.limit_margin)) / cfg.limit_margin, 0.0, 1.0)
        return cfg.limit_gain * (low_depth - high_depth)

    def _ik_step(self, jac: np.ndarray, offset: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Damped least-squares joint step for ``offset`` plus the limit pull projected into the null space; joints
        at a limit that the step would push further are held still and the step is solved again without them."""
        cfg = self.config
        free = np.ones(jac.shape[1], dtype=bool)
        limit_pull = self._limit_pull(q)
        for _ in range(2):
            jac_free = jac * free
            normal = jac_free @ jac_free.T
            normal.flat[::4] += cfg.ik_damping**2
            pinv = jac_free.T @ inverse_3x3(normal)  # (6, 3)
            pull = limit_pull * free
            step = pinv @ offset + pull - pinv @ (jac_free @ pull)
            blocked = free & (((q <= self._joint_low + cfg.limit_lock_tolerance) & (step < 0))
                              | ((q >= self._joint_high - cfg.limit_lock_tolerance) & (step > 0)))
            if not blocked.any():
                break
            free &= ~blocked
        return step

    def joint_targets(self, data: mujoco.MjData, action: np.ndarray) -> np.ndarray:
        """Position-actuator targets for the 9 robot joints; needs kinematics up to date with ``data.qpos``."""
        cfg, low, high = self.config, self._ctrl_low, self._ctrl_high
        targets = data.qpos[:NUM_ROBOT_JOINTS].copy()
        mujoco.mj_jacSite(self.scene.model, data, self._jac_pos, None, self.scene.end_effector_site)
        jac = self._jac_pos[:, :6]  # (3, 6): the end effector's linear velocity per IK joint velocity
        targets[:6] += self._ik_step(jac, cfg.end_effector_step_m * action[:3], targets[:6])
        # The wrist: action[3] mapped from [-1, 1] onto its control range, a share of that added to where it is.
        wrist_delta = (action[3] + 1.0) * (high[6] - low[6]) / 2.0 + low[6]
        targets[6] = min(max(targets[6] + cfg.wrist_step * wrist_delta, low[6]), high[6])
        # The fingers: action[4] mapped from [-1, 1] onto their control range, as an absolute target.
        targets[7:9] = (action[4] + 1.0) * (high[7] - low[7]) / 2.0 + low[7]
        return targets


def update_kinematics(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """Positions and the quantities ``mj_jacSite`` reads, for the current qpos, without collision or dynamics."""
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
