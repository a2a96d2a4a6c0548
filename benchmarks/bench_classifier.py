"""What a RoboDesk success classifier costs on this machine, per architecture (``small``, VP²'s ``vp2``): the frames
it scores per second in a planning call's batches (the cost scores 200 samples × 10 frames per call, in chunks of
1,024), and the seconds of one training step at a given batch (VP²'s recipe: 320 frames), with the whole
training's time at VP²'s 3,020 steps.

    .venv/bin/python benchmarks/bench_classifier.py [--threads 2] [--train-batch 320] [--out results/classifier_speed]
"""
from __future__ import annotations

import argparse
import json
import time

import torch
from torch.nn import functional as F

from sim_envs.files import write_text_atomically
from vp2_eval.classifier import ARCHITECTURES, ClassifierConfig, build_classifier
from vp2_eval.results import cpu_model

PLANNING_FRAMES = 2000  # 200 samples × a 10-step horizon
VP2_TRAINING_STEPS = 3020  # 10 epochs × 302 steps


@torch.no_grad()
def scoring_rate(model, frames: int) -> float:
    batch = torch.rand(min(frames, 1024), 64, 64, 3)
    model(batch[:8])  # warm-up
    started, done = time.perf_counter(), 0
    while done < frames:
        model(batch[:min(1024, frames - done)])
        done += min(1024, frames - done)
    return frames / (time.perf_counter() - started)


def training_step_seconds(model, batch: int, iterations: int) -> float:
    optimiser = torch.optim.Adam(model.parameters(), 1e-3)
    frames, labels = torch.rand(batch, 64, 64, 3), (torch.rand(batch) > 0.5).float()
    for i in range(iterations + 1):
        if i == 1:
            started = time.perf_counter()
        loss = F.binary_cross_entropy_with_logits(model(frames), labels)
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
    return (time.perf_counter() - started) / iterations


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--threads", type=int, default=0, help="torch threads (0: torch's default)")
    parser.add_argument("--train-batch", type=int, default=320, help="frames per training step (VP²'s: 320)")
    parser.add_argument("--iterations", type=int, default=3, help="training steps timed")
    parser.add_argument("--out", default="", help="also write OUT.md and OUT.json")
    args = parser.parse_args()
    if args.train_batch < 1 or args.iterations < 1 or args.threads < 0:
        parser.error("--train-batch and --iterations must be at least 1, --threads at least 0")
    if args.threads:
        torch.set_num_threads(args.threads)
    rows = []
    for architecture in ARCHITECTURES:
        torch.manual_seed(0)
        model = build_classifier(ClassifierConfig(architecture=architecture))
        rate = scoring_rate(model.eval(), PLANNING_FRAMES)
        step = training_step_seconds(model.train(), args.train_batch, args.iterations)
        rows.append({"architecture": architecture, "weights": sum(p.numel() for p in model.parameters()),
                     "frames_per_second": rate, "planning_call_seconds": PLANNING_FRAMES / rate,
                     "training_step_seconds": step, "vp2_training_hours": step * VP2_TRAINING_STEPS / 3600})
        print(rows[-1], flush=True)
    command = (f"benchmarks/bench_classifier.py --threads {args.threads} --train-batch {args.train_batch} "
               f"--iterations {args.iterations}")
    lines = ["# RoboDesk success classifiers: what they cost", "",
             f"`{command}` on {cpu_model()}, {time.strftime('%Y-%m-%d')}, {torch.get_num_threads()} torch threads", "",
             f"| architecture | weights | frames scored / s | classifier's share of a planning call ({PLANNING_FRAMES} "
             f"frames, s) | training step at {args.train_batch} frames (s) | {VP2_TRAINING_STEPS} steps, VP²'s "
             "training (h) |", "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['architecture']} | {r['weights']:,} | {r['frames_per_second']:.0f} | "
                     f"{r['planning_call_seconds']:.1f} | {r['training_step_seconds']:.2f} | "
                     f"{r['vp2_training_hours']:.1f} |")
    print("\n".join(lines))
    if args.out:
        write_text_atomically(args.out + ".json", json.dumps(
            {"command": command, "cpu": cpu_model(), "date": time.strftime("%Y-%m-%d"),
             "torch_threads": torch.get_num_threads(), "rows": rows}, indent=1) + "\n")
        write_text_atomically(args.out + ".md", "\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
