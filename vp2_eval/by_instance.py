"""``vp2-eval table --by-instance``: episodes solved per instance and task, and every two models paired, episode by
episode and instance by instance.

A campaign runs an instance at a time; one row per instance shows whether a model's successes come from one lucky
instance or from many. Two models that planned the same episodes (task, instance, seed) are compared fairly on the
episodes exactly one of them solved (McNemar's exact test), which rates ± standard error over seeds cannot do. An
instance's seeds share its start and goal, so they are not independent trials: the same coin test over task
instances (which model solved more of their seeds, a sign test) says whether one easy instance carries the difference.
"""
from __future__ import annotations

import itertools
import math
from collections import Counter

from vp2_eval.results import episode_key
from vp2_eval.success_stats import short_task


def task_label(task: str) -> str:
    """``vp2/RoboDesk-PushBlue-v1`` -> ``PushBlue``: the family prefix repeats in every cell of a row."""
    return short_task(task).split("-", 1)[-1]


def solved_cell(records: list[dict], tasks: list[str]) -> str:
    """``7/24 (PushBlue 3, PushGreen 4)``: solved of run, and the solved ones by task in the table's task order."""
    if not records:
        return "-"
    solved = Counter(r["task"] for r in records if r["success"])
    by_task = ", ".join(f"{task_label(t)} {solved[t]}" for t in tasks if solved[t])
    return f"{sum(solved.values())}/{len(records)}" + (f" ({by_task})" if by_task else "")


def paired_outcomes(a: list[dict], b: list[dict]) -> list[tuple[dict, bool, bool]]:
    """(a's record, a solved it, b solved it) for each episode both ran, matched by task, instance and seed."""
    b_success = {episode_key(r): bool(r["success"]) for r in b}
    return [(r, bool(r["success"]), b_success[episode_key(r)]) for r in a if episode_key(r) in b_success]


def paired_counts(a: list[dict], b: list[dict]) -> tuple[int, int, int]:
    """(solved only by a, solved only by b, episodes both ran)."""
    shared = paired_outcomes(a, b)
    return sum(x and not y for _, x, y in shared), sum(y and not x for _, x, y in shared), len(shared)


def instances_ahead(a: list[dict], b: list[dict]) -> tuple[int, int]:
    """(task instances where a solved more of the seeds both ran, those where b did); ties are left out."""
    margin = Counter()
    for r, x, y in paired_outcomes(a, b):
        margin[r["task"], int(r["instance"])] += x - y
    return sum(m > 0 for m in margin.values()), sum(m < 0 for m in margin.values())


def mcnemar_exact_p(only_a: int, only_b: int) -> float:
    """Two-sided exact McNemar test: under 'neither is better' each discordant episode is a fair coin."""
    n = only_a + only_b
    if n == 0:
        return 1.0
    tail = sum(math.comb(n, k) for k in range(min(only_a, only_b) + 1))
    return min(1.0, 2 * tail / 2 ** n)


def shown_p(p: float) -> str:
    return f"{p:.4f}" if p >= 1e-4 else "< 0.0001"


def by_instance_markdown(runs: dict[str, list[dict]], tasks: list[str], oracle: list[dict] | None = None) -> str:
    """One row per instance: each run's solved episodes by task; with two or more runs, the episodes only the first
    or only the second solved; the oracle's last. A last row sums the instances; a table under it pairs every two
    columns, the oracle's among them."""
    columns = dict(runs) | ({"oracle": oracle} if oracle is not None else {})
    names = list(runs)
    pair = names[:2] if len(names) >= 2 else []
    instances = sorted({int(r["instance"]) for records in columns.values() for r in records})
    header = ["instance", *names] + ([f"only {pair[0]} / only {pair[1]}"] if pair else []) \
        + (["oracle"] if oracle is not None else [])
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]

    def row(label: str, chosen: dict[str, list[dict]]) -> str:
        cells = [label] + [solved_cell(chosen[n], tasks) for n in names]
        if pair:
            only_a, only_b, _ = paired_counts(chosen[pair[0]], chosen[pair[1]])
            cells.append(f"{only_a} / {only_b}")
        if oracle is not None:
            cells.append(solved_cell(chosen["oracle"], tasks))
        return "| " + " | ".join(cells) + " |"

    for instance in instances:
        lines.append(row(str(instance), {n: [r for r in rs if int(r["instance"]) == instance]
                                         for n, rs in columns.items()}))
    lines.append(row("all", columns))
    lines += ["", "solved/episodes run per instance, and the solved ones by task"]
    if len(columns) >= 2:
        lines += ["", pairs_markdown(columns)]
    return "\n".join(lines)


# under the pairs table: why a model can solve episodes the simulator oracle does not (a reader asks)
PAIRS_CAPTION = ("solved by only one: the episodes (task, instance, seed) exactly one of the pair solved; every planner "
                 "here samples, the simulator oracle too (MPPI over sampled simulator rollouts), so a weaker one can "
                 "solve an episode a stronger one's samples missed")


def pairs_markdown(runs: dict[str, list[dict]]) -> str:
    """Every two runs paired: the episodes only one solved (McNemar's exact test) and the task instances where one
    solved more of the seeds both ran (the same fair coin, tossed once per task instance: a sign test)."""
    header = ["pair", "episodes both ran", "solved by only one", "McNemar's exact p", "task instances ahead",
              "sign test p"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for first, second in itertools.combinations(runs, 2):
        only_a, only_b, shared = paired_counts(runs[first], runs[second])
        ahead_a, ahead_b = instances_ahead(runs[first], runs[second])
        by_episode, by_instance = mcnemar_exact_p(only_a, only_b), mcnemar_exact_p(ahead_a, ahead_b)
        lines.append(f"| {first} / {second} | {shared} | {only_a} / {only_b} | {shown_p(by_episode)} "
                     f"| {ahead_a} / {ahead_b} | {shown_p(by_instance)} |")
    return "\n".join(lines + ["", PAIRS_CAPTION])
