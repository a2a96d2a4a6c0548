"""The ``robodesk`` package's control loop, as VP² runs it (``action_repeat=50``), on plain mujoco.

Per action, 50 control updates; each sets the target 1 cm × ``action[:3]`` from the hand's site now, solves joints
1-6 for it to convergence (dm_control's ``qpos_from_site_pose`` with its defaults, ported: Newton steps on the site
Jacobian, no joint limits), nudges the wrist and sets the fingers as the package does, then runs 10 physics steps
with ``qfrc_applied = qfrc_bias`` on the arm (step2 then step1, as dm_control's legacy step). The same arithmetic as
the package, except that the 3×3 normal matrix is inverted by cofactors where the package calls LAPACK (same
minimum-norm step, to round-off). Used by ``vp2/RoboDesk-*-v2``; why: docs/decisions/robodesk-parity.md.
"""
from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from sim_envs.robodesk_scene import NUM_ROBOT_JOINTS, DeskScene


@dataclass(frozen=True)
class PackageControlConfig:
    """dm_control's ``qpos_from_site_pose`` defaults and the package's scales."""

    update_seconds = 0.02  # of simulated time per control update: 10 of desk.xml's 2 ms steps (a class constant)
    updates_per_action: int = 50  # VP²'s action_repeat
    physics_steps_per_update: int = 10
    end_effector_scale: float = 0.01
    wrist_scale: float = 0.02
    tolerance: float = 1e-14
    regularization_threshold: float = 0.1
    regularization_strength: float = 3e-2
    max_update_norm: float = 2.0
    progress_threshold: float = 20.0
    max_steps: int = 100


class PackageController:
    def __init__(self, scene: DeskScene, config: PackageControlConfig | None = None):
        self.scene, self.config = scene, config or PackageControlConfig()
        model = scene.model
        self.solver_data = mujoco.MjData(model)  # the package's physics_copy
        self._bounds_low, self._bounds_high = model.actuator_ctrlrange[:NUM_ROBOT_JOINTS].T.copy()
        self._jac = np.zeros((3, model.nv))
        self._update = np.zeros(model.nv)
        self.last_solve_steps = 0

    def solve(self, qpos: np.ndarray, target: np.ndarray) -> np.ndarray:
        """Joints 1-6 that put the end-effector site at ``target``, from ``qpos`` (the full qpos of the scene)."""
        cfg, model, data = self.config, self.scene.model, self.solver_data
        site, dofs = self.scene.end_effector_site, self.scene.ik_dofs
        data.qpos[:] = qpos
        _site_kinematics(model, data)
        for steps in range(cfg.max_steps):
            error = target - data.site_xpos[site]
            error_norm = float(np.sqrt(error @ error))
            if error_norm < cfg.tolerance:
                break
            mujoco.mj_jacSite(model, data, self._jac, None, site)
            jac = self._jac[:, dofs]  # (3, 6)
            # dm_control's nullspace_method, call for call: near convergence its lstsq on the rank-3 JᵀJ (rcond -1)
            # turns round-off into a null-space step of up to max_update_norm, and the package's arm follows it
            hessian, gradient = jac.T.dot(jac), jac.T.dot(error)
            if error_norm > cfg.regularization_threshold:
                hessian += np.eye(len(dofs)) * cfg.regularization_strength
                step = np.linalg.solve(hessian, gradient)
            else:
                step = np.linalg.lstsq(hessian, gradient, rcond=-1)[0]
            step_norm = float(np.sqrt(step @ step))
            if error_norm / step_norm > cfg.progress_threshold:
                break
            if step_norm > cfg.max_update_norm:
                step *= cfg.max_update_norm / step_norm
            self._update[dofs] = step
            mujoco.mj_integratePos(model, data.qpos, self._update, 1)
            _site_kinematics(model, data)
        self.last_solve_steps = steps
        return data.qpos[:6].copy()

    def targets(self, data: mujoco.MjData, action: np.ndarray) -> np.ndarray:
        """The package's ``_convert_action``: position targets for the 9 robot joints; ``data`` has its kinematics
        up to date with its qpos."""
        cfg, low, high = self.config, self._bounds_low, self._bounds_high
        target = data.site_xpos[self.scene.end_effector_site] + cfg.end_effector_scale * np.asarray(action[:3])
        joints = np.empty(NUM_ROBOT_JOINTS)
        joints[:6] = self.solve(data.qpos, target)
        wrist = ((action[3] + 1.0) * (high[6] - low[6])) / 2.0 + low[6]
        joints[6] = min(max(cfg.wrist_scale * wrist + data.qpos[6], low[6]), high[6])
        joints[7] = joints[8] = ((action[4] + 1.0) * (high[7] - low[7])) / 2.0 + low[7]
        return joints

    def apply(self, model: mujoco.MjModel, data: mujoco.MjData, action: np.ndarray) -> None:
        """One action; ``data`` must be through ``mj_step1`` (or ``mj_forward``) at its state, and is so after."""
        ctrl, applied, bias = (array[:NUM_ROBOT_JOINTS] for array in (data.ctrl, data.qfrc_applied, data.qfrc_bias))
        step1, step2 = mujoco.mj_step1, mujoco.mj_step2
        for _ in range(self.config.updates_per_action):
            ctrl[:] = self.targets(data, action)
            for _ in range(self.config.physics_steps_per_update):
                applied[:] = bias  # gravity and Coriolis cancelled, as the package does before each step
                step2(model, data)
                step1(model, data)


def _site_kinematics(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """Site positions and what ``mj_jacSite`` reads, for ``data.qpos`` (the package ran all of ``mj_fwdPosition``)."""
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
