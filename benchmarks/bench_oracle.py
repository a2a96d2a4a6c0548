"""The simulator oracle's speed and success on shipped instances: ``vp2-eval run --model simulator`` into a scratch
results file, then per task the time of one planning call (the target: ≤ 10 s for 200 × 10 on 2 cores), of one
episode, the projected time of the full protocol (all instances, 4 seeds), and the success rate.

    .venv/bin/python benchmarks/bench_oracle.py [--tasks RobosuitePush-v1 RoboDesk-PushRed-v1] [--instances 2]
        [--workers 2] [--cost pixel_sse]
    # planning calls only, tasks side by side in one run (each one step into its first instance), with their ratio
    .venv/bin/python benchmarks/bench_oracle.py --tasks RobosuitePush-v1 RobosuitePush-v2 --planning-calls 3 \
        [--oracle-start replay|current] [--out results/push_v2/planning_call]   # also PREFIX.json and PREFIX.md
"""
from __future__ import annotations

import argparse
import json
import os
import tempfile

import numpy as np

from data_gen.task_sets import load_task_file
from sim_envs.files import write_text_atomically
from vp2_eval.models import SIMULATOR_STARTS
from vp2_eval.results import cpu_model, read_records
from vp2_eval.runner import RunConfig, run
from vp2_eval.suites import task_file


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", nargs="+", default=["RobosuitePush-v1", "RoboDesk-PushRed-v1"])
    parser.add_argument("--instances", type=int, default=2, help="first N instances per task")
    parser.add_argument("--seeds", type=int, nargs="+", default=[1])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--samples", type=int, default=0, help="0: the protocol's")
    parser.add_argument("--cost", default="pixel_sse", help="protocol needs the RoboDesk classifiers")
    parser.add_argument("--planning-calls", type=int, default=0,
                        help="time this many planning calls per task instead of running episodes")
    parser.add_argument("--oracle-start", default="replay", choices=SIMULATOR_STARTS,
                        help="where the oracle's samples start (replay: VP²'s, one step back)")
    parser.add_argument("--out", default="", help="with --planning-calls: also write the table to OUT.md and OUT.json")
    args = parser.parse_args()
    if args.planning_calls < 0:
        parser.error(f"--planning-calls must be >= 0, got {args.planning_calls}")
    if args.out and not args.planning_calls:
        parser.error("--out writes the planning-call table: give --planning-calls N too")
    if args.planning_calls:
        time_planning_calls(args)
        return
    with tempfile.TemporaryDirectory() as scratch:
        out = os.path.join(scratch, "oracle.jsonl")
        run(RunConfig(model="simulator", suite=tuple(args.tasks), first_instances=args.instances,
                      seeds=tuple(args.seeds), workers=args.workers, samples=args.samples, cost=args.cost,
                      oracle_start=args.oracle_start, out=out))
        records = read_records(out)
    print(f"\nsimulator oracle, MPPI, {args.workers} workers, first {args.instances} instances, seeds {args.seeds}")
    header = (f"{'task':<34} {'samples':>7} {'call_s':>7} {'episode_s':>9} {'success_pct':>11} "
              f"{'full_protocol_h':>15}")
    print(header)
    print("-" * len(header))
    for task in dict.fromkeys(r["task"] for r in records):
        rows = [r for r in records if r["task"] == task]
        episode = float(np.mean([r["episode_seconds"] for r in rows]))
        full = episode * len(load_task_file(task_file(task))) * 4 / 3600
        print(f"{task:<34} {rows[0]['samples']:>7} {np.mean([r['planning_call_seconds'] for r in rows]):>7.2f} "
              f"{episode:>9.1f} {100 * np.mean([r['success'] for r in rows]):>11.1f} {full:>15.1f}")


def time_planning_calls(args) -> None:
    """The oracle's planning call alone, per task: the protocol's MPPI one zero action into the first instance, the
    oracle synced as an episode syncs it (the state, and the state that action started from)."""
    import time

    import sim_envs
    from vp2_eval.task_model import TaskModel, episode_rng
    from vp2_eval.suites import resolve_tasks

    tasks = resolve_tasks(args.tasks)
    seconds = {}
    for task in tasks:
        instance = load_task_file(task_file(task))[0]
        env = sim_envs.make(task).unwrapped
        model = TaskModel(RunConfig(model="simulator", suite=(task,), workers=args.workers, samples=args.samples,
                                    cost=args.cost, oracle_start=args.oracle_start), task, env.action_space.shape[0])
        env.reset(seed=instance.seed)
        env.set_state(instance.initial_state)
        previous = env.get_state()
        start_frame = env.render().astype(np.float32) / 255.0
        frame = env.step(np.zeros(env.action_space.shape, np.float32))[0]["image"].astype(np.float32) / 255.0
        context = np.stack([start_frame, frame])
        plan = model.planner(instance.goal_image, episode_rng(task, instance.index, 1))
        model.sync(env.get_state(), previous)
        plan(context, None, np.zeros(env.action_space.shape))  # the workers' first call builds their envs
        times = []
        for _ in range(args.planning_calls):
            start = time.perf_counter()
            plan(context, None, np.zeros(env.action_space.shape))
            times.append(time.perf_counter() - start)
        seconds[task] = float(np.median(times))
        model.close()
        env.close()
    first = tasks[0]
    command = (f"benchmarks/bench_oracle.py --tasks {' '.join(args.tasks)} --planning-calls {args.planning_calls} "
               f"--workers {args.workers} --oracle-start {args.oracle_start}")
    lines = [f"# The oracle's planning call, side by side: {args.workers} workers, oracle start {args.oracle_start}, "
             f"median of {args.planning_calls}", "", f"`{command}` on {cpu_model()}", "",
             "| task | seconds per planning call | against the first |", "|---|---|---|"]
    lines += [f"| {task} | {seconds[task]:.2f} | {seconds[task] / seconds[first]:.2f} |" for task in tasks]
    print("\n" + "\n".join(lines))
    if args.out:
        record = {"command": command, "cpu": cpu_model(), "workers": args.workers, "oracle_start": args.oracle_start,
                  "calls": args.planning_calls, "seconds_per_call": {t: round(seconds[t], 3) for t in tasks}}
        os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
        write_text_atomically(args.out + ".json", json.dumps(record, indent=1) + "\n")
        write_text_atomically(args.out + ".md", "\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
