"""The simulator oracle's speed and success on shipped instances: ``vp2-eval run --model simulator`` into a scratch
results file, then per task the time of one planning call (the target: ≤ 10 s for 200 × 10 on 2 cores), of one
episode, the projected time of the full protocol (all instances, 4 seeds), and the success rate.

    .venv/bin/python benchmarks/bench_oracle.py [--tasks RobosuitePush-v1 RoboDesk-PushRed-v1] [--instances 2]
        [--workers 2] [--cost pixel_sse]
"""
from __future__ import annotations

import argparse
import os
import tempfile

import numpy as np

from data_gen.task_sets import load_task_file
from vp2_eval.results import read_records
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
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as scratch:
        out = os.path.join(scratch, "oracle.jsonl")
        run(RunConfig(model="simulator", suite=tuple(args.tasks), first_instances=args.instances,
                      seeds=tuple(args.seeds), workers=args.workers, samples=args.samples, cost=args.cost, out=out))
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


if __name__ == "__main__":
    main()
