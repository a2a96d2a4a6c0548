"""``vp2/RoboDesk-*-v1``: the seven RoboDesk tasks of VP² (a Franka Panda at a desk with a slide, a drawer, three
buttons and three blocks), on the ``robodesk`` package's ``desk.xml`` driven by plain mujoco.

One action is 1 s of simulated time, as the original's: 20 control updates of 50 ms, each one damped least-squares IK
step (``robodesk_scene``) and 2 implicit-fast physics steps of 25 ms, calibrated so an action moves the hand as far as
the original's. Frames: the protocol's free camera at 120×120, cropped and Lanczos-resized to 64×64.

Success from simulator state, scored as VP² runs it (``scoring="vp2"``, the default: a block off the table once its
height is below 0.6 m); ``scoring="strict"`` also requires the other two blocks within 1 cm of their reset positions,
as VP²'s text states. The observation holds object positions (the original's reader returned velocities).
Decision records: docs/decisions/robodesk-env.md, robodesk-scoring.md, robodesk-parity.md.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np
from PIL import Image

from sim_envs.base import VP2Env, check_state_size, get_physics_state, physics_state_size, set_physics_state
from sim_envs.render import FreeCamera, RenderConfig, Renderer
from sim_envs.robodesk_scene import (
    ARTICULATIONS,
    BLOCKS,
    NUM_ROBOT_JOINTS,
    ROBOT_INIT_QPOS,
    ArmController,
    ArmControllerConfig,
    build_desk_scene,
    update_kinematics,
)

TASKS = ("push_red", "push_green", "push_blue", "open_slide", "open_drawer", "upright_block_off_table",
         "flat_block_off_table")
SLIDE_OPEN_QPOS = 0.55  # success: slide_joint above this
DRAWER_OPEN_QPOS = -0.2  # success: drawer_joint below this
LIGHT_ON_QPOS = -0.00453  # success: {color}_light below this (the button pressed nearly to its 5 mm stop)
OFF_TABLE_Z = 0.6  # success: block below this height (the desk top is at 0.76)
STAY_PUT_M = 0.01  # ... and, scored strictly, the two other blocks within this distance of where they were at reset
SCORINGS = ("vp2", "strict")  # VP²'s as its code runs it; with VP²'s stated "other blocks did not move"

# Reset offsets as the original draws them: (joint, qpos index within the joint, scale, constant) adds
# scale × U[0, 1) + constant, drawn in this order.
RESET_OFFSETS = (
    ("drawer_joint", 0, -0.10, 0.0),
    ("slide_joint", 0, 0.20, 0.0),
    ("flat_block", 0, 0.30, 0.0),
    ("flat_block", 1, 0.07, 0.0),
    ("ball", 0, 0.48, 0.0),
    ("ball", 1, 0.08, 0.0),
    ("upright_block", 0, 0.30, 0.05),
    ("upright_block", 1, 0.05, 0.0),
)

# The observation 'state' vector, in order.
STATE_LAYOUT = (
    ("end_effector_pos", 3),
    ("robot_qpos", NUM_ROBOT_JOINTS),  # seven arm joints, two fingers
    ("articulation_qpos", len(ARTICULATIONS)),  # drawer, slide, red / green / blue light
    *((f"{block}_pose", 7) for block in BLOCKS),  # position, then orientation quaternion (w, x, y, z)
)
STATE_DIM = sum(size for _, size in STATE_LAYOUT)

PROTOCOL_CAMERA = FreeCamera(distance=1.8, azimuth=90.0, elevation=-60.0, lookat=(0.0, 0.535, 1.1))


@dataclass(frozen=True)
class RoboDeskConfig:
    physics_timestep: float = 0.025
    physics_steps_per_control: int = 2
    control_updates_per_action: int = 20  # × 2 × 25 ms = 1 s of simulated time per action, as the original
    controller: ArmControllerConfig = field(  # calibrated against the original's displacement, see the docstring
        default_factory=lambda: ArmControllerConfig(end_effector_step_m=0.01037, wrist_step=0.02114))
    init_joint_noise: float = 0.15  # × U[ctrl range] added to the robot's initial joints
    # the robodesk package's physics and control loop (vp2/RoboDesk-*-v2): desk.xml's own 2 ms steps, and per action
    # 50 full IK solves of 10 physics steps each (sim_envs.robodesk_package_control); the fields above then unused.
    # package_physics_timestep: the steps of each 20 ms update (2 ms: the package's; coarser for speed, as the
    # parity harness allows)
    package_control: bool = False
    package_physics_timestep: float = 0.002
    render: RenderConfig = field(default_factory=lambda: RenderConfig(height=120, width=120, camera=PROTOCOL_CAMERA))
    crop_box: tuple[float, float, float, float] = (16.75, 25.0, 105.0, 88.75)  # of the 120×120 render
    image_size: int = 64


class RoboDeskEnv(VP2Env):
    """One RoboDesk task; 5-D action: end-effector xyz delta, wrist rotation, gripper (-1 closed, 1 open)."""

    def __init__(self, task: str, config: RoboDeskConfig | None = None, render_mode: str | None = "rgb_array",
                 scoring: str = "vp2", package_control: bool = False, package_physics_timestep: float = 0.002):
        if task not in TASKS:
            raise ValueError(f"unknown RoboDesk task {task!r}; valid tasks: {', '.join(TASKS)}")
        if scoring not in SCORINGS:
            raise ValueError(f"scoring: unknown {scoring!r}; valid choices: {', '.join(SCORINGS)}")
        self.task, self.scoring = task, scoring
        self.config = config or RoboDeskConfig(package_control=package_control,
                                               package_physics_timestep=package_physics_timestep)
        self.scene = build_desk_scene(self.config.physics_timestep, as_package=self.config.package_control)
        self.model = self.scene.model
        self.data = mujoco.MjData(self.model)
        super().__init__(action_dim=5, state_dim=STATE_DIM, image_size=self.config.image_size, render_mode=render_mode)
        if self.config.package_control:
            from sim_envs.robodesk_package_control import PackageControlConfig, PackageController

            timestep = self.config.package_physics_timestep
            steps = round(PackageControlConfig.update_seconds / timestep)
            if steps < 1 or abs(steps * timestep - PackageControlConfig.update_seconds) > 1e-9:
                raise ValueError(f"package_physics_timestep: {timestep} s does not divide the package's "
                                 f"{PackageControlConfig.update_seconds} s control update")
            self.model.opt.timestep = timestep
            self._controller = PackageController(self.scene, PackageControlConfig(physics_steps_per_update=steps))
        else:
            self._controller = ArmController(self.scene, self.config.controller)
        self._physics_size = physics_state_size(self.model)
        self._renderer = Renderer(self.model, self.config.render)
        self._reset_block_positions = np.zeros((len(BLOCKS), 3))
        self._state_name = f"RoboDesk {task}"

    def _validate_action(self, action) -> np.ndarray:
        """Shape and finiteness checked; with the package's control loop not clipped: the package moves the hand
        1 cm × action per repeat whatever its size, and VP²'s scripts send actions beyond ±1 (planners clip their
        own samples)."""
        if not self.config.package_control:
            return super()._validate_action(action)
        super()._validate_action(action)
        return np.asarray(action, dtype=np.float64)

    # --- simulator readouts ---------------------------------------------------------------------------------------
    def _reset_task(self, rng: np.random.Generator) -> None:
        model, data, cfg = self.model, self.data, self.config
        mujoco.mj_resetData(model, data)
        for joint, index, scale, constant in RESET_OFFSETS:
            data.qpos[self.scene.qpos_address(joint) + index] += scale * rng.random() + constant
        low, high = model.actuator_ctrlrange[:NUM_ROBOT_JOINTS].T
        data.qpos[:NUM_ROBOT_JOINTS] = ROBOT_INIT_QPOS + cfg.init_joint_noise * rng.uniform(low, high)
        if not cfg.package_control:  # the package leaves ctrl at 0 (its first action sets it; the warm start differs)
            data.ctrl[:NUM_ROBOT_JOINTS] = data.qpos[:NUM_ROBOT_JOINTS]  # hold still until the first action
        mujoco.mj_forward(model, data)
        self._reset_block_positions = data.xpos[self.scene.block_body_ids].copy()  # a copy, not a view

    def _apply_action(self, action: np.ndarray) -> None:
        model, data, cfg = self.model, self.data, self.config
        if cfg.package_control:  # data stays through mj_step1 at its state, as the package's legacy step leaves it
            self._controller.apply(model, data, np.asarray(action, np.float64))
            return
        for _ in range(cfg.control_updates_per_action):
            update_kinematics(model, data)
            data.ctrl[:NUM_ROBOT_JOINTS] = self._controller.joint_targets(data, action)
            mujoco.mj_step(model, data, cfg.physics_steps_per_control)
        mujoco.mj_forward(model, data)  # readouts and frames describe the state after the action

    def _render_frame(self) -> np.ndarray:
        cfg = self.config
        frame = Image.fromarray(self._renderer.render(self.data)).crop(cfg.crop_box)
        return np.asarray(frame.resize((cfg.image_size, cfg.image_size), Image.Resampling.LANCZOS))

    def end_effector_position(self) -> np.ndarray:
        return self.data.site_xpos[self.scene.end_effector_site].copy()

    # named readouts, as the original's scripts read them (body centre, site, geom centre, joint position)
    def body_position(self, body: str) -> np.ndarray:
        return self.data.xpos[self.model.body(body).id].copy()

    def site_position(self, site: str) -> np.ndarray:
        return self.data.site_xpos[self.model.site(site).id].copy()

    def geom_position(self, geom: str) -> np.ndarray:
        return self.data.geom_xpos[self.model.geom(geom).id].copy()

    def joint_position(self, joint: str) -> float:
        return self._joint_qpos(joint)

    def block_positions(self) -> np.ndarray:
        """(3, 3) current positions of ball, upright block, flat block."""
        return self.data.xpos[self.scene.block_body_ids].copy()

    @property
    def reset_block_positions(self) -> np.ndarray:
        """(3, 3) the blocks' positions at reset, against which "did not move" is judged."""
        return self._reset_block_positions.copy()

    def _observation_state(self) -> np.ndarray:
        """See ``STATE_LAYOUT``: end-effector position, robot joints, articulations, block poses; all positions."""
        qpos = self.data.qpos
        poses = [qpos[address:address + 7] for address in self.scene.block_qpos_addresses]
        return np.concatenate([self.end_effector_position(), qpos[:NUM_ROBOT_JOINTS],
                               qpos[self.scene.articulation_qpos_addresses], *poses])

    def get_state(self) -> np.ndarray:
        """MuJoCo's integration state, then the blocks' reset positions (success depends on them)."""
        return np.concatenate([get_physics_state(self.model, self.data), self._reset_block_positions.ravel()])

    def set_state(self, state: np.ndarray) -> None:
        state = check_state_size(state, self._physics_size + 3 * len(BLOCKS), self._state_name)
        self._reset_block_positions = state[self._physics_size:].reshape(len(BLOCKS), 3).copy()
        set_physics_state(self.model, self.data, state[:self._physics_size])
        self._frame = None

    # --- task logic -----------------------------------------------------------------------------------------------
    def _joint_qpos(self, joint: str) -> float:
        return float(self.data.qpos[self.scene.qpos_address(joint)])

    def _block_height(self, block: str) -> float:
        return float(self.data.qpos[self.scene.block_qpos_addresses[BLOCKS.index(block)] + 2])

    def _others_moved(self, block: str) -> np.ndarray:
        """(2,) how far each of the other two blocks is from its reset position, in metres."""
        moved = np.linalg.norm(self.block_positions() - self._reset_block_positions, axis=1)
        return np.delete(moved, BLOCKS.index(block))

    def score(self, goal_state: np.ndarray | None = None) -> float:
        """Distance to solved from simulator state, 0 once solved; the goal is ignored (tasks are their condition).

        open_slide: metres the slide still has to open; open_drawer: metres the drawer still has to open;
        push_{color}: metres the light still has to sink; {block}_off_table: metres the block is above 0.6 m (plus,
        scored strictly, the metres by which the other two blocks have moved beyond 1 cm).
        """
        if self.task == "open_slide":
            return max(0.0, SLIDE_OPEN_QPOS - self._joint_qpos("slide_joint"))
        if self.task == "open_drawer":
            return max(0.0, self._joint_qpos("drawer_joint") - DRAWER_OPEN_QPOS)
        if self.task.startswith("push_"):
            return max(0.0, self._joint_qpos(f"{self.task.removeprefix('push_')}_light") - LIGHT_ON_QPOS)
        block = self.task.removesuffix("_off_table")
        above = max(0.0, self._block_height(block) - OFF_TABLE_Z)
        if self.scoring == "vp2":
            return above
        return above + float(np.maximum(0.0, self._others_moved(block) - STAY_PUT_M).sum())

    def success(self, goal_state: np.ndarray | None = None) -> bool:
        """The task's success condition, under the env's scoring; the goal is ignored."""
        if self.task == "open_slide":
            return self._joint_qpos("slide_joint") > SLIDE_OPEN_QPOS
        if self.task == "open_drawer":
            return self._joint_qpos("drawer_joint") < DRAWER_OPEN_QPOS
        if self.task.startswith("push_"):
            return self._joint_qpos(f"{self.task.removeprefix('push_')}_light") < LIGHT_ON_QPOS
        block = self.task.removesuffix("_off_table")
        off_table = self._block_height(block) < OFF_TABLE_Z
        if self.scoring == "vp2":  # VP²'s reset_to before scoring: the others are compared with themselves
            return off_table
        return off_table and bool((self._others_moved(block) < STAY_PUT_M).all())

    def close(self) -> None:
        if getattr(self, "_renderer", None) is not None:
            self._renderer.close()
            self._renderer = None
