"""One change to the oracle (or any model's run), measured on the same episodes of one task: pairs each (instance,
seed) of a variant's records with the baseline's and counts the episodes each solves (both, only one, neither).
Instances are matched by index, so a variant on another task set (new goal images of the same states) pairs with the
baseline on the old one. Writes OUT.json and OUT.md.

    .venv/bin/python benchmarks/oracle_ablation.py --baseline results/push_v2_taskset5/oracle.jsonl \\
        --variant "the fork's textures=results/push_v2/ablation_textures.jsonl" \\
        --variant "VP²'s replayed start=results/push_v2/oracle.jsonl,results/push_v2/ablation_textures.jsonl" \\
        --out results/push_v2/ablation

A variant given as LABEL=RECORDS,BASELINE is paired with its own baseline.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import sys

from sim_envs.files import write_text_atomically
from vp2_eval.results import read_records


def outcomes(records: list[dict], task: str) -> dict[tuple[int, int], dict]:
    return {(int(r["instance"]), int(r["seed"])): r for r in records if r["task"] == task}


def compare(baseline: dict, variant: dict) -> dict:
    pairs = sorted(set(baseline) & set(variant))
    rows = [{"instance": i, "seed": s, "baseline": bool(baseline[i, s]["success"]),
             "variant": bool(variant[i, s]["success"]), "baseline_steps": baseline[i, s].get("steps_played"),
             "variant_steps": variant[i, s].get("steps_played")} for i, s in pairs]
    count = lambda b, v: sum(r["baseline"] == b and r["variant"] == v for r in rows)  # noqa: E731
    return {"episodes": len(rows), "both": count(True, True), "only_baseline": count(True, False),
            "only_variant": count(False, True), "neither": count(False, False), "rows": rows}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--baseline", required=True, help="the oracle records without the change")
    parser.add_argument("--variant", action="append", required=True, metavar="LABEL=RECORDS[,BASELINE]",
                        help="a change's label and its records, optionally with its own baseline (repeat)")
    parser.add_argument("--task", default="", help="the task whose episodes are paired (needed where the files hold "
                                                   "several)")
    parser.add_argument("--out", required=True)
    args = parser.parse_args()
    variants = []
    for spec in args.variant:
        label, sep, paths = spec.partition("=")
        path, _, baseline = paths.partition(",")
        if not sep or not label or not path:
            raise SystemExit(f"variant: expected LABEL=RECORDS[,BASELINE], got {spec!r}")
        for name in (path, baseline or args.baseline):
            if not os.path.exists(name):
                raise SystemExit(f"variant {label!r}: no such records file {name}")
        variants.append((label, path, baseline or args.baseline))
    paths = {args.baseline, *(path for _, path, _ in variants), *(baseline for _, _, baseline in variants)}
    records = {path: read_records(path) for path in paths}  # each file read once
    tasks = sorted({r["task"] for rows in records.values() for r in rows})
    if args.task not in tasks if args.task else len(tasks) != 1:
        raise SystemExit(f"task: pairs are made within one task; valid choices: {', '.join(tasks) or 'none'}")
    task = args.task or tasks[0]
    results = {label: {"records": path, "baseline": baseline,
                       **compare(outcomes(records[baseline], task), outcomes(records[path], task))}
               for label, path, baseline in variants}
    # to rerun as the records grow (the labels double-quoted, as a shell takes them)
    command = " ".join(a if re.fullmatch(r"[\w./,=-]+", a) else f'"{a}"' for a in
                       ["benchmarks/oracle_ablation.py", *sys.argv[1:]])
    lines = [f"# {task}: one change at a time, on the same episodes", "", f"`{command}`", "",
             "| change | with it | without it | episodes | solved by both | only without it | only with it | "
             "by neither |", "|---|---|---|---|---|---|---|---|"]
    for label, result in results.items():
        lines.append(f"| {label} | `{result['records']}` | `{result['baseline']}` | {result['episodes']} | "
                     f"{result['both']} | {result['only_baseline']} | {result['only_variant']} | {result['neither']} |")
    for label, result in results.items():
        lines += ["", f"## {label}", "", "| instance | seed | without: solved (steps) | with: solved (steps) |",
                  "|---|---|---|---|"]
        lines += [f"| {r['instance']} | {r['seed']} | {r['baseline']} ({r['baseline_steps']}) | "
                  f"{r['variant']} ({r['variant_steps']}) |" for r in result["rows"]]
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    record = {"command": command, "task": task, "variants": results}
    write_text_atomically(args.out + ".json", json.dumps(record, indent=1) + "\n")
    write_text_atomically(args.out + ".md", "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
