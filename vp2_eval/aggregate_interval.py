"""A bootstrap interval for the oracle-normalized aggregate: how much its value owes to which instances were drawn.

The table's ± over seeds says nothing about the aggregate, and the aggregate is a ratio of small counts: one episode
on a task the oracle rarely solves can move it by a sixth. Resampling each task's instances (the unit a task set
draws) with replacement, the model's and the oracle's episodes of a drawn instance together, and recomputing the
aggregate by the table's own rule shows that spread: a draw in which the oracle solves none of a task's drawn
instances leaves that task out of that draw's mean, as the table leaves out a task the oracle never solves.
"""
from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class IntervalConfig:
    resamples: int = 2000
    level: float = 0.95
    seed: int = 0  # fixed, so a table rebuilt from the same files prints the same interval


def solved_and_run(records: list[dict]) -> dict[str, dict[int, tuple[int, int]]]:
    """Per task, per instance index: (episodes solved, episodes run)."""
    counts: dict[str, dict[int, list[int]]] = defaultdict(lambda: defaultdict(lambda: [0, 0]))
    for record in records:
        cell = counts[record["task"]][int(record["instance"])]
        cell[0] += bool(record["success"])
        cell[1] += 1
    return {task: {i: (s, n) for i, (s, n) in per.items()} for task, per in counts.items()}


def too_few_instances(records: list[dict]) -> bool:
    return any(len(per) < 2 for per in solved_and_run(records).values())


def aggregate_draws(model_records: list[dict], oracle_records: list[dict], config: IntervalConfig) -> np.ndarray:
    """The normalized aggregate (×100) in each resample, NaN where no task counts (for every task the oracle solves
    none of its drawn instances); tasks the oracle never ran are left out, as in the table. Every model is drawn
    with the same seed, so two models' n-th draws pick the same instances and their difference is a paired one."""
    model, oracle = solved_and_run(model_records), solved_and_run(oracle_records)
    generator = np.random.default_rng(config.seed)
    ratio_sum = np.zeros(config.resamples)
    tasks_counted = np.zeros(config.resamples)
    for task in sorted(model):
        if task not in oracle:
            continue
        instances = sorted(model[task])  # the same as the oracle's: the table refuses to normalize otherwise
        m = np.array([model[task][i] for i in instances], dtype=float)  # (instances, 2): solved, run
        o = np.array([oracle[task][i] for i in instances], dtype=float)
        drawn = generator.integers(0, len(instances), size=(config.resamples, len(instances)))
        model_rate = m[drawn, 0].sum(1) / m[drawn, 1].sum(1)
        oracle_rate = o[drawn, 0].sum(1) / o[drawn, 1].sum(1)
        counted = oracle_rate > 0
        ratio_sum[counted] += model_rate[counted] / oracle_rate[counted]
        tasks_counted += counted
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(tasks_counted > 0, 100.0 * ratio_sum / tasks_counted, np.nan)


def central_interval(draws: np.ndarray, level: float) -> tuple[float, float] | None:
    draws = draws[~np.isnan(draws)]
    if draws.size == 0:
        return None
    tail = 100.0 * (1.0 - level) / 2.0
    low, high = np.percentile(draws, [tail, 100.0 - tail])
    return float(low), float(high)


def aggregate_interval(model_records: list[dict], oracle_records: list[dict],
                       config: IntervalConfig = IntervalConfig()) -> tuple[float, float] | None:
    """The central ``level`` percentile interval of the bootstrap aggregate; None when no draw counts a task, or when
    a task ran a single instance: every draw would repeat it, and the interval would claim a certainty it has not."""
    if too_few_instances(model_records):
        return None
    return central_interval(aggregate_draws(model_records, oracle_records, config), config.level)


def difference_interval(a_records: list[dict], b_records: list[dict], oracle_records: list[dict],
                        config: IntervalConfig = IntervalConfig()) -> tuple[float, float] | None:
    """The interval of model a's aggregate minus model b's, over the same resamples: the two share the draws'
    luck (an instance every model finds easy lifts both), so this is narrower than the two intervals side by side
    suggest. Both must have run the same instances of the same tasks, or their draws would not line up."""
    def instances(records: list[dict]) -> dict[str, set[int]]:
        return {task: set(per) for task, per in solved_and_run(records).items()}

    if instances(a_records) != instances(b_records) or too_few_instances(a_records):
        return None
    return central_interval(aggregate_draws(a_records, oracle_records, config)
                            - aggregate_draws(b_records, oracle_records, config), config.level)
