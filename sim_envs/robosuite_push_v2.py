"""``vp2/RobosuitePush-v2``: the benchmark's push (VP²'s PushCenterMulti) as VP² runs it, fast.

Contract: the scene, objects (density 1000, friction 0.7), placement, reset noise, gripper and camera
(``agentview_shift_2``, anti-aliased by 2× supersampling) are the fork's; one action is 1 s of robosuite's
OSC_POSITION (kp 150, critically damped, ±0.05 m from the hand's achieved pose, torques within the Panda motors'
range). The controller runs inside MuJoCo: six site actuators pull the grip site to the goal with force
Λ(kp·e − kd·v), Λ and the nullspace posture torque refreshed every ``gain_update_steps`` physics steps.
``benchmarks/parity_robosuite.py`` holds it to the robosuite reference (``sim_envs.robosuite_reference``); the
decision record is docs/decisions/robosuite-push-v2.md. State = physics state + object materials, restored exactly.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import mujoco
import numpy as np

from sim_envs.base import (
    VP2Env, check_state_size, get_state_with_materials, physics_state_size, set_state_with_materials,
)
from sim_envs.render import RenderConfig, Renderer
from sim_envs.robosuite_scene import (
    PUSH_CENTER_MULTI, ROBOT_INIT_QPOS, TABLE_TOP_Z, TEXTURE_SETS, VP2_CAMERA, RENDER_GROUP, build_push_center_scene,
)

ENV_ID = "vp2/RobosuitePush-v2"
SUCCESS_DISTANCE_M = 0.05
GRIPPER_INIT_QPOS = np.array([0.020833, -0.020833])  # robosuite's PandaGripper.init_qpos
GRIPPER_SPEED = 0.01  # robosuite's PandaGripper.speed: the gripper command moves this much per action


@dataclass(frozen=True)
class RobosuitePushV2Config:
    physics_timestep: float = 0.01
    action_duration_s: float = 1.0  # VP²'s control_freq 1 Hz
    max_displacement_m: float = 0.05
    kp: float = 150.0
    damping_ratio: float = 1.0
    nullspace_kp: float = 10.0  # robosuite's posture gain in the OSC's nullspace
    joint_noise: float = 0.02  # robosuite's default initialization noise (gaussian, radians)
    gain_update_steps: int = 10  # physics steps between updates of Λ and the posture torque (robosuite: every step)
    arm_collisions: bool = False  # the arm links sweep above the objects; only hand, fingers, objects, table collide
    supersample: int = 2  # render at 2× and average 2×2 blocks: VP²'s frames are anti-aliased from 256×256
    textures: str = "vp2"  # the objects' images: the fork's own (vp2) or robosuite's stock ones (stock: task set 5)
    render: RenderConfig = field(default_factory=lambda: RenderConfig(camera=VP2_CAMERA, visible_geom_groups=(RENDER_GROUP,)))

    def __post_init__(self):
        steps = self.action_duration_s / self.physics_timestep
        if self.physics_timestep <= 0 or abs(steps - round(steps)) > 1e-9:
            raise ValueError(f"physics_timestep must divide action_duration_s ({self.action_duration_s}), "
                             f"got {self.physics_timestep}")
        if self.gain_update_steps < 1 or round(steps) % self.gain_update_steps:
            raise ValueError(f"gain_update_steps must be >= 1 and divide the {round(steps)} physics steps of an "
                             f"action, got {self.gain_update_steps}")
        if self.textures not in TEXTURE_SETS:
            raise ValueError(f"textures: unknown {self.textures!r}; valid choices: {', '.join(TEXTURE_SETS)}")
        if self.supersample < 1:
            raise ValueError(f"supersample must be >= 1, got {self.supersample}")


class RobosuitePushV2Env(VP2Env):
    """Panda under operational-space position control, four objects (cube, small cube, cylinder, ball)."""

    goal_conditioned = True

    def __init__(self, config: RobosuitePushV2Config | None = None, render_mode: str | None = "rgb_array"):
        self.config = config or RobosuitePushV2Config()
        cfg = self.config
        self.scene = build_push_center_scene(cfg.physics_timestep, cfg.arm_collisions, cfg.textures)
        self.model = self.scene.model
        self.data = mujoco.MjData(self.model)
        super().__init__(action_dim=4, state_dim=3 + 7 * len(PUSH_CENTER_MULTI), render_mode=render_mode)
        self._physics_size = physics_state_size(self.model)
        size = cfg.render.height * cfg.supersample
        self._renderer = Renderer(self.model, RenderConfig(**{**cfg.render.__dict__, "height": size, "width": size}))
        low, high = self.model.actuator_ctrlrange[self.scene.finger_actuators].T
        self._finger_bias, self._finger_weight = 0.5 * (high + low), 0.5 * (high - low)
        self._steps_per_action = int(round(cfg.action_duration_s / cfg.physics_timestep))
        self._jac_pos = np.zeros((3, self.model.nv))
        self._jac_rot = np.zeros((3, self.model.nv))
        self._mass = np.zeros((self.model.nv, self.model.nv))
        self._kd = 2.0 * cfg.damping_ratio * np.sqrt(cfg.kp)
        self._nullspace_kv = 2.0 * np.sqrt(cfg.nullspace_kp)  # robosuite's nullspace_torques
        # the controller's gains live in the model; a reset restores the compiled ones, so that what the reset's
        # forward pass leaves in the solver's warm start does not depend on the episode before
        self._compiled_gains = (self.model.actuator_gear.copy(), self.model.actuator_biasprm.copy())

    # --- simulator readouts ---------------------------------------------------------------------------------------
    def _reset_task(self, rng: np.random.Generator) -> None:
        model, data, scene, cfg = self.model, self.data, self.scene, self.config
        mujoco.mj_resetData(model, data)
        model.actuator_gear[:], model.actuator_biasprm[:] = self._compiled_gains
        data.qpos[scene.arm_qpos_addresses] = ROBOT_INIT_QPOS + rng.normal(0.0, cfg.joint_noise, size=7)
        data.qpos[[model.joint(f"gripper0_right_finger_joint{i}").qposadr[0] for i in (1, 2)]] = GRIPPER_INIT_QPOS
        for obj, (x, y, yaw), address in zip(PUSH_CENTER_MULTI, place_objects(rng), scene.object_qpos_addresses):
            bottom = obj.size[0] if obj.kind == "ball" else obj.size[-1]
            data.qpos[address:address + 3] = (x, y, TABLE_TOP_Z + 0.01 + bottom)
            data.qpos[address + 3:address + 7] = (np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2))
        # with repeats, as the fork draws them
        textures = rng.integers(len(scene.texture_material_ids), size=len(PUSH_CENTER_MULTI))
        model.geom_matid[scene.object_visual_geoms] = scene.texture_material_ids[textures]
        data.ctrl[scene.finger_actuators] = self._finger_bias  # robosuite's gripper command starts at 0
        mujoco.mj_forward(model, data)
        self.hold_pose()

    def hold_pose(self) -> None:
        """Goal = the grip site's achieved pose: what the controller pulls towards when no action has been given."""
        scene, data = self.scene, self.data
        data.mocap_pos[scene.goal_mocap_id] = data.site_xpos[scene.grip_site_id]
        mujoco.mju_mat2Quat(data.mocap_quat[scene.goal_mocap_id], data.site_xmat[scene.grip_site_id])

    def _set_osc_gains(self) -> None:
        """Six actuators along the eigenvectors of Λ_pos and Λ_ori, so that together they apply Λ(kp·e − kd·v), and
        robosuite's nullspace posture torque Nᵀ M (kp (q₀ − q) − kv q̇) as an applied force."""
        model, data, scene, cfg = self.model, self.data, self.scene, self.config
        mujoco.mj_jacSite(model, data, self._jac_pos, self._jac_rot, scene.grip_site_id)
        mujoco.mj_fullM(model, self._mass, data.qM)
        dofs = scene.arm_dofs
        mass = self._mass[dofs][:, dofs]
        mass_inverse = np.linalg.inv(mass)
        frame = np.empty(9)
        mujoco.mju_quat2Mat(frame, data.mocap_quat[scene.goal_mocap_id])
        frame = frame.reshape(3, 3)  # the goal frame, in which the actuators measure the error
        jacobian = np.vstack((self._jac_pos[:, dofs], self._jac_rot[:, dofs]))
        projected = jacobian @ mass_inverse @ jacobian.T
        gears = np.zeros((6, 6))
        # position, then orientation: robosuite's uncoupled opspace_matrices, both inverted and decomposed at once
        blocks = np.linalg.inv(np.stack((projected[:3, :3], projected[3:, 3:])))
        values, vectors = np.linalg.eigh(blocks)
        gears[:3, :3] = (frame.T @ vectors[0]).T
        gears[3:, 3:] = (frame.T @ vectors[1]).T
        stiffness = values.ravel()
        model.actuator_gear[scene.osc_actuators] = gears
        model.actuator_biasprm[scene.osc_actuators, 1] = -cfg.kp * stiffness
        model.actuator_biasprm[scene.osc_actuators, 2] = -self._kd * stiffness
        inertia_full = np.linalg.inv(projected)
        nullspace = np.eye(len(dofs)) - mass_inverse @ jacobian.T @ inertia_full @ jacobian
        error = ROBOT_INIT_QPOS - data.qpos[scene.arm_qpos_addresses]
        posture = mass @ (cfg.nullspace_kp * error - self._nullspace_kv * data.qvel[dofs])
        data.qfrc_applied[dofs] = nullspace.T @ posture

    def _apply_action(self, action: np.ndarray) -> None:
        cfg, scene, model, data = self.config, self.scene, self.model, self.data
        command = (data.ctrl[scene.finger_actuators] - self._finger_bias) / self._finger_weight
        command = np.clip(command + np.array([-1.0, 1.0]) * GRIPPER_SPEED * np.sign(action[3]), -1.0, 1.0)
        data.ctrl[scene.finger_actuators] = self._finger_bias + self._finger_weight * command
        self.hold_pose()
        data.mocap_pos[scene.goal_mocap_id] += cfg.max_displacement_m * action[:3]
        for _ in range(self._steps_per_action // cfg.gain_update_steps):
            # positions, Jacobians and mass matrix only: the solver's warm start must not see the previous gains
            mujoco.mj_fwdPosition(model, data)
            self._set_osc_gains()
            mujoco.mj_step(model, data, cfg.gain_update_steps)
        mujoco.mj_forward(model, data)  # readouts and frames describe the state after the action

    def _render_frame(self) -> np.ndarray:
        frame = self._renderer.render(self.data)
        if self.config.supersample == 1:
            return frame
        size = self.config.render.height  # the mean of each factor × factor block, rounded (OpenCV's area resize)
        return cv2.resize(frame, (size, size), interpolation=cv2.INTER_AREA)

    def _observation_state(self) -> np.ndarray:
        """Grip-site position, then each object's position and orientation quaternion."""
        objects = [self.data.qpos[a:a + 7] for a in self.scene.object_qpos_addresses]
        return np.concatenate([self.data.site_xpos[self.scene.grip_site_id], *objects])

    def get_state(self) -> np.ndarray:
        return get_state_with_materials(self.model, self.data, self.scene.object_visual_geoms)

    def set_state(self, state: np.ndarray) -> None:
        set_state_with_materials(self.model, self.data, self.scene.object_visual_geoms, state, ENV_ID)
        self._frame = None

    # --- task logic -----------------------------------------------------------------------------------------------
    def object_positions(self, state: np.ndarray | None = None) -> np.ndarray:
        """(4, 3) object positions, of the current simulation or of a saved state."""
        qpos = self.data.qpos if state is None else state[1:1 + self.model.nq]  # the state vector starts with time
        return np.stack([qpos[a:a + 3] for a in self.scene.object_qpos_addresses])

    def hand_position(self) -> np.ndarray:
        return self.data.site_xpos[self.scene.grip_site_id].copy()

    def score(self, goal_state: np.ndarray) -> float:
        """Max over the objects of the 3-D distance to the goal position, in metres (VP²'s compute_score)."""
        goal = check_state_size(goal_state, self._physics_size + len(PUSH_CENTER_MULTI), ENV_ID)
        return float(np.linalg.norm(self.object_positions() - self.object_positions(goal), axis=1).max())

    def success(self, goal_state: np.ndarray | None = None) -> bool:
        if goal_state is None:
            raise ValueError(f"{ENV_ID} success needs a goal_state: the task is to reach a goal arrangement")
        return self.score(goal_state) < SUCCESS_DISTANCE_M

    def close(self) -> None:
        if getattr(self, "_renderer", None) is not None:
            self._renderer.close()
            self._renderer = None


def place_objects(rng: np.random.Generator) -> list[tuple[float, float, float]]:
    """robosuite's UniformRandomSampler as the fork configures it: x ∈ [-0.1, 0.3], y ∈ [-0.15, 0.15] about the table
    centre, objects in order, each redrawn while it is within the sum of horizontal radii of one placed before, and a
    uniform yaw for every object."""
    placed: list[tuple[float, float, float]] = []
    poses = []
    for obj in PUSH_CENTER_MULTI:
        radius = float(np.hypot(*obj.size[:2])) if obj.kind == "box" else obj.size[0]
        for _ in range(5000):
            x, y = rng.uniform(-0.1, 0.3), rng.uniform(-0.15, 0.15)
            if all(np.hypot(x - px, y - py) > radius + pr for px, py, pr in placed):
                break
        else:
            raise RuntimeError("could not place the push objects without overlap")
        placed.append((x, y, radius))
        poses.append((x, y, rng.uniform(0.0, 2.0 * np.pi)))
    return poses
