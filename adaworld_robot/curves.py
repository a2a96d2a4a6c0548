"""``adaworld-robot adaptation-curve``: held-out prediction quality after 0, 100, 200, 400, 800 finetuning steps, one
line per pretrained world model (the paper's Fig. "PSNR curves": AdaWorld against the action-agnostic twin).

Each model is adapted once for the largest step count, checkpointed at every requested step (so the points share one
learning-rate schedule, as checkpoints of one run do), and each checkpoint rolls out open loop on the same held-out
demos; step 0 is the model before finetuning (AdaWorld: its MLP fitted on inferred latents; the twin: a fresh MLP).
The adaptation runs resume from their checkpoints, so a stopped curve continues where it was.
"""
from __future__ import annotations

import json
import math
import os
from dataclasses import asdict, dataclass, field, replace

import numpy as np
import torch

from adaworld_robot import checkpoints, loading
from adaworld_robot.evaluation import held_out_demos, per_step_scores, rollout_scores
from adaworld_robot.recipes import AdaptRun, adaptation_setup
from adaworld_robot.train import Trainer, TrainConfig


@dataclass
class CurveRun:
    data: tuple[str, ...] = field(default=(), metadata={"help": "robot dataset HDF5 files with actions (train "
                                                               "split to adapt, valid split to score)"})
    world_models: tuple[str, ...] = field(default=(), metadata={"help": "pretrained world-model checkpoints"})
    lam: str = field(default="", metadata={"help": "LAM checkpoint (for the latent-action world models)"})
    at_steps: tuple[int, ...] = field(default=(0, 100, 200, 400, 800), metadata={
        "help": "finetuning steps to score (one run to the largest, checkpointed at each)"})
    demos: int = field(default=64, metadata={"help": "held-out demos scored at each point"})
    context: int = field(default=2, metadata={"help": "real frames given as context"})
    horizon: int = field(default=10, metadata={"help": "frames predicted open loop"})
    out: str = field(default="runs/adaptation_curve", metadata={"help": "folder: one adaptation run per model, "
                                                                         "curve.json and curve.png"})


def curve_label(path: str) -> str:
    from adaworld_robot.evaluation import CONDITION_NAMES

    condition = checkpoints.read_config(path).get("action_condition")
    return f"{CONDITION_NAMES.get(condition, condition)} ({os.path.basename(os.path.normpath(path))})"


def adaptation_curve(run: CurveRun, train: TrainConfig) -> dict:
    if not run.world_models:
        raise ValueError("world_models: give at least one pretrained world-model checkpoint")
    if not run.at_steps or min(run.at_steps) < 0:
        raise ValueError(f"at_steps: give step counts >= 0, got {list(run.at_steps)}")
    scored = sorted(set(run.at_steps))
    positive = [s for s in scored if s > 0]
    frames, actions = held_out_demos(run.data, "", run.demos, run.context + run.horizon)
    actions = actions[:, run.context - 1:]
    real = frames[:, run.context:].float() / 255
    copy = frames[:, run.context - 1:run.context].float().div(255).expand_as(real).contiguous()
    copy_psnr = float(np.mean(per_step_scores(copy, real)["psnr_db"]))
    result = {"run": asdict(run), "demos": len(frames), "copy_last_frame_psnr_db": copy_psnr, "models": {}}
    for path in run.world_models:
        name = os.path.basename(os.path.normpath(path))
        adapt_run = AdaptRun(data=run.data, world_model=path, lam=run.lam, out=os.path.join(run.out, name))
        steps = max(positive, default=0)
        every = math.gcd(*positive) if positive else 1
        config = replace(train, steps=steps, checkpoint_every=every,
                         resume=bool(checkpoints.completed_steps(adapt_run.out)))
        model, sample, record = adaptation_setup(adapt_run, config)
        points = {}
        if 0 in scored:
            points["0"] = rollout_scores(model.eval(), frames, actions, run.context)
        if steps:
            model.train()
            Trainer(adapt_run.out, model, sample, config, record,
                    parameter_groups=model.parameter_groups(config.learning_rate, adapt_run.pretrained_lr_scale),
                    keep_steps=tuple(positive)).run()
            for step in positive:
                folder = os.path.join(adapt_run.out, f"step_{step:07d}")
                points[str(step)] = rollout_scores(loading.load(folder, expect="adapted_world_model"), frames,
                                                   actions, run.context)
        result["models"][curve_label(path)] = {
            step: {"mean_psnr_db": float(np.mean(p["psnr_db"])), "mean_ssim": float(np.mean(p["ssim"])),
                   "action_delta_psnr_db": p.get("delta_psnr_db")} for step, p in points.items()}
    os.makedirs(run.out, exist_ok=True)
    with open(os.path.join(run.out, "curve.json.tmp"), "w") as f:
        json.dump(result, f, indent=1)
    os.replace(os.path.join(run.out, "curve.json.tmp"), os.path.join(run.out, "curve.json"))
    plot_curve(result, os.path.join(run.out, "curve.png"))
    return result


def plot_curve(result: dict, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axis = plt.subplots(figsize=(5, 3.5), dpi=120)
    for name, points in result["models"].items():
        steps = sorted(points, key=int)
        axis.plot([int(s) for s in steps], [points[s]["mean_psnr_db"] for s in steps], marker="o", label=name)
    axis.axhline(result["copy_last_frame_psnr_db"], color="grey", linestyle="--", label="copy last frame")
    axis.set_xlabel("finetuning steps")
    axis.set_ylabel(f"mean PSNR over {result['run']['horizon']} steps (dB)")
    axis.set_title(f"adaptation on {result['demos']} held-out demos")
    axis.legend(fontsize=7)
    figure.tight_layout()
    figure.savefig(path + ".tmp.png")
    plt.close(figure)
    os.replace(path + ".tmp.png", path)


def format_curve(result: dict) -> str:
    steps = sorted({s for points in result["models"].values() for s in points}, key=int)
    lines = [f"mean PSNR dB over {result['run']['horizon']} open-loop steps on {result['demos']} held-out demos "
             f"(copy last frame {result['copy_last_frame_psnr_db']:.2f}); action ΔPSNR in brackets",
             f"{'steps':>6} " + " ".join(f"{name[:30]:>30}" for name in result["models"])]
    for step in steps:
        cells = []
        for points in result["models"].values():
            point = points.get(step)
            if point is None:
                cells.append(f"{'-':>30}")
                continue
            delta = point["action_delta_psnr_db"]
            text = f"{point['mean_psnr_db']:.2f}" + ("" if delta is None else f" ({delta:+.2f})")
            cells.append(f"{text:>30}")
        lines.append(f"{step:>6} " + " ".join(cells))
    return "\n".join(lines)
