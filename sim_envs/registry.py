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
ENV_IDS: tuple[str, ...] = tuple(_SPECS)


def register_all() -> None:
    for env_id, (entry_point, kwargs) in _SPECS.items():
        if env_id not in gym.registry:
            gym.register(env_id, entry_point=entry_point, kwargs=kwargs, disable_env_checker=True)


def check_env_id(env_id: str) -> str:
    if env_id not in _SPECS:
        raise ValueError(f"unknown env id {env_id!r}; valid choices: {', '.join(ENV_IDS)}")
    return env_id


def make(env_id: str, **kwargs) -> gym.Env:
    """``gymnasium.make`` for our ids, with a one-line error listing the valid ids."""
    return gym.make(check_env_id(env_id), **kwargs)
