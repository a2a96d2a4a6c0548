"""Collection throughput of ``data-gen collect`` and the projected time of the 5,000-trajectory robosuite corpus.

Target: 5,000 robosuite push trajectories of 30 steps (scripted, noise 0.05) in ≤ 1 hour on a 2-core machine.

    .venv/bin/python benchmarks/bench_collect.py [--episodes 200] [--workers 2]
"""
from __future__ import annotations

import argparse
import os
import tempfile
import time

from data_gen.collect import CollectConfig, collect
from data_gen.inspection import summarize


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="vp2/RobosuitePush-v1")
    parser.add_argument("--episodes", type=int, default=200, help="episodes timed")
    parser.add_argument("--steps", type=int, default=30)
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2], help="worker counts to compare")
    parser.add_argument("--target-episodes", type=int, default=5000, help="size of the projected run")
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for workers in args.workers:
            out = os.path.join(tmp, f"w{workers}.hdf5")
            config = CollectConfig(envs=(args.env,), policy="scripted", episodes=args.episodes, steps=args.steps,
                                   noise=0.05, noise_beta=0.5, seed=0, workers=workers, out=out, progress=False)
            started = time.perf_counter()
            collect(config, command_line="bench_collect")
            seconds = time.perf_counter() - started
            summary = summarize(out)
            rows.append((workers, seconds, args.episodes / seconds, summary["attempts_per_kept_episode"],
                         summary["size_mb"] / args.episodes, args.target_episodes / (args.episodes / seconds) / 60))
    print(f"\n{args.env}, scripted pusher, noise 0.05, {args.steps} steps per trajectory, {args.episodes} kept episodes")
    print(f"{'workers':>7s} {'wall s':>8s} {'episodes/s':>10s} {'attempts/kept':>13s} {'MB/episode':>10s} "
          f"{'projected ' + str(args.target_episodes) + ' (min)':>20s}")
    for workers, seconds, rate, attempts, mb, minutes in rows:
        print(f"{workers:7d} {seconds:8.1f} {rate:10.2f} {attempts:13.2f} {mb:10.3f} {minutes:20.1f}")


if __name__ == "__main__":
    main()
