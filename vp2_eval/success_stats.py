"""Per-task statistics from episode records alone: success % over all of a task's episodes, ± the standard error of
the seeds' rates (the protocol runs 4 seeds per instance); the oracle-normalized aggregate (each task's success over
the oracle's on the same instances, averaged over tasks, ×100: the aggregate the AdaWorld paper reports); and the
episode counts and median timings a table prints under itself.
"""
from __future__ import annotations

from collections import Counter, defaultdict
from dataclasses import dataclass

import numpy as np

from vp2_eval.results import ResultsError


@dataclass
class TaskStats:
    success_pct: float
    stderr_pct: float
    episodes: int
    seeds: int
    instances: tuple[int, ...]
    task_set_version: int
    instance_hashes: dict[int, str]  # instance index -> the fingerprint of the task instance it ran on


def short_task(task: str) -> str:
    return task.removeprefix("vp2/").rsplit("-v", 1)[0]


def task_stats(records: list[dict]) -> dict[str, TaskStats]:
    by_task: dict[str, list[dict]] = defaultdict(list)
    for record in records:
        by_task[record["task"]].append(record)
    stats = {}
    for task, rows in by_task.items():
        per_seed: dict[int, list[bool]] = defaultdict(list)
        for row in rows:
            per_seed[int(row["seed"])].append(bool(row["success"]))
        rates = np.array([100.0 * np.mean(v) for _, v in sorted(per_seed.items())])
        stderr = float(rates.std(ddof=1) / np.sqrt(len(rates))) if len(rates) > 1 else 0.0
        versions = {int(row["task_set_version"]) for row in rows}
        if len(versions) > 1:
            raise ResultsError(f"{task}: records from task-set versions {sorted(versions)} mixed in one run")
        hashes: dict[int, str] = {}
        for row in rows:
            if hashes.setdefault(int(row["instance"]), row["instance_hash"]) != row["instance_hash"]:
                raise ResultsError(f"{task}: instance {row['instance']} ran on two different task files (instance "
                                   f"hashes {hashes[int(row['instance'])]} and {row['instance_hash']}) in one run")
        # the rate over all episodes: the mean of the seeds' rates where every seed ran the same instances, and not
        # skewed towards a seed that has run only a few of them yet where a campaign is partway through a seed
        success = 100.0 * float(np.mean([bool(row["success"]) for row in rows]))
        stats[task] = TaskStats(success, stderr, len(rows), len(rates), tuple(sorted(hashes)),
                                versions.pop(), hashes)
    return stats


def check_comparable(model: str, stats: dict[str, TaskStats], oracle: dict[str, TaskStats]) -> None:
    """Normalizing needs the same task-set version and the same instances per task, from the same task file."""
    for task, s in stats.items():
        if task not in oracle:  # left out of the aggregate, and named under the table
            continue
        o = oracle[task]
        if s.task_set_version != o.task_set_version:
            raise ResultsError(f"cannot normalize {model} on {task}: task-set version {s.task_set_version}, the "
                               f"oracle's {o.task_set_version}")
        if s.instances != o.instances:
            only_model = sorted(set(s.instances) - set(o.instances))
            only_oracle = sorted(set(o.instances) - set(s.instances))
            raise ResultsError(f"cannot normalize {model} on {task}: different instances (only in {model}: "
                               f"{only_model or 'none'}; only in the oracle: {only_oracle or 'none'}); --instances "
                               "restricts every run to the ones given")
        changed = [i for i in s.instances if s.instance_hashes[i] != o.instance_hashes[i]]
        if changed:
            raise ResultsError(f"cannot normalize {model} on {task}: instances {changed} are not the oracle's (another "
                               "task file: the instance hashes differ); --instances keeps the ones that agree")


def normalized_aggregate(stats: dict[str, TaskStats], oracle: dict[str, TaskStats]) -> float | None:
    """Mean over tasks of success / oracle success, ×100; tasks the oracle never solves or never ran are left out."""
    ratios = [s.success_pct / oracle[t].success_pct for t, s in stats.items()
              if t in oracle and oracle[t].success_pct > 0]
    return 100.0 * float(np.mean(ratios)) if ratios else None


def episodes_by(records: list[dict], key: str, unnamed: str = "") -> dict[str, int]:
    """Episodes per value of a record field: the arithmetic a learned model planned in (``precision``) or the
    processor (``cpu``). A campaign resumed on another machine can mix both, and the table says so rather than pool
    them silently. Records without the field count as ``unnamed``, or not at all when it is empty."""
    counts = Counter(r.get(key) or unnamed for r in records)
    counts.pop("", None)
    return dict(sorted(counts.items()))


def median_seconds(records: list[dict]) -> dict[str, dict[str, float | None]]:
    """Per task, the median episode and planning call in seconds (what a sitting costs, from the records' own
    clocks). ``planning_call`` is None for a model that does not plan."""
    by_task: dict[str, list[dict]] = defaultdict(list)
    for record in records:
        if "episode_seconds" in record:
            by_task[record["task"]].append(record)
    medians = {}
    for task, rows in by_task.items():
        calls = [r["planning_call_seconds"] for r in rows if r.get("planning_call_seconds")]
        medians[task] = {"episode": float(np.median([r["episode_seconds"] for r in rows])),
                         "planning_call": float(np.median(calls)) if calls else None}
    return medians
