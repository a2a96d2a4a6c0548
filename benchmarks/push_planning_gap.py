"""Where planning the robosuite push fails, with the simulator itself as the model: the protocol's MPPI on the
benchmark's push instances under two costs (pixel SSE to the goal image, the protocol's; or the task's own score
read from simulator state, the max object distance to its goal summed over the predicted steps, in mm so that
γ = 0.05 weighs it sharply) and two starts (the instance's reset state, or the state ``--start-step`` steps along the
noise-free scripted run that made its goal: after the script's approach behind the object at 9). One JSON line per
episode appended to ``--out`` (finished ones are skipped on a rerun), then a table of solved episodes per setting.
README "Results so far" reads its numbers; ~3 minutes per episode on one core.

    .venv/bin/python benchmarks/push_planning_gap.py --instances 0 1 2 3 4 --seeds 1 --out results/push_gap.jsonl
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time
import types

import sim_envs  # noqa: F401  (GL backend before mujoco)
import numpy as np

from data_gen.policies import NoiseConfig, make_policy
from data_gen.task_sets import load_task_file, scripted_run
from vp2_eval.costs import pixel_sse
from vp2_eval.episode import run_episode
from vp2_eval.models import SimulatorModel
from vp2_eval.planners import mppi_plan
from vp2_eval.task_model import episode_rng
from vp2_eval.suites import DEFAULT_TASKS_DIR, protocol_mppi, task_file

TASK = "vp2/RobosuitePush-v1"
COSTS = ("pixel", "state")


def start_state(env, instance, steps: int) -> np.ndarray:
    """The state ``steps`` steps along the scripted run that made the instance's goal (0: its initial state)."""
    if steps == 0:
        return instance.initial_state
    for _ in scripted_run(env, make_policy("scripted", TASK, NoiseConfig()), instance.seed, instance.index, steps):
        pass
    return env.get_state()


def run_one(env, simulator: SimulatorModel, instance, seed: int, cost: str, start: int, first_noise_scale: float):
    config = dataclasses.replace(protocol_mppi(TASK, env.action_space.shape[0]), first_noise_scale=first_noise_scale)
    goal = instance.goal_image.astype(np.float32) / 255.0
    if cost == "pixel":
        def predict(context, actions):
            return simulator.play(actions, judge=False)[0].astype(np.float32) / 255.0
        cost_of = pixel_sse
    else:
        def predict(context, actions):  # the score at every predicted step, as (S, N, 1, 1, 1) "frames"
            return simulator.play(actions, instance.goal_state)[1][:, :, None, None, None]

        def cost_of(predicted, _goal):
            return 1000.0 * predicted.reshape(len(predicted), -1).sum(axis=1)
    model = types.SimpleNamespace(predict=predict)  # all mppi_plan asks of a model
    rng = episode_rng(TASK, instance.index, seed)

    def plan(context, previous, past):
        return mppi_plan(model, context, goal, cost_of, config, rng, previous, past)
    started = dataclasses.replace(instance, initial_state=start_state(env, instance, start))
    env.reset(seed=instance.seed)
    env.set_state(started.initial_state)
    start_score = float(env.score(instance.goal_state))
    clock = time.perf_counter()
    result = run_episode(env, started, plan, rng, sync=simulator.sync, stop_at_success=True)
    return {"instance": instance.index, "seed": seed, "cost": cost, "start_step": start,
            "first_noise_scale": first_noise_scale, "success": bool(result.success),
            "start_score": round(start_score, 4), "best_score": round(float(result.best_score), 4),
            "final_score": round(float(result.final_score), 4), "steps_played": result.steps_played,
            "episode_seconds": round(time.perf_counter() - clock, 1)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--instances", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument("--seeds", type=int, nargs="+", default=[1])
    parser.add_argument("--costs", nargs="+", choices=COSTS, default=list(COSTS))
    parser.add_argument("--start-steps", type=int, nargs="+", default=[0, 9],
                        help="steps along the scripted run to start from (0: the instance's reset state)")
    parser.add_argument("--first-noise-scale", type=float, default=1.0,
                        help="MPPI's first noise step (1: VP²'s sampler; 0.5: this package's before 2026-12-15)")
    parser.add_argument("--tasks-dir", default=DEFAULT_TASKS_DIR)
    parser.add_argument("--out", default="results/push_gap.jsonl")
    args = parser.parse_args()

    instances = load_task_file(task_file(TASK, args.tasks_dir))
    done = []
    if os.path.exists(args.out):
        done = [json.loads(line) for line in open(args.out) if line.strip()]
    key = ("instance", "seed", "cost", "start_step", "first_noise_scale")
    finished = {tuple(r[k] for k in key) for r in done}
    env = sim_envs.make(TASK).unwrapped
    simulator = SimulatorModel(TASK, workers=1)
    try:
        for cost in args.costs:
            for start in args.start_steps:
                for index in args.instances:
                    for seed in args.seeds:
                        if (index, seed, cost, start, args.first_noise_scale) in finished:
                            continue
                        record = run_one(env, simulator, instances[index], seed, cost, start,
                                         args.first_noise_scale)
                        print(json.dumps(record), flush=True)
                        with open(args.out, "a") as f:
                            f.write(json.dumps(record) + "\n")
                        done.append(record)
    finally:
        simulator.close()
        env.close()
    print(f"\n{'cost':<6} {'start_step':>10} {'first_noise':>11} {'solved':>8}  unsolved end (cm)")
    settings = sorted({(r["cost"], r["start_step"], r["first_noise_scale"]) for r in done})
    for cost, start, scale in settings:
        rows = [r for r in done if (r["cost"], r["start_step"], r["first_noise_scale"]) == (cost, start, scale)]
        unsolved = sorted(round(100 * r["final_score"], 1) for r in rows if not r["success"])
        print(f"{cost:<6} {start:>10} {scale:>11} {sum(r['success'] for r in rows):>3} / {len(rows):<3}  {unsolved}")


if __name__ == "__main__":
    main()
