"""``vp2-eval table``: success tables derived from results files alone, normalized by the simulator oracle
(statistics in ``vp2_eval.success_stats``), printed and written as table.md, table.csv, eval_info.json and
success.png.
"""
from __future__ import annotations

import csv
import io
import json
import os
from dataclasses import dataclass, field

import numpy as np

from vp2_eval.aggregate_interval import IntervalConfig, aggregate_interval, difference_interval, too_few_instances
from vp2_eval.results import ResultsError, check_unique_episodes, read_records
from vp2_eval.success_stats import (check_comparable, episodes_by, median_seconds, normalized_aggregate, short_task,
                                    task_stats)
from vp2_eval.suites import resolve_tasks


@dataclass(frozen=True)
class TableConfig:
    """Print success tables (per model and task, ± standard error over seeds) and the oracle-normalized aggregate."""

    results: tuple[str, ...] = field(default=(), metadata={"help": "results files (JSON lines) of vp2-eval run"})
    normalize_by: str = field(default="", metadata={"help": "the simulator oracle's results file"})
    out: str = field(default="", metadata={"help": "folder for table.md, table.csv, eval_info.json and "
                                                   "success.png (default: beside the first results file)"})
    instances: tuple[int, ...] = field(default=(), metadata={
        "help": "count only these instance indices of each task, in every file and the oracle's (default: all): "
                "runs over different instances are compared, and normalized, on the ones they share"})
    leave_out: tuple[str, ...] = field(default=(), metadata={
        "help": "leave these tasks (ids, or suite names) out of every file and the aggregate: a figure without a task "
                "whose oracle rate is too small to divide by"})
    by_instance: bool = field(default=False, metadata={
        "help": "also write by_instance.md: episodes solved per instance and task, and every two results files "
                "(the --normalize-by oracle's too) paired episode by episode (solved by only one of them, McNemar's "
                "exact test) and task instance by task instance (which solved more of its seeds, a sign test)"})
    allow_partial: bool = field(default=False, metadata={
        "help": "count a results file whose last line is cut short (a killed writer, a copy in progress) without "
                "that line, and name it under the table (default: refuse such a file)"})
    resamples: int = field(default=2000, metadata={
        "help": "bootstrap resamples of each task's instances for the normalized aggregate's 95%% interval "
                "(0: no interval)"})


def chosen_records(path: str, instances: tuple[int, ...], left_out: frozenset[str] = frozenset(),
                   allow_partial: bool = False, skipped: list[str] | None = None) -> list[dict]:
    """A results file's records, only those of ``instances`` when given, none of the ``left_out`` tasks (a cut-short
    last line: see ``read_records``)."""
    lines: list[int] = []
    records = read_records(path, allow_partial, skipped, lines)
    check_unique_episodes(path, records, lines)
    records = [r for r in records if r["task"] not in left_out]
    if instances:
        wanted = set(instances)
        records = [r for r in records if int(r["instance"]) in wanted]
    if not records:
        raise ResultsError(f"{path}: no episode records" + (f" of instances {list(instances)}" if instances else "")
                           + (" besides the tasks left out" if left_out else ""))
    return records


Loaded = tuple[dict[str, list[dict]], list[dict] | None, list[str]]


def load_runs(config: TableConfig) -> Loaded:
    """Each results file's chosen records under its model's name (the file's name when two files share a model or
    one file mixes models), the oracle's records when normalizing, and the cut-short lines left out."""
    if not config.results:
        raise ValueError("results: give at least one results file")
    if config.resamples < 0:
        raise ValueError(f"resamples: must be >= 0 (0: no interval), got {config.resamples}")
    if any(i < 0 for i in config.instances):
        raise ValueError(f"instances: indices must be >= 0, got {list(config.instances)}")
    try:
        left_out = frozenset(resolve_tasks(config.leave_out))
    except ValueError as error:
        raise ValueError(f"leave-out: {error}") from None
    runs: dict[str, list[dict]] = {}
    paths: dict[str, str] = {}
    skipped: list[str] = []
    for path in config.results:
        if not os.path.exists(path):
            raise ValueError(f"results file {path!r} does not exist")
        records = chosen_records(path, config.instances, left_out, config.allow_partial, skipped)
        models = {r["model"] for r in records}
        stem = os.path.splitext(os.path.basename(path))[0]
        name = models.pop() if len(models) == 1 else stem
        if name in runs:  # two files of one model: both go by their file names
            earlier = os.path.splitext(os.path.basename(paths[name]))[0]
            runs = {earlier if key == name else key: value for key, value in runs.items()}  # in place, in order
            paths = {earlier if key == name else key: value for key, value in paths.items()}
            name = stem
        if name in runs:
            raise ValueError(f"results: {paths[name]} and {path} would both be named {name!r} in the table; "
                             "rename one of the files")
        runs[name], paths[name] = records, path
    if not config.normalize_by:
        return runs, None, skipped
    if not os.path.exists(config.normalize_by):
        raise ValueError(f"normalize-by file {config.normalize_by!r} does not exist")
    oracle = chosen_records(config.normalize_by, config.instances, left_out, config.allow_partial, skipped)
    return runs, oracle, skipped


def build_table(config: TableConfig, loaded: Loaded | None = None) -> dict:
    """The table of ``config``'s files, or of the records ``load_runs`` already read from them."""
    records_of, oracle_records, skipped = loaded or load_runs(config)
    runs = {name: task_stats(records) for name, records in records_of.items()}
    # what the records say besides success: the arithmetic and processors they ran on, and their clocks
    about = {name: {"precision_episodes": episodes_by(records, "precision"),
                    "cpu_episodes": episodes_by(records, "cpu", unnamed="unnamed"),
                    "median_seconds": median_seconds(records)} for name, records in records_of.items()}
    oracle = None
    if oracle_records is not None:
        oracle = task_stats(oracle_records)
        for name, stats in runs.items():
            check_comparable(name, stats, oracle)
    tasks = list(dict.fromkeys(t for stats in runs.values() for t in stats))
    table = {"tasks": tasks, "models": {}, "normalized_by": config.normalize_by or None,
             "interval_resamples": config.resamples if oracle else 0,
             "instances": list(config.instances) or "all", "left_out": resolve_tasks(config.leave_out),
             # the aggregate divides by the oracle's rate: tasks it never solves or never ran cannot count, and the
             # table says so
             "not_normalized": [t for t in tasks if t in oracle and oracle[t].success_pct == 0] if oracle else [],
             "no_oracle": [t for t in tasks if t not in oracle] if oracle else []}
    if skipped:
        table["skipped_lines"] = list(dict.fromkeys(skipped))
    for name, stats in runs.items():
        table["models"][name] = {
            "tasks": {t: {k: v for k, v in vars(s).items() if k != "instance_hashes"} | {"instances": list(s.instances)}
                      for t, s in stats.items()},
            "mean_success_pct": float(np.mean([s.success_pct for s in stats.values()])),
            "normalized_aggregate": normalized_aggregate(stats, oracle) if oracle else None,
            "normalized_aggregate_interval": aggregate_interval(
                records_of[name], oracle_records, IntervalConfig(resamples=config.resamples))
            if oracle and config.resamples else None,
        } | about[name]
    # the first two files besides the oracle's own: the pair a table is usually built to compare
    names = [name for name, path in zip(runs, config.results)
             if os.path.abspath(path) != os.path.abspath(config.normalize_by)]
    if oracle and config.resamples and len(names) > 1:
        first, second = (table["models"][n] for n in names[:2])
        difference = (None if first["normalized_aggregate"] is None or second["normalized_aggregate"] is None
                      else first["normalized_aggregate"] - second["normalized_aggregate"])
        interval = difference_interval(records_of[names[0]], records_of[names[1]], oracle_records,
                                       IntervalConfig(resamples=config.resamples))
        because = ("a task ran one instance" if too_few_instances(records_of[names[0]])
                   else "they ran different instances")
        table["aggregate_difference"] = {"models": names[:2], "difference": difference, "interval": interval,
                                         "no_interval_because": None if interval else because}
    return table


def markdown(table: dict) -> str:
    tasks = table["tasks"]
    header = ["model", *map(short_task, tasks), "mean success %"]
    intervals = bool(table["interval_resamples"])
    if table["normalized_by"]:
        header.append("aggregate (normalized)")
    if intervals:
        header.append("95% interval")
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for name, model in table["models"].items():
        cells = [name]
        for task in tasks:
            s = model["tasks"].get(task)
            cells.append(f"{s['success_pct']:.2f} ± {s['stderr_pct']:.2f}" if s else "-")
        cells.append(f"{model['mean_success_pct']:.2f}")
        if table["normalized_by"]:
            value = model["normalized_aggregate"]
            cells.append("-" if value is None else f"{value:.2f}")
        if intervals:
            cells.append(interval_text(model["normalized_aggregate_interval"]))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join([*lines, "", *table_notes(table), *timing_lines(table)])


def interval_text(interval: list[float] | tuple[float, float] | None) -> str:
    return "-" if interval is None else f"{interval[0]:.2f} to {interval[1]:.2f}"


def timing_lines(table: dict) -> list[str]:
    """A second table, when the records carry their clocks: median seconds per episode / per planning call."""
    models = {name: m["median_seconds"] for name, m in table["models"].items() if m["median_seconds"]}
    if not models:
        return []
    tasks = table["tasks"]
    lines = ["", "median seconds per episode / per planning call:", "",
             "| model | " + " | ".join(map(short_task, tasks)) + " |", "|" + "---|" * (len(tasks) + 1)]
    for name, per_task in models.items():
        cells = []
        for task in tasks:
            t = per_task.get(task)
            cells.append("-" if t is None else f"{t['episode']:.1f} / "
                         + ("-" if t["planning_call"] is None else f"{t['planning_call']:.1f}"))
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    pooled = counts_line("clocks pooled over processors", {name: table["models"][name] for name in models},
                         "cpu_episodes")
    return lines + (["", pooled] if pooled else [])


def counts_line(label: str, models: dict[str, dict], key: str) -> str:
    """``label (episodes): model a 3, b 1; ...`` over the models whose records give ``key`` more than one value."""
    mixed = {name: m[key] for name, m in models.items() if len(m[key]) > 1}
    return f"{label} (episodes): " + "; ".join(
        f"{name} " + ", ".join(f"{value} {n}" for value, n in counts.items()) for name, counts in mixed.items()
    ) if mixed else ""


def table_notes(table: dict) -> list[str]:
    """The lines under a table: what its cells mean, and what the aggregate leaves out or pools."""
    lines = []
    episodes = {name: sum(s["episodes"] for s in m["tasks"].values()) for name, m in table["models"].items()}
    lines.append("success % per task: over all episodes, ± standard error of the seeds' rates; episodes: "
                 + ", ".join(f"{name} {n}" for name, n in episodes.items())
                 + ("" if table["instances"] == "all" else f"; instances {table['instances']} only")
                 + (f"; left out: {', '.join(map(short_task, table['left_out']))}" if table["left_out"] else ""))
    if table["interval_resamples"]:
        lines.append(f"95% interval of the aggregate: {table['interval_resamples']} bootstrap resamples of each "
                     "task's instances, the model's and the oracle's episodes of a drawn instance together (none "
                     "where a task ran one instance: nothing to resample)")
        if (paired := table.get("aggregate_difference")) and paired["difference"] is not None:
            a, b = paired["models"]
            lines.append(f"aggregate of {a} minus {b}: {paired['difference']:.2f}, 95% interval "
                         + (interval_text(paired["interval"]) + " (the same resamples)" if paired["interval"]
                            else f"- ({paired['no_interval_because']})"))
    if mixed := counts_line("planned in mixed arithmetic", table["models"], "precision_episodes"):
        lines.append(mixed)
    if table["not_normalized"]:
        lines.append("normalized aggregate over the tasks the oracle solves; left out (oracle 0 %): "
                     + ", ".join(map(short_task, table["not_normalized"])))
    if table["no_oracle"]:
        lines.append("left out of the normalized aggregate (no oracle results): "
                     + ", ".join(map(short_task, table["no_oracle"])))
    if table.get("skipped_lines"):
        lines.append("left out, cut short (--allow-partial): " + ", ".join(table["skipped_lines"]))
    return lines


def csv_text(table: dict) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    writer.writerow(["model", "task", "success_pct", "stderr_pct", "episodes", "seeds", "normalized_aggregate",
                     "aggregate_interval_low", "aggregate_interval_high", "median_episode_seconds",
                     "median_planning_call_seconds"])
    for name, model in table["models"].items():
        interval = model["normalized_aggregate_interval"]
        for task, s in model["tasks"].items():
            t = model["median_seconds"].get(task, {})
            writer.writerow([name, task, f"{s['success_pct']:.4f}", f"{s['stderr_pct']:.4f}", s["episodes"],
                             s["seeds"], "" if model["normalized_aggregate"] is None
                             else f"{model['normalized_aggregate']:.4f}",
                             *(("", "") if interval is None else (f"{interval[0]:.4f}", f"{interval[1]:.4f}")),
                             *("" if t.get(k) is None else f"{t[k]:.3f}" for k in ("episode", "planning_call"))])
    return buffer.getvalue()


def bar_chart(table: dict, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sim_envs.files import write_atomically

    tasks, models = table["tasks"], list(table["models"])
    width = 0.8 / max(1, len(models))
    figure, axis = plt.subplots(figsize=(1.6 + 1.3 * len(tasks), 3.6))
    for m, name in enumerate(models):
        rows = [table["models"][name]["tasks"].get(t) for t in tasks]
        x = np.arange(len(tasks)) + (m - (len(models) - 1) / 2) * width
        axis.bar(x, [r["success_pct"] if r else 0 for r in rows], width,
                 yerr=[r["stderr_pct"] if r else 0 for r in rows], label=name, capsize=2)
    axis.set_xticks(np.arange(len(tasks)), [short_task(t) for t in tasks], rotation=20, ha="right", fontsize=8)
    axis.set_ylabel("success %")
    axis.set_ylim(0, 100)
    axis.legend(fontsize=8)
    figure.tight_layout()
    write_atomically(path, lambda tmp: figure.savefig(tmp, format="png", dpi=120))
    plt.close(figure)


def write_table(config: TableConfig) -> tuple[str, list[str]]:
    """The Markdown table (also printed by the CLI, the per-instance table after it when asked) and the files
    written beside it."""
    from sim_envs.files import write_text_atomically

    from vp2_eval.by_instance import by_instance_markdown

    loaded = load_runs(config)
    table = build_table(config, loaded)
    folder = config.out or os.path.dirname(os.path.abspath(config.results[0]))
    os.makedirs(folder, exist_ok=True)
    text = markdown(table)
    paths = [os.path.join(folder, name) for name in ("table.md", "table.csv", "eval_info.json", "success.png")]

    write_text_atomically(paths[0], text + "\n")
    write_text_atomically(paths[1], csv_text(table))
    write_text_atomically(paths[2], json.dumps(table, indent=1) + "\n")
    bar_chart(table, paths[3])
    if config.by_instance:
        runs, oracle, _ = loaded
        if os.path.abspath(config.normalize_by) in map(os.path.abspath, config.results):
            oracle = None  # already a column of its own
        per_instance = by_instance_markdown(runs, table["tasks"], oracle)
        paths.append(os.path.join(folder, "by_instance.md"))
        write_text_atomically(paths[-1], per_instance + "\n")
        text += "\n\n" + per_instance
    return text, paths
