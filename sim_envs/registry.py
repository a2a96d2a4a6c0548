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
_SPECS: dict[str, tuple[str, dict]] = {
    "vp2/RobosuitePush-v1": ("sim_envs.robosuite_push:RobosuitePushEnv", {}),
    "vp2/RobosuitePush-v2": ("sim_envs.robosuite_push_v2:RobosuitePushV2Env", {}),
}
_SPECS.update(
    {f"vp2/RoboDesk-{name}-v1": ("sim_envs.robodesk:RoboDeskEnv", {"task": task}) for name, task in ROBODESK_TASKS.items()}
)
_SPECS.update(
    {f"vp2/MetaWorld-{name}-v0": ("sim_envs.metaworld_tasks:MetaWorldEnv", {"task": task})
     for name, task in METAWORLD_TASKS.items()}
)
ENV_IDS: tuple[str, ...] = tuple(_SPECS)  # the benchmark envs

# Envs under construction for parity with VP²'s, made by id but not yet benchmark envs (no task sets, not in ENV_IDS):
# RoboDesk on the robodesk package's own physics and control loop, until benchmarks/parity_robodesk.py passes.
_CANDIDATE_SPECS: dict[str, tuple[str, dict]] = {
    f"vp2/RoboDesk-{name}-v2": ("sim_envs.robodesk:RoboDeskEnv", {"task": task, "package_control": True})
    for name, task in ROBODESK_TASKS.items()}
CANDIDATE_ENV_IDS: tuple[str, ...] = tuple(_CANDIDATE_SPECS)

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
# Every Meta-World v3 task, in metaworld.env_dict.ALL_V3_ENVIRONMENTS order (hard-coded so the registry stays light;
# a test checks it against the library). The five benchmark scenes among them are left out of the pretrain mix.
METAWORLD_V3_TASKS = (
    "assembly-v3", "basketball-v3", "bin-picking-v3", "box-close-v3", "button-press-topdown-v3",
    "button-press-topdown-wall-v3", "button-press-v3", "button-press-wall-v3", "coffee-button-v3", "coffee-pull-v3",
    "coffee-push-v3", "dial-turn-v3", "disassemble-v3", "door-close-v3", "door-lock-v3", "door-open-v3",
    "door-unlock-v3", "hand-insert-v3", "drawer-close-v3", "drawer-open-v3", "faucet-open-v3", "faucet-close-v3",
    "hammer-v3", "handle-press-side-v3", "handle-press-v3", "handle-pull-side-v3", "handle-pull-v3", "lever-pull-v3",
    "pick-place-wall-v3", "pick-out-of-hole-v3", "pick-place-v3", "plate-slide-v3", "plate-slide-side-v3",
    "plate-slide-back-v3", "plate-slide-back-side-v3", "peg-insert-side-v3", "peg-unplug-side-v3", "soccer-v3",
    "stick-push-v3", "stick-pull-v3", "push-v3", "push-wall-v3", "push-back-v3", "reach-v3", "reach-wall-v3",
    "shelf-place-v3", "sweep-into-v3", "sweep-v3", "window-open-v3", "window-close-v3",
)
_CORPUS_SPECS: dict[str, tuple[str, dict]] = {}
_CORPUS_SPECS.update({f"dmc/{name}": ("sim_envs.dmc_suite:DMCSuiteEnv", dict(zip(("domain", "task"), name.split("-"))))
                      for name in DMC_TASKS})
_CORPUS_SPECS.update({f"rs/{task}": ("sim_envs.robosuite_stock:RobosuiteStockEnv", {"task": task})
                      for task in ROBOSUITE_STOCK_TASKS})
_CORPUS_SPECS.update({f"mw/{task}": ("sim_envs.metaworld_tasks:MetaWorldEnv", {"task": task})
                      for task in METAWORLD_V3_TASKS})
CORPUS_ENV_IDS: tuple[str, ...] = tuple(_CORPUS_SPECS)


def register_all() -> None:
    for env_id, (entry_point, kwargs) in {**_SPECS, **_CANDIDATE_SPECS, **_CORPUS_SPECS}.items():
        if env_id not in gym.registry:
            gym.register(env_id, entry_point=entry_point, kwargs=kwargs, disable_env_checker=True)


def check_env_id(env_id: str) -> str:
    if env_id not in _SPECS and env_id not in _CANDIDATE_SPECS and env_id not in _CORPUS_SPECS:
        families = sorted({e.split("/")[0] + "/..." for e in CORPUS_ENV_IDS})
        raise ValueError(f"unknown env id {env_id!r}; valid choices: {', '.join(ENV_IDS)} "
                         f"(and the pretraining-corpus envs {', '.join(families)}: sim-envs list --all)")
    return env_id


def make(env_id: str, **kwargs) -> gym.Env:
    """``gymnasium.make`` for our ids, with a one-line error listing the valid ids."""
    return gym.make(check_env_id(env_id), **kwargs)
