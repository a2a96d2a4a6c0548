"""Episodes per hour through the local spawn pool and through Ray, with 1 and 2 workers, for collection and for
evaluation, and the scaling model for N machines.

Collection: ``data-gen collect`` of scripted robosuite pushes (30 steps, noise 0.05). Evaluation: ``vp2-eval run``
with the simulator oracle on one robosuite push instance per seed at a reduced sample count (``--samples``, so a row
takes minutes, not hours; the per-episode work scales linearly with it). Ray starts a local instance with as many CPUs
as workers.

    .venv/bin/python benchmarks/bench_scale_out.py [--episodes 40] [--eval-episodes 4] [--samples 20]
"""
from __future__ import annotations

import argparse
import os
import tempfile
import time

from data_gen.collect import CollectConfig, collect
from vp2_eval.runner import RunConfig, run


def _collect_rate(backend: str, workers: int, episodes: int, tmp: str) -> float:
    out = os.path.join(tmp, f"collect_{backend}_{workers}.hdf5")
    config = CollectConfig(envs=("vp2/RobosuitePush-v1",), policy="scripted", episodes=episodes, steps=30, noise=0.05,
                           seed=0, workers=workers, backend=backend, out=out, progress=False)
    started = time.perf_counter()
    collect(config, command_line="bench_scale_out")
    return episodes / (time.perf_counter() - started) * 3600


def _eval_rate(backend: str, workers: int, episodes: int, samples: int, tmp: str) -> float:
    config = RunConfig(model="simulator", suite=("vp2/RobosuitePush-v1",), first_instances=1,
                       seeds=tuple(range(1, episodes + 1)), samples=samples, workers=workers, backend=backend,
                       out=os.path.join(tmp, f"eval_{backend}_{workers}.jsonl"), progress=False)
    started = time.perf_counter()
    run(config)
    return episodes / (time.perf_counter() - started) * 3600


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=40, help="collected episodes per row")
    parser.add_argument("--eval-episodes", type=int, default=4, help="evaluated episodes per row")
    parser.add_argument("--samples", type=int, default=20, help="oracle samples per plan (the protocol: 200)")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for backend in ("local", "ray"):
            for workers in args.workers:
                rows.append((backend, workers, _collect_rate(backend, workers, args.episodes, tmp),
                             _eval_rate(backend, workers, args.eval_episodes, args.samples, tmp)))
    print(f"\nepisodes/hour: collection (robosuite push, scripted, 30 steps) and evaluation (simulator oracle, "
          f"{args.samples} samples per plan)")
    print(f"{'backend':>8s} {'workers':>7s} {'collect ep/h':>13s} {'evaluate ep/h':>14s}")
    for backend, workers, collect_rate, eval_rate in rows:
        print(f"{backend:>8s} {workers:7d} {collect_rate:13.0f} {eval_rate:14.1f}")
    print("""
Scaling model: an episode is independent work (its seeds derive from the run seed and its index), so N machines of c
cores run ~N*c episodes at once. Serial parts: the driver writes every shard or results line (~ms each) and merges the
shards at the end (seconds per thousand episodes); Ray adds its start-up (seconds) and ships each collected episode
(~0.4 MB of frames) to the driver. The local oracle parallelises inside a planning call (the 200 samples over the
workers); on Ray each episode simulates in one process and the parallelism is across episodes instead.""")


if __name__ == "__main__":
    main()
