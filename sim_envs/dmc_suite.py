"""``dmc/<domain>-<task>``: dm_control suite tasks at 64×64, for the action-free pretraining corpus.

Not benchmark tasks: success is always False. Actions in [-1, 1] are mapped onto each task's actuator range; one env
step spans about 50 ms of simulated time (an action repeat over the task's control timestep), so consecutive frames
differ visibly, as the robot tasks' do.
"""
from __future__ import annotations

import mujoco
import numpy as np

from sim_envs.base import CorpusEnv, SimulationUnstableError
from sim_envs.render import FreeCamera, RenderConfig, Renderer

FRAME_SECONDS = 0.05


def dmc_task_names() -> tuple[tuple[str, str], ...]:
    from dm_control import suite

    return tuple(suite.ALL_TASKS)


class DMCSuiteEnv(CorpusEnv):
    def __init__(self, domain: str, task: str, render_mode: str | None = "rgb_array"):
        from dm_control import suite

        if (domain, task) not in suite.ALL_TASKS:
            valid = ", ".join(f"{d}-{t}" for d, t in suite.ALL_TASKS)
            raise ValueError(f"unknown dm_control task {domain}-{task}; valid choices: {valid}")
        self._env = suite.load(domain, task, task_kwargs={"random": 0})
        spec = self._env.action_spec()
        self._low, self._high = spec.minimum.astype(np.float64), spec.maximum.astype(np.float64)
        self._repeat = max(1, round(FRAME_SECONDS / self._env.control_timestep()))
        state_dim = sum(int(np.prod(v.shape)) for v in self._env.observation_spec().values())
        super().__init__(action_dim=spec.shape[0], state_dim=state_dim, render_mode=render_mode)
        self.model = self._env.physics.model.ptr
        self.data = self._env.physics.data.ptr
        camera = 0 if self.model.ncam else FreeCamera(distance=3.0, azimuth=90.0, elevation=-20.0, lookat=(0, 0, 0.5))
        self._renderer = Renderer(self.model, RenderConfig(camera=camera, visible_geom_groups=(0, 1, 2)))
        self._time_step = None

    def _reset_task(self, rng: np.random.Generator) -> None:
        self._env.task.random.seed(int(rng.integers(2**31)))
        self._time_step = self._env.reset()

    def _apply_action(self, action: np.ndarray) -> None:
        from dm_control.rl.control import PhysicsError

        scaled = self._low + (action + 1.0) / 2.0 * (self._high - self._low)
        for _ in range(self._repeat):
            try:
                self._time_step = self._env.step(scaled)
            except PhysicsError as error:  # dm_control's own divergence check: the same as our BADQACC one
                name = self.spec.id if self.spec else type(self).__name__
                raise SimulationUnstableError(f"{name}: the simulation went unstable ({error}); discard this "
                                              "episode") from None
            if self._time_step.last():  # the task's own time limit: start over rather than stop the video
                self._time_step = self._env.reset()
        mujoco.mj_forward(self.model, self.data)

    def _observation_state(self) -> np.ndarray:
        return np.concatenate([np.asarray(v, dtype=np.float64).ravel() for v in self._time_step.observation.values()])
