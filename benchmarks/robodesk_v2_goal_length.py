"""Where VP²'s RoboDesk goals come from: how often VP²'s own scripts (``data_gen.policies.vp2_robodesk_scripts``) on
``vp2/RoboDesk-*-v2`` end a trajectory of L steps in a solved state, per task, noise level and L, beside VP²'s
simulator success rate on that task.

VP²'s goal is the last state of a scripted trajectory (its goals file is not public). Its planner's cost pulls
towards the goal image, so a goal that is not itself solved pulls the planner away from success; how often the
script's last state is solved bounds what a goal-following planner can score. ``data-gen tasks`` reads the chosen L
and noise from this record's reasoning (data_gen/task_sets.py). Seeds as ``data-gen tasks`` draws them.

    .venv/bin/python benchmarks/robodesk_v2_goal_length.py [--seeds 10] [--steps 30] [--task open_slide ...]
        [--out results/robodesk_v2_goal_length]
"""
from __future__ import annotations

import argparse
import json
import time

import sim_envs
import numpy as np

from data_gen.policies import NoiseConfig, make_policy
from data_gen.policies.robodesk_scripts import TASK_OF_ENV_ID
from data_gen.task_sets import instance_seed
from sim_envs.base import SimulationUnstableError
from sim_envs.files import write_text_atomically
from vp2_eval.results import cpu_model

NOISE_STDS = (0.0, 0.1, 0.2)
LENGTHS = (15, 20, 25, 30)
# VP²'s simulator success per task (iVideoGPT, arXiv 2405.15223, Table 6; ../shared/reference/VP2_PROTOCOL.md)
VP2_SIMULATOR = {"push_red": 0.900, "push_green": 0.967, "push_blue": 1.000, "open_slide": 0.717,
                 "open_drawer": 0.767, "upright_block_off_table": 0.900, "flat_block_off_table": 0.133}


def solved_per_step(env, env_id: str, seed: int, index: int, noise: float, steps: int) -> list[bool]:
    """Success after each of ``steps`` scripted actions from ``reset(seed)`` (an unstable run: unsolved from there)."""
    policy = make_policy("scripted", env_id, NoiseConfig(std=noise))
    observation, _ = env.reset(seed=seed)
    policy.reset(env, np.random.default_rng(seed), index)
    solved = []
    for _ in range(steps):
        try:
            observation, *_ = env.unwrapped.step(policy.act(env, observation))
        except SimulationUnstableError:
            return solved + [False] * (steps - len(solved))
        solved.append(bool(env.unwrapped.success()))
    return solved


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=10, help="trajectories per task and noise level")
    parser.add_argument("--steps", type=int, default=max(LENGTHS), help="trajectory length played")
    parser.add_argument("--suite-seed", type=int, default=0)
    parser.add_argument("--task", action="append", choices=sorted(TASK_OF_ENV_ID.values()),
                        help="only these tasks (repeat); default all seven")
    parser.add_argument("--out", default="results/robodesk_v2_goal_length", help="writes OUT.json and OUT.md")
    args = parser.parse_args()
    if args.seeds < 1 or args.steps < 1:
        parser.error("--seeds and --steps must be at least 1")
    lengths = [length for length in LENGTHS if length <= args.steps] or [args.steps]
    tasks = args.task or list(TASK_OF_ENV_ID.values())
    records = {}
    for task in tasks:
        env_id = next(e for e, t in TASK_OF_ENV_ID.items() if t == task).replace("-v1", "-v2")
        env = sim_envs.make(env_id)
        records[task] = {}
        start = time.perf_counter()
        for noise in NOISE_STDS:
            runs = [solved_per_step(env, env_id, instance_seed(args.suite_seed, env_id, i, 0), i, noise, args.steps)
                    for i in range(args.seeds)]
            records[task][str(noise)] = {
                "last_state_solved": {str(L): float(np.mean([run[L - 1] for run in runs])) for L in lengths},
                "solved_by": {str(L): float(np.mean([any(run[:L]) for run in runs])) for L in lengths},
                "first_solved_step": [next((t + 1 for t, s in enumerate(run) if s), None) for run in runs]}
            print(f"{task} noise {noise}: last state solved at L={lengths}: "
                  f"{[round(100 * records[task][str(noise)]['last_state_solved'][str(L)]) for L in lengths]} %",
                  flush=True)
        env.close()
        records[task]["seconds"] = time.perf_counter() - start
    command = "benchmarks/robodesk_v2_goal_length.py " + " ".join(
        f"--{k.replace('_', '-')} {v}" for k, v in (("seeds", args.seeds), ("steps", args.steps)))
    header = f"`{command}` on {cpu_model()}, {time.strftime('%Y-%m-%d')}; {args.seeds} trajectories per task and noise"
    lines = ["# VP²'s RoboDesk scripts on v2: is the trajectory's last state solved?", "", header, "",
             "| task | VP² simulator | " + " | ".join(f"σ {n}: last state solved at L = {', '.join(map(str, lengths))}"
                                                       for n in NOISE_STDS) + " |",
             "|---|---|" + "---|" * len(NOISE_STDS)]
    for task, by_noise in records.items():
        cells = [" / ".join(f"{100 * by_noise[str(n)]['last_state_solved'][str(L)]:.0f}" for L in lengths)
                 for n in NOISE_STDS]
        lines.append(f"| {task} | {100 * VP2_SIMULATOR[task]:.1f} % | " + " | ".join(f"{c} %" for c in cells) + " |")
    write_text_atomically(args.out + ".json", json.dumps(
        {"command": command, "cpu": cpu_model(), "date": time.strftime("%Y-%m-%d"), "lengths": lengths,
         "vp2_simulator": VP2_SIMULATOR, "tasks": records}, indent=1) + "\n")
    write_text_atomically(args.out + ".md", "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
