"""The model, planner and cost one task's episodes plan with (``TaskModel``), and the config hash of everything that
shapes those episodes: two runs with one hash play the same episodes, so a results file resumes only under its own.
"""
from __future__ import annotations

import os
import zlib
from dataclasses import asdict, replace

import numpy as np

from vp2_eval.results import PROTOCOL_VERSION, file_hash, stable_hash
from vp2_eval.run_config import EARLIER_FIRST_NOISE_SCALE, RunConfig, env_kwargs
from vp2_eval.suites import protocol_mppi


class TaskModel:
    """The model, planner and cost of one task, and the hash of everything that shapes its episodes. The oracle's
    envs are made with ``task_env_kwargs`` (default: the run's env_kwargs for the current task set)."""

    def __init__(self, config: RunConfig, task: str, action_dim: int, task_env_kwargs: dict | None = None):
        from vp2_eval.costs import pixel_sse
        from vp2_eval.memory import keep_freed_memory
        from vp2_eval.planners import CEMConfig

        keep_freed_memory()  # this process plans: its batches' memory is needed again at the next call
        self.config, self.task, self.sync = config, task, None
        self.checkpoint_hash = ""
        mppi = protocol_mppi(task, action_dim)
        if config.samples:
            mppi = replace(mppi, samples=config.samples)
        mppi = replace(mppi, first_noise_scale=config.first_noise_scale)
        self.planner_config = mppi if config.planner == "mppi" else CEMConfig(
            samples=mppi.samples, initial_std=mppi.noise_std)
        self.cost, self.cost_name = pixel_sse, "pixel_sse"
        if config.cost == "protocol" and "RoboDesk" in task and config.model != "random":
            from vp2_eval.classifier import classifier_path, load_classifier
            from vp2_eval.costs import ClassifierCost

            self.cost = ClassifierCost(load_classifier(config.tasks_dir, task))
            self.cost_name = f"pixel_sse+classifier:{file_hash(classifier_path(config.tasks_dir, task))}"
        self.model = None
        if config.model == "simulator":
            from vp2_eval.models import SimulatorModel

            kwargs = env_kwargs(config, task) if task_env_kwargs is None else task_env_kwargs
            self.model = SimulatorModel(task, workers=max(1, config.workers), env_kwargs=kwargs,
                                        start=config.oracle_start)
            self.sync = self.model.sync
            if config.cost == "true_success" and "RoboDesk" in task:
                from vp2_eval.costs import TRUE_SUCCESS_LOGIT, TrueSuccessCost

                self.cost = TrueSuccessCost(self.model)
                self.cost_name = f"pixel_sse+true_success:{TRUE_SUCCESS_LOGIT:.4f}"
        elif config.model != "random":
            from vp2_eval.api import CheckedModel
            from vp2_eval.models import VP2_PREFIX, VP2InterfaceModel, installed_models, load_user_model

            # the checkpoint is opaque to vp2-eval: a file, a folder or none, passed as given; only the model reads it
            if config.checkpoint and not os.path.exists(config.checkpoint):
                raise ValueError(f"checkpoint {config.checkpoint!r} does not exist")
            if config.model.startswith(VP2_PREFIX):
                user_model = VP2InterfaceModel(config.model.removeprefix(VP2_PREFIX), task, action_dim,
                                               config.checkpoint or None, config.model_config)
            else:  # a registered name (entry point) or package.module:Class
                spec = installed_models().get(config.model, config.model)
                options = {"threads": config.workers, "sampling_steps": config.sampling_steps or None,
                           "precision": config.precision}
                user_model = load_user_model(spec, task, action_dim, config.checkpoint or None, options,
                                             name=config.model)
            self.model = CheckedModel(user_model, name=config.model)
            self.model.probe(action_dim, self.planner_config.horizon + 1)  # a broken model fails here, not mid-episode
            self.checkpoint_hash = self.model.fingerprint()
        if self.model is not None and not hasattr(self.model, "probe"):
            from vp2_eval.api import CheckedModel

            self.model = CheckedModel(self.model, name=config.model)  # ours are checked like anyone's
        planner = None if self.model is None else config.planner
        hashed_planner = asdict(self.planner_config) if planner else None
        if hashed_planner and hashed_planner.get("first_noise_scale") == EARLIER_FIRST_NOISE_SCALE:
            del hashed_planner["first_noise_scale"]  # hashed as before the field: those runs resume into their files
        hashed = {
            "protocol_version": PROTOCOL_VERSION, "model": config.model, "checkpoint": self.checkpoint_hash,
            "planner": planner, "planner_config": hashed_planner, "cost": self.cost_name,
            "sampling_steps": config.sampling_steps}
        if task.startswith("vp2/RoboDesk-") and "BlockOffTable" in task and config.robodesk_scoring == "vp2":
            # the only tasks the scoring changes; earlier records were scored strictly and hash as strict runs do
            hashed["scoring"] = "vp2"
        if config.model == "simulator" and config.oracle_start == "replay":
            # earlier oracle records played from the current state and hash as "current" runs do
            hashed["oracle_start"] = "replay"
        if config.model_config:  # a VP² model's constructor arguments shape its episodes too
            hashed["model_config"] = file_hash(config.model_config)
        self.config_hash = stable_hash(hashed)

    def planner(self, goal_image: np.ndarray, rng: np.random.Generator):
        if self.model is None:
            return None
        from vp2_eval.episode import TimedModel
        from vp2_eval.planners import cem_plan, mppi_plan

        self.timed = TimedModel(self.model)
        goal = goal_image.astype(np.float32) / 255.0
        optimise = mppi_plan if self.config.planner == "mppi" else cem_plan

        def plan(context, previous, past_action):
            return optimise(self.timed, context, goal, self.cost, self.planner_config, rng, previous, past_action)
        return plan

    def close(self) -> None:
        if hasattr(self.model, "close"):
            self.model.close()


def episode_rng(task: str, instance: int, seed: int) -> np.random.Generator:
    return np.random.default_rng([seed, zlib.crc32(task.encode()), instance])
