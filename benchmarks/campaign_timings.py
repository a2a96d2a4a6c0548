"""How long each task instance of a campaign took, read from its episode records: per instance the processor and the
precision the models planned on and in, each results file's minutes of episodes (their ``episode_seconds`` summed: the
wall time of a file's instance when it runs alone, not counting set-up), and per task the range of its planning calls
over all the files. The rows of ``results/vp2_sampler/CAMPAIGN.md``'s flow and discrete table; a test holds them to
this script's, so the timings there are the records', not retyped. Records from before 2026-12-20 name the processor
without its family and model ("AMD EPYC" for three generations): CAMPAIGN.md says which those were.

    .venv/bin/python benchmarks/campaign_timings.py results/vp2_sampler/optical_flow.jsonl \\
        results/vp2_sampler/adaworld_discrete.jsonl --instances 0-13
"""
from __future__ import annotations

import argparse

from sim_envs.cli import expand_ranges, int_or_range
from vp2_eval.results import read_records

# the table's call columns: heading, and the suite's tasks that share it (the three buttons plan alike)
TASK_GROUPS = (("push", ("vp2/RobosuitePush-v1",)), ("slide", ("vp2/RoboDesk-OpenSlide-v1",)),
               ("buttons", ("vp2/RoboDesk-PushBlue-v1", "vp2/RoboDesk-PushGreen-v1", "vp2/RoboDesk-PushRed-v1")),
               ("upright block", ("vp2/RoboDesk-UprightBlockOffTable-v1",)))


def seconds_range(values: list[float]) -> str:
    return f"{min(values):.1f}-{max(values):.1f}" if values else "-"


def instance_row(instance: int, runs: list[list[dict]]) -> str:
    """One markdown row: the instance, its processors and precisions, each run's minutes, each task group's calls."""
    episodes = [[r for r in run if r["instance"] == instance] for run in runs]
    if not all(episodes):
        raise SystemExit(f"instance {instance}: a results file has no episode of it")
    processors = sorted({r.get("cpu", "unnamed") for run in episodes for r in run})
    precisions = sorted({r["precision"] for run in episodes for r in run})
    minutes = " / ".join(f"{sum(r['episode_seconds'] for r in run) / 60:.0f}" for run in episodes)
    calls = [seconds_range([r["planning_call_seconds"] for run in episodes for r in run
                            if r["task"] in tasks and r.get("planning_call_seconds")])
             for _, tasks in TASK_GROUPS]
    return f"| {instance} | {'; '.join(processors)} | {', '.join(precisions)} | {minutes} | " + " | ".join(calls) + " |"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("results", nargs="+", help="results files (.jsonl), one minutes figure each, in this order")
    parser.add_argument("--instances", type=int_or_range, nargs="+", required=True,
                        help="task instances (or ranges A-B, inclusive)")
    args = parser.parse_args()
    runs = [read_records(path) for path in args.results]
    names = " / ".join(run[0]["model"] if run else path for run, path in zip(runs, args.results))
    wanted = list(expand_ranges(args.instances))
    print(f"| instance | processor | precision | minutes ({names}) | "
          + " | ".join(f"{heading} call s" for heading, _ in TASK_GROUPS) + " |")
    print("|---" * (4 + len(TASK_GROUPS)) + "|")
    for instance in wanted:
        print(instance_row(instance, runs))


if __name__ == "__main__":
    main()
