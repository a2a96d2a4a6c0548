"""Named mixes of (envs, policy, weight) sources for mixed corpora, recorded in the files they produce.

``pretrain`` is the action-free pretraining corpus: diverse robot and control video from simulators already in our
dependencies, excluding every VP² benchmark env (robosuite push, RoboDesk, the five Meta-World benchmark tasks), so
that adapting to the benchmark afterwards is a real transfer.
"""
from __future__ import annotations

import fnmatch
from dataclasses import asdict, dataclass

import numpy as np


@dataclass(frozen=True)
class MixSource:
    envs: str  # glob over env ids, e.g. "dmc/*"
    policy: str
    weight: float


MIXES: dict[str, tuple[MixSource, ...]] = {
    "pretrain": (
        MixSource("mw/*", "scripted", 0.30),
        MixSource("mw/*", "biased", 0.10),
        MixSource("rs/*", "biased", 0.25),
        MixSource("dmc/*", "biased", 0.20),
        MixSource("dmc/*", "random", 0.15),
    ),
}


def benchmark_env_ids() -> set[str]:
    """Env ids whose scenes the benchmark evaluates on, in either namespace."""
    import sim_envs
    from sim_envs.registry import METAWORLD_TASKS

    return set(sim_envs.ENV_IDS) | {f"mw/{task}" for task in METAWORLD_TASKS.values()}


def resolve_mix(name: str) -> list[tuple[tuple[str, ...], str, float]]:
    """(env ids, policy, weight) per source, benchmark envs excluded, weights normalised to sum to 1."""
    import sim_envs

    if name not in MIXES:
        raise ValueError(f"unknown mix {name!r}; valid choices: {', '.join(MIXES)}")
    excluded = benchmark_env_ids()
    candidates = [e for e in (*sim_envs.ENV_IDS, *sim_envs.CORPUS_ENV_IDS) if e not in excluded]
    resolved = []
    for source in MIXES[name]:
        envs = tuple(e for e in candidates if fnmatch.fnmatchcase(e, source.envs))
        if envs:
            resolved.append((envs, source.policy, source.weight))
    total = sum(weight for *_, weight in resolved)
    return [(envs, policy, weight / total) for envs, policy, weight in resolved]


def mix_record(name: str) -> dict:
    return {"name": name, "sources": [asdict(s) for s in MIXES[name]],
            "resolved": [{"envs": list(e), "policy": p, "weight": w} for e, p, w in resolve_mix(name)]}


def source_for_episode(resolved, run_seed: int, index: int) -> tuple[str, str]:
    """The (env id, policy) of one episode slot: drawn from the run seed and the index alone."""
    rng = np.random.default_rng(np.random.SeedSequence([run_seed, index, 0x6D6978]))  # "mix"
    weights = np.array([weight for *_, weight in resolved])
    envs, policy, _ = resolved[int(rng.choice(len(resolved), p=weights))]
    return envs[int(rng.integers(len(envs)))], policy
