"""``adaworld-robot evaluate``: how well checkpoints predict held-out video.

Adapted world models: open-loop rollouts from ``context`` real frames over the demo's own raw actions, PSNR and SSIM
per predicted step, beside the copy-last-frame baseline (predicting that nothing moves), and their action
controllability: the same rollout driven by another demo's actions, and ΔPSNR = PSNR with the demo's own actions minus
with the other's (what a planner needs: a model that ignores its actions scores 0 however sharp its frames).
Pretrained world models: the action-agnostic twin on its zero condition; latent-action (``--lam``) and flow ones on the
conditions read from the demos themselves, the most an adapter could give them; with ``--lam``, adapted latent-action
models are also rolled out on those latents in place of their MLP's (how much a better adapter could add).
LAM checkpoints: ΔPSNR controllability (decoder PSNR with each pair's own latent action minus with another pair's).
"""
from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass, field

import numpy as np
import torch

from adaworld_robot import checkpoints, loading
from adaworld_robot.data import DataError, load_trajectories
from adaworld_robot.metrics import psnr, ssim
from adaworld_robot.recipes import LATENT_CONDITIONS


@dataclass
class EvaluateRun:
    checkpoints: tuple[str, ...] = field(default=(), metadata={
        "help": "adapted world-model and/or LAM checkpoints (run folders or step folders)"})
    data: tuple[str, ...] = field(default=(), metadata={"help": "dataset HDF5 files; their validation split is used"})
    env_id: str = field(default="", metadata={"help": "only demos of this env (default: all in the files)"})
    demos: int = field(default=64, metadata={"help": "held-out demos to evaluate on"})
    context: int = field(default=2, metadata={"help": "real frames given as context"})
    horizon: int = field(default=10, metadata={"help": "frames predicted open loop"})
    sampling_steps: int = field(default=0, metadata={"help": "denoising steps (0: the model's default)"})
    seed: int = field(default=0, metadata={"help": "seed of the sampler's noise"})
    lam: str = field(default="", metadata={"help": "LAM checkpoint: pretrained latent-action world models roll out "
                                                  "on the latent actions it reads from the demos (adapted ones "
                                                  "too, beside their MLP's)"})
    threads: int = field(default=0, metadata={"help": "torch CPU threads (0: torch's default, all cores)"})
    out: str = field(default="", metadata={"help": "write the results as JSON here too"})


CONDITION_NAMES = {"latent": "adaworld", "discrete": "adaworld-discrete", "flow": "optical-flow",
                   "zeros": "action-agnostic"}


def label(path: str) -> str:
    config = checkpoints.read_config(path)
    where = os.path.normpath(path)
    name = os.path.join(os.path.basename(os.path.dirname(where)), os.path.basename(where)) \
        if os.path.basename(where).startswith("step_") else os.path.basename(where)
    if config.get("kind") in ("adapted_world_model", "world_model"):
        return f"{CONDITION_NAMES.get(config.get('action_condition'), 'action-agnostic')} ({name})"
    return f"{config.get('kind')} ({name})"


def per_step_scores(predicted: torch.Tensor, real: torch.Tensor) -> dict[str, list[float]]:
    """predicted, real: (D, N, H, W, 3) in [0, 1] -> mean PSNR and SSIM over demos per step, and each demo's mean
    over the steps (for paired comparisons between models on the same demos)."""
    d, n = real.shape[:2]
    flat_p, flat_r = predicted.reshape(d * n, *real.shape[2:]), real.reshape(d * n, *real.shape[2:])
    psnr_db, ssim_value = psnr(flat_p, flat_r).reshape(d, n), ssim(flat_p, flat_r).reshape(d, n)
    return {"psnr_db": psnr_db.mean(0).tolist(), "ssim": ssim_value.mean(0).tolist(),
            "per_demo": {"psnr_db": psnr_db.mean(1).tolist(), "ssim": ssim_value.mean(1).tolist()}}


def paired_difference(scores: dict, baseline: dict, metric: str) -> tuple[float, float, float]:
    """Mean per-demo difference of ``metric`` (model minus baseline, same demos and sampler noise), its standard
    error, and the share of demos where the model is ahead."""
    difference = np.subtract(scores["per_demo"][metric], baseline["per_demo"][metric])
    error = float(difference.std(ddof=1) / np.sqrt(len(difference))) if len(difference) > 1 else float("nan")
    return float(difference.mean()), error, float(np.mean(difference > 0))


@torch.no_grad()
def rollout_scores(model, frames: torch.Tensor, actions: torch.Tensor, context: int, sampling_steps: int = 0,
                   seed: int = 0) -> dict:
    """An adapted model's open-loop rollouts over the demos' own actions: per-step PSNR / SSIM against the real
    frames, and (more than one demo) the same rollout driven by the next demo's actions, with the action ΔPSNR.
    frames (D, context + N, H, W, 3) uint8, actions (D, N, A) with actions[:, i] leading to frame context + i."""
    real = frames[:, context:].float() / 255.0
    predicted = model.rollout(frames[:, :context], actions, sampling_steps or None,
                              torch.Generator().manual_seed(seed)).clamp(0, 1)
    scores = per_step_scores(predicted, real)
    if len(frames) > 1:  # each demo driven by the next one's actions, the sampler's noise the same
        other = model.rollout(frames[:, :context], actions.roll(1, dims=0), sampling_steps or None,
                              torch.Generator().manual_seed(seed)).clamp(0, 1)
        scores["psnr_other_actions_db"] = per_step_scores(other, real)["psnr_db"]
        scores["delta_psnr_db"] = float(np.mean(scores["psnr_db"]) - np.mean(scores["psnr_other_actions_db"]))
    return scores


def held_out_demos(data: tuple[str, ...], env_id: str, demos: int, needed: int, with_actions: bool = True):
    """Up to ``demos`` validation demos with at least ``needed`` frames: frames (D, needed, H, W, 3) uint8 and
    their actions (D, needed - 1, A), or None."""
    trajectories = load_trajectories(data, "valid", env_id=env_id or None)
    chosen = [i for i, frames in enumerate(trajectories.frames) if len(frames) >= needed][:demos]
    if not chosen:
        raise DataError(f"no validation demo has {needed} frames")
    frames = torch.as_tensor(np.stack([trajectories.frames[i][:needed] for i in chosen]))  # D T H W 3 uint8
    if trajectories.actions is None:
        if with_actions:
            raise DataError("the validation demos carry no actions of one size; a rollout needs them")
        return frames, None
    return frames, torch.as_tensor(np.stack([trajectories.actions[i][:needed - 1] for i in chosen]))


@torch.no_grad()
def evaluate(run: EvaluateRun) -> dict:
    if not run.checkpoints:
        raise ValueError("checkpoints: give at least one checkpoint")
    if run.context < 1 or run.horizon < 1 or run.demos < 1:
        raise ValueError("context, horizon and demos must be >= 1")
    if run.threads < 0:
        raise ValueError(f"threads must be >= 0, got {run.threads}")
    if run.threads:
        torch.set_num_threads(run.threads)
    frames, all_actions = held_out_demos(run.data, run.env_id, run.demos, run.context + run.horizon,
                                         with_actions=False)
    chosen = range(len(frames))
    real = frames[:, run.context:].float() / 255.0
    results = {"run": asdict(run), "demos": len(chosen),
               "copy_last_frame": per_step_scores(
                   frames[:, run.context - 1:run.context].float().div(255.0).expand_as(real).contiguous(), real),
               "models": {}}
    read_by_lam: list[torch.Tensor] = []  # the LAM's latents of these demos, read once for every checkpoint

    def lam_latents() -> torch.Tensor:
        if not read_by_lam:
            read_by_lam.append(loading.load(run.lam, expect="lam").infer(frames))
        return read_by_lam[0]

    for path in run.checkpoints:
        config = checkpoints.read_config(path)
        kind = config.get("kind")
        if kind == "lam":
            lam = loading.load(path, expect="lam")
            pairs = torch.stack([frames[:, :-1], frames[:, 1:]], dim=2).flatten(0, 1)  # D(T-1) 2 H W 3
            # shuffled, so the "other" latent of a pair (its neighbour in the chunk) comes from another clip
            pairs = pairs[torch.randperm(len(pairs), generator=torch.Generator().manual_seed(run.seed))]
            scores = [lam.controllability(chunk) | {"copy_psnr_db": psnr(chunk[:, 0].float() / 255,
                                                                          chunk[:, 1].float() / 255).mean().item()}
                      for chunk in pairs.split(256)]
            results["models"][label(path)] = {k: float(np.mean([s[k] for s in scores])) for k in scores[0]}
            continue
        model = loading.load(path, expect=("adapted_world_model", "world_model"))
        if kind == "world_model":  # pretrained: the twin on its zeros, the others on conditions read from the video
            condition = config.get("action_condition")
            if condition == "zeros":
                zeros = torch.zeros(len(chosen), run.horizon, model.config.action_dim)
                predicted = model.rollout(frames[:, :run.context], zeros, run.sampling_steps or None,
                                          torch.Generator().manual_seed(run.seed)).clamp(0, 1)
                results["models"][label(path)] = per_step_scores(predicted, real)
                continue
            if condition == "flow":
                from adaworld_robot.flow import infer_flow_conditions

                read = torch.as_tensor(np.stack(infer_flow_conditions(list(frames.numpy()), progress=False)))
            elif not run.lam:
                raise ValueError(f"{path}: a latent-action world model rolls out on the demos' latent actions; give "
                                 "--lam (or evaluate its adapted checkpoint)")
            else:
                read = lam_latents()
            # the upper bound of adaptation: the conditions the video itself gives, and another demo's
            results["models"][label(path)] = rollout_scores(model, frames, read[:, run.context - 1:], run.context,
                                                            run.sampling_steps, run.seed)
            continue
        if all_actions is None:
            raise DataError("evaluate: the validation demos carry no actions of one size; a rollout needs them")
        actions = all_actions[:, run.context - 1:]
        if actions.shape[2] != model.adapter.config.action_dim:
            raise ValueError(f"{path} takes {model.adapter.config.action_dim}-D actions; the data has "
                             f"{actions.shape[2]}-D ones")
        results["models"][label(path)] = rollout_scores(model, frames, actions, run.context, run.sampling_steps,
                                                        run.seed)
        if config.get("action_condition") in LATENT_CONDITIONS and run.lam:
            # the adapter's ceiling: the same world model on the latent actions the LAM reads from the demos
            read = lam_latents()[:, run.context - 1:]
            results["models"][f"{label(path)} on LAM latents"] = rollout_scores(
                model.world_model, frames, read, run.context, run.sampling_steps, run.seed)
    if run.out:
        os.makedirs(os.path.dirname(os.path.abspath(run.out)) or ".", exist_ok=True)
        tmp = run.out + ".tmp"
        with open(tmp, "w") as f:
            json.dump(results, f, indent=1)
        os.replace(tmp, run.out)
    return results


def format_results(results: dict) -> str:
    """Per-step PSNR / SSIM table of the world models and the baseline, then the LAMs' ΔPSNR."""
    rollouts = {"copy last frame": results["copy_last_frame"]}
    rollouts.update({k: v for k, v in results["models"].items() if "psnr_db" in v and isinstance(v["psnr_db"], list)})
    names = list(rollouts)
    lines = [f"{results['demos']} held-out demos; PSNR dB / SSIM per open-loop step",
             f"{'step':>4} " + " ".join(f"{name[:28]:>28}" for name in names)]
    steps = len(results["copy_last_frame"]["psnr_db"])
    for t in range(steps):
        lines.append(f"{t + 1:>4} " + " ".join(f"{rollouts[n]['psnr_db'][t]:>19.2f} / {rollouts[n]['ssim'][t]:.3f}"
                                              for n in names))
    lines.append(f"{'mean':>4} " + " ".join(f"{np.mean(rollouts[n]['psnr_db']):>19.2f} / "
                                            f"{np.mean(rollouts[n]['ssim']):.3f}" for n in names))
    compared = [n for n in names[1:] if "per_demo" in rollouts[n]]
    for name in compared[1:]:  # paired, against the first model given
        psnr_diff, ssim_diff = (paired_difference(rollouts[name], rollouts[compared[0]], m) for m in ("psnr_db", "ssim"))
        lines.append(f"{name} minus {compared[0]}, paired over the demos: PSNR {psnr_diff[0]:+.2f} ± "
                     f"{psnr_diff[1]:.2f} dB (SE; ahead on {100 * psnr_diff[2]:.0f} % of demos), SSIM "
                     f"{ssim_diff[0]:+.3f} ± {ssim_diff[1]:.3f} ({100 * ssim_diff[2]:.0f} %)")
    for name, scores in results["models"].items():
        if "psnr_other_actions_db" in scores:
            lines.append(f"{name}: mean PSNR {np.mean(scores['psnr_db']):.2f} dB with the demos' own actions, "
                         f"{np.mean(scores['psnr_other_actions_db']):.2f} with another demo's: action ΔPSNR "
                         f"{scores['delta_psnr_db']:.2f} dB")
        elif "delta_psnr_db" in scores:
            lines.append(f"{name}: PSNR {scores['psnr_db']:.2f} dB with its own latent, "
                         f"{scores['psnr_other_latent_db']:.2f} with another clip's: ΔPSNR "
                         f"{scores['delta_psnr_db']:.2f} dB (copying frame t: {scores['copy_psnr_db']:.2f} dB)")
    return "\n".join(lines)
