"""The docs' world-model tables, printed from the records ``adaworld-robot evaluate`` and ``adaptation-curve`` wrote
(``vp2-eval publish`` puts them in docs/models.md):

    # held-out open-loop rollouts: PSNR dB / SSIM at steps 1, 5, 10 and their mean, and the action ΔPSNR, per model;
    # each --data names a data set and its records (a model is taken from the first record that has it)
    .venv/bin/python benchmarks/rollout_tables.py rollouts --data "robosuite push" results/rollouts_push.json \
        results/rollouts_push_discrete.json --data "RoboDesk (noise 0.1)" results/rollouts_robodesk.json
    # an adaptation curve: mean PSNR dB (action ΔPSNR) per finetuning step
    .venv/bin/python benchmarks/rollout_tables.py curve results/adaptation_curve_push.json
"""
from __future__ import annotations

import argparse
import json

import numpy as np

# (record name prefix, the row's label), in the rows' order: the baseline first, AdaWorld last
MODELS = (("copy last frame", "copy last frame"), ("action-agnostic", "action-agnostic twin"),
          ("optical-flow", "optical-flow condition"), ("adaworld-discrete", "discrete condition (8-code VQ LAM)"),
          ("adaworld", "**AdaWorld**"))
STEPS = (1, 5, 10)


def model_entry(records: list[dict], prefix: str) -> dict | None:
    """The first record's entry for the model: ``<prefix> (<data>)``, not its LAM-latent variant."""
    for record in records:
        if prefix == "copy last frame":
            return record["copy_last_frame"]
        for name, entry in record["models"].items():
            if name.split(" (")[0] == prefix and "on LAM latents" not in name:
                return entry
    return None


def rollout_rows(label: str, records: list[dict]) -> list[str]:
    rows = []
    for prefix, shown in MODELS:
        entry = model_entry(records, prefix)
        if entry is None:
            continue
        cells = [f"{entry['psnr_db'][s - 1]:.2f} / {entry['ssim'][s - 1]:.3f}" for s in STEPS]
        mean = f"{np.mean(entry['psnr_db']):.2f} / {np.mean(entry['ssim']):.3f}"
        cells.append(f"**{mean}**" if shown.startswith("**") else mean)
        delta = entry.get("delta_psnr_db")
        cells.append("-" if delta is None else f"{delta:.2f} dB")
        rows.append(f"| {label} | {shown} | " + " | ".join(cells) + " |")
    return rows


def rollouts_table(data: list[list[str]]) -> str:
    lines = ["| data | model | step 1 | step 5 | step 10 | mean | action ΔPSNR |", "|---|---|---|---|---|---|---|"]
    for label, *paths in data:
        records = []
        for path in paths:
            with open(path) as f:
                records.append(json.load(f))
        lines += rollout_rows(label, records)
    return "\n".join(lines)


def curve_table(path: str) -> str:
    with open(path) as f:
        record = json.load(f)
    steps = record["run"]["at_steps"]
    lines = ["| finetuning steps | " + " | ".join(str(s) for s in steps) + " |", "|---" * (len(steps) + 1) + "|"]
    for name, by_step in record["models"].items():
        shown = "AdaWorld" if name.startswith("adaworld") else "action-agnostic twin"
        cells = [f"{by_step[str(s)]['mean_psnr_db']:.2f} ({by_step[str(s)]['action_delta_psnr_db']:+.2f})"
                 for s in steps]
        lines.append(f"| {shown} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest="command", required=True)
    rollouts = commands.add_parser("rollouts", help="held-out rollout PSNR / SSIM per model")
    rollouts.add_argument("--data", nargs="+", action="append", required=True, metavar=("LABEL", "RECORD"),
                          help="a data set's label and its rollout records")
    curve = commands.add_parser("curve", help="an adaptation curve")
    curve.add_argument("record")
    args = parser.parse_args()
    if args.command == "rollouts":
        bad = [d[0] for d in args.data if len(d) < 2]
        if bad:
            parser.error(f"--data {bad[0]!r}: give the label, then at least one record")
        print(rollouts_table(args.data))
    else:
        print(curve_table(args.record))


if __name__ == "__main__":
    main()
