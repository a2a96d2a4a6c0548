"""Data-collection policies by name, each built for one env id and driven by an explicit generator."""
from __future__ import annotations

from data_gen.policies.base import NoiseConfig, Perturbed, Policy
from data_gen.policies.random_policies import BiasedRandom, UniformRandom

POLICY_NAMES = ("scripted", "random", "biased")


def _metaworld_env_ids() -> tuple[str, ...]:
    from sim_envs.registry import METAWORLD_TASKS, METAWORLD_V3_TASKS

    return (*(f"vp2/MetaWorld-{name}-v0" for name in METAWORLD_TASKS), *(f"mw/{task}" for task in METAWORLD_V3_TASKS))


def _robodesk_env_ids() -> tuple[str, ...]:
    from data_gen.policies.robodesk_scripts import TASK_OF_ENV_ID

    return tuple(TASK_OF_ENV_ID)


def scripted_env_ids() -> tuple[str, ...]:
    return ("vp2/RobosuitePush-v1", "vp2/RobosuitePush-v2", *_robodesk_env_ids(), *_metaworld_env_ids())


def make_policy(name: str, env_id: str, noise: NoiseConfig) -> Policy:
    """The named policy for ``env_id``; noise (if any) perturbs every policy's actions the same way."""
    if name not in POLICY_NAMES:
        raise ValueError(f"unknown policy {name!r}; valid choices: {', '.join(POLICY_NAMES)}")
    if name == "random":
        policy: Policy = UniformRandom()
    elif name == "biased":
        policy = BiasedRandom()
    elif env_id == "vp2/RobosuitePush-v1":
        from data_gen.policies.robosuite_pusher import RobosuitePusher

        policy = RobosuitePusher()
    elif env_id == "vp2/RobosuitePush-v2":
        from data_gen.policies.vp2_pusher import VP2Pusher

        policy = VP2Pusher()
    elif env_id in _robodesk_env_ids():
        from data_gen.policies.robodesk_scripts import TASK_OF_ENV_ID, RoboDeskScript

        policy = RoboDeskScript(TASK_OF_ENV_ID[env_id])
    elif env_id.removesuffix("-v2") + "-v1" in _robodesk_env_ids():
        from data_gen.policies.robodesk_scripts import TASK_OF_ENV_ID
        from data_gen.policies.vp2_robodesk_scripts import vp2_robodesk_script

        # vp2/RoboDesk-*-v2: VP²'s own scripts, and its noise wrapper's unclipped actions (the package clips none)
        policy = vp2_robodesk_script(TASK_OF_ENV_ID[env_id.removesuffix("-v2") + "-v1"])
        return Perturbed(policy, noise, clip=False) if noise.std > 0 else policy
    elif env_id in _metaworld_env_ids():
        from data_gen.policies.metaworld_experts import MetaWorldExpert, metaworld_task_of

        policy = MetaWorldExpert(metaworld_task_of(env_id))
    else:
        raise ValueError(f"no scripted policy for {env_id!r}; scripted envs: {', '.join(scripted_env_ids())}")
    return Perturbed(policy, noise) if noise.std > 0 else policy


__all__ = ["POLICY_NAMES", "NoiseConfig", "Perturbed", "Policy", "make_policy", "scripted_env_ids"]
