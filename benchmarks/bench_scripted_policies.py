"""How often each RoboDesk script solves its task within one 15-step episode, noise-free and perturbed, and
noise-free within a longer horizon (``--long-horizon``, default 40 steps: the slide's friction makes its script need
~23 steps, longer than an episode).

Seeds are drawn as ``data-gen tasks`` draws them (``instance_seed(suite seed, env id, index, attempt 0)``), each
episode runs from ``reset(seed)`` as there, and success counts at any step. Perturbed rows add plain Gaussian action
noise (``Perturbed(policy, NoiseConfig(std, beta=0))``), the protocol's 0.1 and 0.2 for the training data.

    .venv/bin/python benchmarks/bench_scripted_policies.py [--seeds 50] [--task open_slide ...]
        [--out results/robodesk_v1_scripts]   (also writes OUT.md and OUT.json)
"""
from __future__ import annotations

import argparse
import json
import time

import sim_envs
import numpy as np

from data_gen.policies.base import NoiseConfig, Perturbed
from data_gen.policies.robodesk_scripts import TASK_OF_ENV_ID, RoboDeskScript
from data_gen.task_sets import instance_seed
from sim_envs.base import EPISODE_STEPS, SimulationUnstableError
from sim_envs.files import write_text_atomically
from vp2_eval.results import cpu_model

NOISE_STDS = (0.1, 0.2)


def steps_to_success(env, policy, seed: int, index: int, horizon: int = EPISODE_STEPS) -> int | None:
    """The first step (1-based) at which the task is solved, or None if it never is within ``horizon`` steps (an
    episode whose simulation went unstable counts as unsolved, as collection discards it). Steps the unwrapped env,
    which has no 15-step truncation."""
    observation, _ = env.reset(seed=seed)
    policy.reset(env, np.random.default_rng(seed), index)
    for step in range(1, horizon + 1):
        try:
            observation, *_ = env.unwrapped.step(np.asarray(policy.act(env, observation), dtype=np.float32))
        except SimulationUnstableError:
            return None
        if env.unwrapped.success():
            return step
    return None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=50, help="episodes per task and noise level")
    parser.add_argument("--suite-seed", type=int, default=0, help="suite seed the instance seeds derive from")
    parser.add_argument("--long-horizon", type=int, default=40, help="steps for the noise-free long-horizon column")
    parser.add_argument("--task", action="append", choices=sorted(TASK_OF_ENV_ID.values()),
                        help="only these tasks (repeat); default all seven")
    parser.add_argument("--out", default="", help="also write OUT.md and OUT.json")
    args = parser.parse_args()
    if args.seeds < 1 or args.long_horizon < 1:
        parser.error("--seeds and --long-horizon must be at least 1")
    tasks = args.task or list(TASK_OF_ENV_ID.values())
    env_of_task = {task: env_id for env_id, task in TASK_OF_ENV_ID.items()}

    header = (f"{'task':<26} {'success_pct':>11} {'mean_steps':>10} "
              + " ".join(f"{f'std {std} pct':>12}" for std in NOISE_STDS)
              + f" {f'{args.long_horizon}-step pct':>13} {'s/episode':>9}")
    print(header)
    print("-" * len(header))
    records = {}
    for task in tasks:
        env_id = env_of_task[task]
        env = sim_envs.make(env_id)
        seeds = [instance_seed(args.suite_seed, env_id, index, 0) for index in range(args.seeds)]
        start = time.perf_counter()
        clean = [steps_to_success(env, RoboDeskScript(task), seed, i) for i, seed in enumerate(seeds)]
        seconds = (time.perf_counter() - start) / len(seeds)
        perturbed = []
        for std in NOISE_STDS:
            policy = Perturbed(RoboDeskScript(task), NoiseConfig(std=std, beta=0.0))
            perturbed.append([steps_to_success(env, policy, seed, i) for i, seed in enumerate(seeds)])
        long = [steps_to_success(env, RoboDeskScript(task), seed, i, args.long_horizon) for i, seed in enumerate(seeds)]
        env.close()
        solved = [s for s in clean if s is not None]
        record = {"solved": len(solved) / len(clean), "mean_steps": float(np.mean(solved)) if solved else None,
                  "solved_with_noise": {str(std): float(np.mean([s is not None for s in run]))
                                        for std, run in zip(NOISE_STDS, perturbed)},
                  "solved_long_horizon": float(np.mean([s is not None for s in long])),
                  "seconds_per_episode": seconds}
        records[task] = record
        mean_steps = "-" if record["mean_steps"] is None else f"{record['mean_steps']:.1f}"
        rates = " ".join(f"{100.0 * rate:>12.0f}" for rate in record["solved_with_noise"].values())
        print(f"{task:<26} {100.0 * record['solved']:>11.0f} {mean_steps:>10} {rates} "
              f"{100.0 * record['solved_long_horizon']:>13.0f} {seconds:>9.2f}", flush=True)
    if args.out:
        write_record(args, records)


def write_record(args, records: dict) -> None:
    command = (f"benchmarks/bench_scripted_policies.py --seeds {args.seeds} --long-horizon {args.long_horizon}"
               + "".join(f" --task {t}" for t in args.task or ()))
    noise_columns = " / ".join(str(std) for std in NOISE_STDS)
    lines = ["# The RoboDesk scripts on v1: how often each solves its task", "",
             f"`{command}` on {cpu_model()}, {time.strftime('%Y-%m-%d')}; {args.seeds} instance seeds per task (those "
             "of the v1 ids, as `data-gen tasks` draws them); success at any step", "",
             f"| task | {EPISODE_STEPS} steps (one episode) | {args.long_horizon} steps | noise {noise_columns}, "
             f"{EPISODE_STEPS} steps | mean steps to success |", "|---|---|---|---|---|"]
    for task, r in records.items():
        noisy = " / ".join(f"{100 * r['solved_with_noise'][str(std)]:.0f}" for std in NOISE_STDS)
        steps = "-" if r["mean_steps"] is None else f"{r['mean_steps']:.1f}"
        lines.append(f"| {task} | {100 * r['solved']:.0f} % | {100 * r['solved_long_horizon']:.0f} % | {noisy} % | "
                     f"{steps} |")
    write_text_atomically(args.out + ".json", json.dumps(
        {"command": command, "cpu": cpu_model(), "date": time.strftime("%Y-%m-%d"), "seeds": args.seeds,
         "tasks": records}, indent=1) + "\n")
    write_text_atomically(args.out + ".md", "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
