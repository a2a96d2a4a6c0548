"""Meta-World's scripted experts within the protocol's 15 steps, noise-free and perturbed, on every Meta-World env id.

The policy is ``make_policy("scripted", env_id, NoiseConfig(std, beta=0))``: the expert asked once per env step
(action repeat 10), plus plain Gaussian noise of ``std`` per action dimension. An episode counts as solved if
Meta-World's success holds at any of its 15 steps (as ``data-gen tasks`` keeps instances). Seeds 0..N-1; the policy's
generator is seeded with the episode seed.

    .venv/bin/python benchmarks/bench_metaworld_experts.py [--benchmark-seeds 50] [--corpus-seeds 10] [--env ID ...]
"""
from __future__ import annotations

import argparse
import time

import sim_envs  # noqa: F401  (GL backend first)
import numpy as np

from data_gen.policies import NoiseConfig, make_policy
from sim_envs.base import EPISODE_STEPS
from sim_envs.registry import METAWORLD_TASKS, METAWORLD_V3_TASKS

NOISE_STDS = (0.0, 0.1, 0.2)
BENCHMARK_IDS = tuple(f"vp2/MetaWorld-{name}-v0" for name in METAWORLD_TASKS)
CORPUS_IDS = tuple(f"mw/{task}" for task in METAWORLD_V3_TASKS)


def steps_to_success(env, policy, seed: int) -> int | None:
    """First step (1-based) at which the task is solved, None if never within the episode."""
    observation, _ = env.reset(seed=seed)
    policy.reset(env, np.random.default_rng(seed), seed)
    for step in range(1, EPISODE_STEPS + 1):
        observation, *_ = env.step(np.asarray(policy.act(env, observation), dtype=np.float32))
        if env.unwrapped.success():
            return step
    return None


def measure(env_id: str, seeds: int) -> dict[str, float]:
    env = sim_envs.make(env_id)
    row = {}
    for std in NOISE_STDS:
        policy = make_policy("scripted", env_id, NoiseConfig(std=std, beta=0.0))
        solved = [steps_to_success(env, policy, seed) for seed in range(seeds)]
        hits = [s for s in solved if s is not None]
        row[f"success_pct_std{std}"] = 100.0 * len(hits) / seeds
        if std == 0.0:
            row["median_steps"] = float(np.median(hits)) if hits else float("nan")
    env.close()
    return row


def print_table(title: str, env_ids: tuple[str, ...], seeds: int) -> list[dict[str, float]]:
    print(f"\n{title}: success_pct within {EPISODE_STEPS} steps over {seeds} seeds, by Gaussian noise std")
    header = " ".join(f"{f'std {std}':>8s}" for std in NOISE_STDS)
    print(f"{'env id':34s} {header} {'median steps (std 0)':>21s} {'s':>5s}")
    rows = []
    for env_id in env_ids:
        started = time.perf_counter()
        row = measure(env_id, seeds)
        rows.append(row)
        cells = " ".join(f"{row[f'success_pct_std{std}']:8.0f}" for std in NOISE_STDS)
        print(f"{env_id:34s} {cells} {row['median_steps']:21.1f} {time.perf_counter() - started:5.1f}", flush=True)
    means = " ".join(f"{np.mean([r[f'success_pct_std{std}'] for r in rows]):8.1f}" for std in NOISE_STDS)
    print(f"{'mean':34s} {means}")
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--benchmark-seeds", type=int, default=50, help="episodes per vp2/MetaWorld-* env")
    parser.add_argument("--corpus-seeds", type=int, default=10, help="episodes per mw/<task> env")
    parser.add_argument("--env", nargs="*", default=None, help="only these env ids")
    args = parser.parse_args()
    benchmark, corpus = BENCHMARK_IDS, CORPUS_IDS
    if args.env is not None:
        benchmark = tuple(e for e in BENCHMARK_IDS if e in args.env)
        corpus = tuple(e for e in CORPUS_IDS if e in args.env)
    if benchmark:
        print_table("benchmark envs", benchmark, args.benchmark_seeds)
    if corpus:
        print_table("corpus envs", corpus, args.corpus_seeds)


if __name__ == "__main__":
    main()
