"""The RoboDesk scene (the ``robodesk`` package's ``desk.xml``, loaded with plain mujoco) and its arm controller.

Changes to the model, all for speed, none to what the task sees at 64×64:
- implicit-fast integration at a coarser timestep (the arm's joints are heavily damped position servos, which
  implicit damping keeps stable far beyond the original's 2 ms);
- gravity compensation through ``body_gravcomp`` on the robot, computed inside ``mj_step``, where the original wrote
  ``qfrc_bias`` into ``qfrc_applied`` from Python before every 2 ms step (the same gravity term, minus Coriolis forces
  that are negligible at these speeds), so physics runs in chunks with no Python in between;
- the arm and hand are drawn with their collision hulls (~150 vertices a link) instead of their visual meshes
  (~70k vertices in all), which cost ~20 ms a frame on a software rasteriser; the fingers keep their visual mesh.

The controller is the original's action conversion with its inverse kinematics replaced: dm_control solved the
end-effector target to 1e-14 with up to 100 Gauss-Newton iterations every 20 ms; for a 1 cm target one damped
least-squares step from the current joints gives the same joints to second order.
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


def desk_xml_path() -> str:
    """``assets/desk.xml`` of the installed ``robodesk`` package, found without importing it (it imports ``gym``)."""
    spec = importlib.util.find_spec("robodesk")
    if spec is None or not spec.submodule_search_locations:
        raise ModuleNotFoundError("the RoboDesk scene needs the robodesk package's assets: pip install --no-deps robodesk==1.0.0")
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


def build_desk_scene(physics_timestep: float) -> DeskScene:
    model = mujoco.MjModel.from_xml_path(desk_xml_path())
    model.opt.timestep = physics_timestep
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    robot_bodies = [b for b in range(model.nbody) if model.body(b).name.startswith("panda0_")]
    model.body_gravcomp[robot_bodies] = 1.0
    _draw_robot_with_hulls(model, set(robot_bodies))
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


@dataclass(frozen=True)
class ArmControllerConfig:
    end_effector_step_m: float = 0.01  # target offset per control update at |action| = 1 (the original's scale)
    wrist_step: float = 0.02  # the wrist target moves by this share of its range per control update
    ik_damping: float = 1e-3  # damped least squares: keeps the step bounded near singular arm poses


class ArmController:
    """The original's ``_convert_action``: an end-effector target 1 cm × action[:3] from where the hand is now,
    the wrist nudged by action[3], the fingers set absolutely by action[4]."""

    def __init__(self, scene: DeskScene, config: ArmControllerConfig):
        self.scene, self.config = scene, config
        model = scene.model
        self._ctrl_low, self._ctrl_high = model.actuator_ctrlrange[:NUM_ROBOT_JOINTS].T.copy()
        self._jac_pos = np.zeros((3, model.nv))
        self._ik_qpos = np.array([model.jnt_qposadr[model.dof_jntid[dof]] for dof in scene.ik_dofs])

    def joint_targets(self, data: mujoco.MjData, action: np.ndarray) -> np.ndarray:
        """Position-actuator targets for the 9 robot joints; needs kinematics up to date with ``data.qpos``."""
        model, scene, cfg = self.scene.model, self.scene, self.config
        targets = data.qpos[:NUM_ROBOT_JOINTS].copy()
        mujoco.mj_jacSite(model, data, self._jac_pos, None, scene.end_effector_site)
        jac = self._jac_pos[:, scene.ik_dofs]  # (3, 6)
        offset = cfg.end_effector_step_m * action[:3]
        damped = jac @ jac.T + cfg.ik_damping**2 * np.eye(3)
        targets[:6] = data.qpos[self._ik_qpos] + jac.T @ np.linalg.solve(damped, offset)
        wrist_range = self._ctrl_high[6] - self._ctrl_low[6]
        wrist_delta = (action[3] + 1.0) * wrist_range / 2.0 + self._ctrl_low[6]  # action in [-1, 1] -> ctrlrange
        targets[6] = np.clip(data.qpos[6] + cfg.wrist_step * wrist_delta, self._ctrl_low[6], self._ctrl_high[6])
        fingers = (action[4] + 1.0) * (self._ctrl_high[7] - self._ctrl_low[7]) / 2.0 + self._ctrl_low[7]
        targets[7:9] = fingers
        return targets


def update_kinematics(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """Positions and the quantities ``mj_jacSite`` reads, for the current qpos, without collision or dynamics."""
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
