"""Env ids of the VP² task families, registered with string entry points so nothing heavy loads before ``make``."""
from __future__ import annotations

import gymnasium as gym

ROBODESK_TASKS = {
    "PushRed": "push_red",
    "PushGreen": "push_green",
    "PushBlue": "push_blue",
    "OpenSlide": "open_slide",
    "OpenDrawer": "open_drawer",
    "UprightBlockOffTable": "upright_block_off_table",
    "FlatBlockOffTable": "flat_block_off_table",
}
METAWORLD_TASKS = {
    "Push": "push-v3",
    "PushWall": "push-wall-v3",
    "ButtonPress": "button-press-v3",
    "ButtonPressTopdown": "button-press-topdown-v3",
    "ButtonPressWall": "button-press-wall-v3",
}

# id -> (entry point, kwargs)
_SPECS: dict[str, tuple[str, dict]] = {"vp2/RobosuitePush-v0": ("sim_envs.robosuite_push:RobosuitePushEnv", {})}
_SPECS.update(
    {f"vp2/RoboDesk-{name}-v0": ("sim_envs.robodesk:RoboDeskEnv", {"task": task}) for name, task in ROBODESK_TASKS.items()}
)
_SPECS.update(
    {f"vp2/MetaWorld-{name}-v0": ("sim_envs.metaworld_tasks:MetaWorldEnv", {"task": task})
     for name, task in METAWORLD_TASKS.items()}
)
ENV_IDS: tuple[str, ...] = tuple(_SPECS)  # the benchmark envs

# Envs of the action-free pretraining corpus only (no task sets, no evaluation): the pinned library versions' tasks.
DMC_TASKS = (
    "acrobot-swingup", "acrobot-swingup_sparse", "ball_in_cup-catch", "cartpole-balance", "cartpole-balance_sparse",
    "cartpole-swingup", "cartpole-swingup_sparse", "cartpole-two_poles", "cartpole-three_poles", "cheetah-run",
    "dog-stand", "dog-walk", "dog-trot", "dog-run", "dog-fetch", "finger-spin", "finger-turn_easy", "finger-turn_hard",
    "fish-upright", "fish-swim", "hopper-stand", "hopper-hop", "humanoid-stand", "humanoid-walk", "humanoid-run",
    "humanoid-run_pure_state", "humanoid_CMU-stand", "humanoid_CMU-walk", "humanoid_CMU-run", "lqr-lqr_2_1",
    "lqr-lqr_6_2", "manipulator-bring_ball", "manipulator-bring_peg", "manipulator-insert_ball",
    "manipulator-insert_peg", "pendulum-swingup", "point_mass-easy", "point_mass-hard", "quadruped-walk",
    "quadruped-run", "quadruped-escape", "quadruped-fetch", "reacher-easy", "reacher-hard", "stacker-stack_2",
    "stacker-stack_4", "swimmer-swimmer6", "swimmer-swimmer15", "walker-stand", "walker-walk", "walker-run",
)
ROBOSUITE_STOCK_TASKS = ("Lift", "Stack", "Door", "PickPlaceCan", "PickPlaceMilk", "NutAssemblyRound",
                         "NutAssemblySquare")
_CORPUS_SPECS: dict[str, tuple[str, dict]] = {}
_CORPUS_SPECS.update({f"dmc/{name}": ("sim_envs.dmc_suite:DMCSuiteEnv", dict(zip(("domain", "task"), name.split("-"))))
                      for name in DMC_TASKS})
_CORPUS_SPECS.update({f"rs/{task}": ("sim_envs.robosuite_stock:RobosuiteStockEnv", {"task": task})
                      for task in ROBOSUITE_STOCK_TASKS})
CORPUS_ENV_IDS: tuple[str, ...] = tuple(_CORPUS_SPECS)


def register_all() -> None:
    for env_id, (entry_point, kwargs) in {**_SPECS, **_CORPUS_SPECS}.items():
        if env_id not in gym.registry:
            gym.register(env_id, entry_point=entry_point, kwargs=kwargs, disable_env_checker=True)


def check_env_id(env_id: str) -> str:
    if env_id not in _SPECS and env_id not in _CORPUS_SPECS:
        families = sorted({e.split("/")[0] + "/..." for e in CORPUS_ENV_IDS})
        raise ValueError(f"unknown env id {env_id!r}; valid choices: {', '.join(ENV_IDS)} "
                         f"(and the pretraining-corpus envs {', '.join(families)}: sim-envs list --all)")
    return env_id


def make(env_id: str, **kwargs) -> gym.Env:
    """``gymnasium.make`` for our ids, with a one-line error listing the valid ids."""
    return gym.make(check_env_id(env_id), **kwargs)
