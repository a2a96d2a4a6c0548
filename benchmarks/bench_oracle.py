"""The simulator oracle on shipped task instances: MPPI (the protocol's defaults) with the pixel-SSE cost, planning
with the ground-truth simulator across spawned workers. Prints per instance the start and best object score, success,
and the time of one planning call and of the episode (the protocol: one zero action, then 14 planned ones).

    .venv/bin/python benchmarks/bench_oracle.py [--instances 0 1] [--workers 2] [--trace]
"""
from __future__ import annotations

import argparse
import time

import sim_envs
import numpy as np

from data_gen.task_sets import load_task_file
from vp2_eval.costs import pixel_sse
from vp2_eval.models import SimulatorModel
from vp2_eval.planners import MPPIConfig, mppi_plan


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", default="tasks/RobosuitePush-v1.hdf5", help="a shipped task file")
    parser.add_argument("--instances", type=int, nargs="+", default=[0, 1])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--samples", type=int, default=200)
    parser.add_argument("--trace", action="store_true", help="print the executed action and hand position per step")
    args = parser.parse_args()
    instances = load_task_file(args.tasks)
    env_id = instances[0].env_id
    model = SimulatorModel(env_id, workers=args.workers)
    env = sim_envs.make(env_id).unwrapped
    rows = []
    for index in args.instances:
        instance = instances[index]
        env.reset(seed=instance.seed)
        env.set_state(instance.initial_state)
        frames = [env.render(), env.step(np.zeros(env.action_space.shape, np.float32))[0]["image"]]
        score = env.score if env.goal_conditioned else (lambda goal: 0.0 if env.success() else 1.0)
        start = best = score(instance.goal_state)
        mean, past, calls, started = None, np.zeros(env.action_space.shape), [], time.perf_counter()
        rng = np.random.default_rng(index)
        config = MPPIConfig(samples=args.samples, noise_std=(0.5, 0.5, 0.5, 0.0) if env.action_space.shape[0] == 4
                            else (0.5, 0.5, 0.5, 0.1, 0.1))
        for step in range(14):
            model.sync(env.get_state())
            call = time.perf_counter()
            mean, _ = mppi_plan(model, np.stack(frames[-2:]) / 255.0, instance.goal_image / 255.0, pixel_sse, config,
                                rng, mean, past)
            calls.append(time.perf_counter() - call)
            past = mean[0]
            observation, *_ = env.step(past.astype(np.float32))
            frames.append(observation["image"])
            best = min(best, score(instance.goal_state))
            if args.trace:
                print(f"  step {step + 1:2d} action {np.round(past, 2)} hand {np.round(observation['state'][:3], 3)} "
                      f"score {score(instance.goal_state):.3f}")
        rows.append((index, start, best, best < 0.05 if env.goal_conditioned else best == 0.0, np.mean(calls),
                     time.perf_counter() - started))
        print(*rows[-1], flush=True)
    model.close()
    print(f"\n{env_id}, MPPI {args.samples} x {MPPIConfig.horizon}, {args.workers} workers")
    print(f"{'instance':>8s} {'start':>7s} {'best':>7s} {'success':>7s} {'call s':>7s} {'episode s':>9s}")
    for index, start, best, success, call, episode in rows:
        print(f"{index:8d} {start:7.3f} {best:7.3f} {str(success):>7s} {call:7.2f} {episode:9.0f}")


if __name__ == "__main__":
    main()
