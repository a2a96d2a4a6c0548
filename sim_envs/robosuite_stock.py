"""``rs/<Task>``: stock robosuite 1.5 single-arm tasks at 64×64, for the action-free pretraining corpus.

Panda with OSC_POSITION (±0.05 m per action, 4-D action: xyz + gripper), 5 Hz control, ``hard_reset=False``, no air drag. Frames
come from our renderer on robosuite's own model (agentview camera, robot drawn with its collision hulls, no MSAA or
shadows), not from robosuite's renderer. Not benchmark tasks: success is robosuite's own ``_check_success``.
"""
from __future__ import annotations

import mujoco
import numpy as np

from sim_envs.base import CorpusEnv
from sim_envs.render import RenderConfig, Renderer
from sim_envs.robosuite_scene import RENDER_GROUP, draw_robot_with_collision_hulls, quiet_robosuite_import

from sim_envs.registry import ROBOSUITE_STOCK_TASKS as STOCK_TASKS
CONTROL_FREQUENCY_HZ = 5


class RobosuiteStockEnv(CorpusEnv):
    def __init__(self, task: str, render_mode: str | None = "rgb_array"):
        if task not in STOCK_TASKS:
            raise ValueError(f"unknown robosuite task {task!r}; valid choices: {', '.join(STOCK_TASKS)}")
        with quiet_robosuite_import():
            import robosuite
            from robosuite.controllers import load_part_controller_config
            from robosuite.controllers.composite.composite_controller_factory import (
                refactor_composite_controller_config,
            )

            arm = load_part_controller_config(default_controller="OSC_POSITION")
            self._env = robosuite.make(
                task, robots="Panda", controller_configs=refactor_composite_controller_config(arm, "Panda", ["right"]),
                control_freq=CONTROL_FREQUENCY_HZ, has_renderer=False, has_offscreen_renderer=False,
                use_camera_obs=False, hard_reset=False, horizon=10**9, ignore_done=True, reward_shaping=False,
                initialization_noise=None,
            )
            self._robosuite_obs = self._env.reset()
        self.model = self._env.sim.model._model
        self.data = self._env.sim.data._data
        draw_robot_with_collision_hulls(self.model)
        self.model.opt.density = self.model.opt.viscosity = 0.0  # air drag: half the step time, nothing visible
        state_dim = len(self._flat_observation())
        super().__init__(action_dim=4, state_dim=state_dim, render_mode=render_mode)
        self._renderer = Renderer(self.model, RenderConfig(camera="agentview", visible_geom_groups=(RENDER_GROUP,)))

    def _flat_observation(self) -> np.ndarray:
        keys = sorted(k for k, v in self._robosuite_obs.items() if np.ndim(v) <= 1)
        return np.concatenate([np.atleast_1d(np.asarray(self._robosuite_obs[k], dtype=np.float64)) for k in keys])

    def _reset_task(self, rng: np.random.Generator) -> None:
        # robosuite's placement samplers share env.rng: reseed that generator in place.
        self._env.rng.bit_generator.state = np.random.default_rng(int(rng.integers(2**63))).bit_generator.state
        with quiet_robosuite_import():
            self._robosuite_obs = self._env.reset()
        mujoco.mj_forward(self.model, self.data)

    def _apply_action(self, action: np.ndarray) -> None:
        self._robosuite_obs, *_ = self._env.step(action)
        mujoco.mj_forward(self.model, self.data)

    def _observation_state(self) -> np.ndarray:
        return self._flat_observation()

    def success(self, goal_state: np.ndarray | None = None) -> bool:
        return bool(self._env._check_success())

    def close(self) -> None:
        super().close()
        self._env.close()
