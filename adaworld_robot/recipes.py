"""The training recipes behind ``adaworld-robot``: LAM, world model (AdaWorld or action-agnostic), adaptation, rollout."""
from __future__ import annotations

import os
from dataclasses import asdict, dataclass, field
from typing import Callable

import numpy as np
import torch

from adaworld_robot import checkpoints, loading
from adaworld_robot.adapt import ActionAdapter, AdaptedWorldModel, AdapterConfig, fit_adapter
from adaworld_robot.data import ClipSampler, DataError, Trajectories, load_trajectories
from adaworld_robot.distributed import Distributed
from adaworld_robot.flow import FLOW_DIM, infer_flow_conditions
from adaworld_robot.lam import LAMConfig, LatentActionModel
from adaworld_robot.metrics import psnr
from adaworld_robot.train import Trainer, TrainConfig, train_config_record
from adaworld_robot.world_model import WorldModel, WorldModelConfig


@dataclass
class LAMRun:
    data: tuple[str, ...] = field(default=(), metadata={"help": "dataset HDF5 files (action-free video is enough)"})
    out: str = field(default="runs/lam", metadata={"help": "run folder: checkpoints and metrics.jsonl"})
    dim: int = field(default=128, metadata={"help": "transformer width"})
    encoder_blocks: int = field(default=4, metadata={"help": "spatiotemporal encoder blocks"})
    decoder_blocks: int = field(default=4, metadata={"help": "spatial decoder blocks"})
    beta: float = field(default=2e-4, metadata={"help": "KL weight of the beta-VAE"})
    discrete: bool = field(default=False, metadata={"help": "an 8-code VQ latent instead of the Gaussian one"})
    discrete_warmup_steps: int = field(default=LAMConfig.discrete_warmup_steps, metadata={
        "help": "discrete: steps trained as the continuous model, the codebook following the encodings, before "
                "quantizing"})
    limit_demos: int = field(default=0, metadata={"help": "use at most this many demos (0: all)"})


CONDITIONS = ("latent", "flow", "zeros")  # LAM latent actions (AdaWorld), optical flow, none (action-agnostic)
# what a checkpoint records: "latent" becomes "discrete" when the LAM's latent is its 8-code VQ (the paper's
# discrete condition), so every record and table tells the two latent-action models apart
LATENT_CONDITIONS = ("latent", "discrete")


@dataclass
class WorldModelRun:
    data: tuple[str, ...] = field(default=(), metadata={"help": "dataset HDF5 files (action-free video)"})
    lam: str = field(default="", metadata={"help": "LAM checkpoint whose encoder labels the video with latent actions"})
    out: str = field(default="runs/world_model", metadata={"help": "run folder"})
    action_agnostic: bool = field(default=False, metadata={"help": "zeros as the action condition (the baseline); "
                                                                  "the same as --condition zeros"})
    condition: str = field(default="latent", metadata={"help": f"the action condition: {', '.join(CONDITIONS)}"})
    backbone: str = field(default="stacked", metadata={"help": "stacked or spatiotemporal"})
    dim: int = field(default=128, metadata={"help": "transformer width"})
    blocks: int = field(default=6, metadata={"help": "transformer blocks"})
    patch_size: int = field(default=8, metadata={"help": "pixels per patch side (8: 64 tokens, 16: 16 tokens)"})
    memory: int = field(default=4, metadata={"help": "history frames K (training draws 1..K)"})
    train_log_sigma_mean: float = field(default=WorldModelConfig.train_log_sigma_mean, metadata={
        "help": "training noise levels: ln σ ~ N(mean, std²)"})
    train_log_sigma_std: float = field(default=WorldModelConfig.train_log_sigma_std, metadata={
        "help": "... and std (a small std at mean 1.5 trains only near the σ_max = 5 where one-step sampling starts)"})
    limit_demos: int = field(default=0, metadata={"help": "use at most this many demos (0: all)"})


@dataclass
class AdaptRun:
    data: tuple[str, ...] = field(default=(), metadata={"help": "robot dataset HDF5 files with actions"})
    world_model: str = field(default="", metadata={"help": "pretrained world-model checkpoint"})
    lam: str = field(default="", metadata={"help": "LAM checkpoint, to fit the adapter on inferred latent actions"})
    out: str = field(default="runs/adapted", metadata={"help": "run folder"})
    env_id: str = field(default="", metadata={"help": "only demos of this env (default: all in the files)"})
    adapter_fit_steps: int = field(default=500, metadata={"help": "steps fitting the MLP before finetuning"})
    # the fit needs pairs, not every demo: reading latents costs ~0.4 s a demo on one core (a 5,000-demo set: 35 min)
    adapter_fit_demos: int = field(default=400, metadata={
        "help": "training demos (a seeded random subset) whose conditions the MLP is fitted on (0: all)"})
    pretrained_lr_scale: float = field(default=0.1, metadata={"help": "learning-rate factor of pretrained weights"})
    limit_demos: int = field(default=0, metadata={"help": "use at most this many demos (0: all)"})


@dataclass
class RolloutRun:
    checkpoint: str = field(default="", metadata={"help": "adapted world-model checkpoint"})
    data: str = field(default="", metadata={"help": "dataset HDF5 file with actions"})
    demo: int = field(default=0, metadata={"help": "demo index in the file's validation split"})
    context: int = field(default=2, metadata={"help": "real frames given as context"})
    horizon: int = field(default=10, metadata={"help": "frames predicted open loop"})
    sampling_steps: int = field(default=0, metadata={"help": "denoising steps (0: the model's default)"})
    out: str = field(default="out/rollout.gif", metadata={"help": "GIF: real | predicted"})


def _limit(value: int) -> int | None:
    return value or None


# --- LAM ---------------------------------------------------------------------------------------------------------
def train_lam(run: LAMRun, train: TrainConfig) -> list[dict]:
    trajectories = load_trajectories(run.data, "train", limit=_limit(run.limit_demos),
                                     shard=Distributed.from_environment().shard)
    torch.manual_seed(train.seed)
    config = LAMConfig(dim=run.dim, encoder_blocks=run.encoder_blocks, decoder_blocks=run.decoder_blocks,
                       beta=run.beta, discrete=run.discrete, discrete_warmup_steps=run.discrete_warmup_steps)
    sampler = ClipSampler(trajectories, length=2)
    record = {"kind": "lam", "model": asdict(config), "data": list(run.data), "train": train_config_record(train)}
    trainer = Trainer(run.out, LatentActionModel(config), lambda rng, b: {"frames": sampler.sample(rng, b)["frames"]},
                      train, record)
    return trainer.run()


@torch.no_grad()
def infer_latent_actions(lam: LatentActionModel, trajectories: Trajectories, batch: int = 256,
                         progress: bool = True) -> list[np.ndarray]:
    """Latent action of every transition, per demo (T, latent_dim): the world model's pretraining labels, and the
    adapter's fitting targets (minutes on a CPU: ~36 frame pairs/s on one core, hence the progress bar)."""
    from tqdm import tqdm

    latents = []
    for frames in tqdm(trajectories.frames, desc="latent actions", unit="demo", disable=not progress,
                       mininterval=2.0):
        out = []
        for start in range(0, len(frames) - 1, batch):
            clip = torch.as_tensor(frames[start:start + batch + 1])[None]
            out.append(lam.infer(clip)[0].numpy())
        latents.append(np.concatenate(out))
    return latents


def _file_digest(path: str) -> str:
    import hashlib

    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()[:16]


def cached_conditions(run_dir: str, trajectories: Trajectories, source: str, compute: Callable) -> list[np.ndarray]:
    """The per-demo conditions of a run's data, kept in the run folder: reading the pretraining corpus's latent
    actions takes ~30 minutes on one core, and a resumed run would otherwise read them again. Recomputed when the
    LAM's weights (``source``) or the demos differ."""
    key = f"{source}|{'|'.join(trajectories.sources)}"
    rank = Distributed.from_environment().rank
    path = os.path.join(run_dir, f"conditions_rank{rank}.npz")
    if os.path.exists(path):
        with np.load(path) as cached:
            if str(cached["key"]) == key:
                return np.split(cached["values"], np.cumsum(cached["lengths"])[:-1])
    values = compute()
    os.makedirs(run_dir, exist_ok=True)
    tmp = path + ".tmp.npz"
    np.savez(tmp, key=np.array(key), values=np.concatenate(values), lengths=np.array([len(v) for v in values]))
    os.replace(tmp, path)
    return values


def _world_model_sampler(sampler: ClipSampler, latents: list[np.ndarray] | None, latent_dim: int):
    def sample(rng, batch):
        clip = sampler.sample(rng, batch)
        if latents is None:
            actions = np.zeros((batch, latent_dim), np.float32)
        else:
            last = clip["start"] + sampler.length - 2  # the transition into the frame to predict
            actions = np.stack([latents[d][t] for d, t in zip(clip["demo"], last)])
        return {"frames": clip["frames"], "actions": actions}
    return sample


# --- world model -------------------------------------------------------------------------------------------------
def train_world_model(run: WorldModelRun, train: TrainConfig) -> list[dict]:
    trajectories = load_trajectories(run.data, "train", limit=_limit(run.limit_demos),
                                     shard=Distributed.from_environment().shard)
    condition = "zeros" if run.action_agnostic else run.condition
    if condition not in CONDITIONS:
        raise ValueError(f"condition: unknown {condition!r}; valid choices: {', '.join(CONDITIONS)}")
    torch.manual_seed(train.seed)
    latents, action_dim = None, WorldModelConfig.action_dim  # zeros of the latent interface's size
    if condition == "latent":
        if not run.lam:
            raise ValueError("lam: a LAM checkpoint is needed to label the video (or pass --action-agnostic)")
        lam = loading.load(run.lam, expect="lam")
        lam_weights = os.path.join(checkpoints.resolve(run.lam), checkpoints.EMA)
        latents = cached_conditions(run.out, trajectories, f"latent:{_file_digest(lam_weights)}",
                                    lambda: infer_latent_actions(lam, trajectories))
        action_dim = lam.config.latent_dim
        condition = "discrete" if lam.config.discrete else "latent"
    elif condition == "flow":
        latents = cached_conditions(run.out, trajectories, "flow", lambda: infer_flow_conditions(trajectories.frames))
        action_dim = FLOW_DIM
    config = WorldModelConfig(backbone=run.backbone, dim=run.dim, blocks=run.blocks, patch_size=run.patch_size,
                              memory=run.memory, action_dim=action_dim,
                              train_log_sigma_mean=run.train_log_sigma_mean,
                              train_log_sigma_std=run.train_log_sigma_std)
    sampler = ClipSampler(trajectories, length=config.memory + 1)
    record = {"kind": "world_model", "model": asdict(config), "data": list(run.data),
              "action_condition": condition, "lam": run.lam if condition in LATENT_CONDITIONS else None,
              "train": train_config_record(train)}
    trainer = Trainer(run.out, WorldModel(config), _world_model_sampler(sampler, latents, config.action_dim), train,
                      record)
    return trainer.run()


# --- adaptation --------------------------------------------------------------------------------------------------
def adaptation_setup(run: AdaptRun, train: TrainConfig) -> tuple[AdaptedWorldModel, Callable, dict]:
    """The adapted model before finetuning (AdaWorld: its MLP fitted on inferred latents; a flow-conditioned model:
    on inferred flow; the twin: a fresh MLP), the batch sampler of the robot data, and the checkpoint record."""
    trajectories = load_trajectories(run.data, "train", env_id=run.env_id or None, limit=_limit(run.limit_demos),
                                     shard=Distributed.from_environment().shard)
    if trajectories.actions is None:
        raise DataError("adapt: the dataset has no actions of one size; adaptation needs action-labelled "
                        "trajectories of one robot")
    base = checkpoints.read_config(run.world_model)
    world_model = loading.load(run.world_model, expect="world_model")
    torch.manual_seed(train.seed)
    adapter = ActionAdapter(AdapterConfig(action_dim=trajectories.action_dim,
                                          latent_dim=world_model.config.action_dim))
    fitted_mse = None
    if base["action_condition"] in (*LATENT_CONDITIONS, "flow"):  # fit the MLP onto the condition pretraining used
        count = len(trajectories.frames)
        chosen = np.sort(np.random.default_rng(train.seed).permutation(count)[:run.adapter_fit_demos or count])
        fit = Trajectories([trajectories.frames[i] for i in chosen], [trajectories.actions[i] for i in chosen],
                           [trajectories.env_ids[i] for i in chosen], [trajectories.sources[i] for i in chosen])
        if base["action_condition"] == "flow":
            latents = np.concatenate(infer_flow_conditions(fit.frames))
        elif not run.lam:
            raise ValueError("lam: AdaWorld adaptation fits the adapter on inferred latent actions; give --lam")
        else:
            lam_weights = os.path.join(checkpoints.resolve(run.lam), checkpoints.EMA)
            latents = np.concatenate(cached_conditions(  # minutes of inference, not repeated by a resumed run
                run.out, fit, f"latent:{_file_digest(lam_weights)}",
                lambda: infer_latent_actions(loading.load(run.lam, expect="lam"), fit)))
        actions = np.concatenate(fit.actions)
        fitted_mse = fit_adapter(adapter, torch.as_tensor(actions), torch.as_tensor(latents),
                                 steps=run.adapter_fit_steps, generator=torch.Generator().manual_seed(train.seed))
    model = AdaptedWorldModel(world_model.train(), adapter)
    sampler = ClipSampler(trajectories, length=world_model.config.memory + 1)
    record = {"kind": "adapted_world_model", "model": base["model"], "adapter": asdict(adapter.config),
              "action_condition": base["action_condition"], "base": run.world_model, "data": list(run.data),
              "env_id": run.env_id or sorted(set(trajectories.env_ids)), "adapter_fit_mse": fitted_mse,
              "train": train_config_record(train)}

    def sample(rng, batch):
        return {k: v for k, v in sampler.sample(rng, batch).items() if k in ("frames", "actions")}
    return model, sample, record


def adapt(run: AdaptRun, train: TrainConfig) -> list[dict]:
    model, sample, record = adaptation_setup(run, train)
    trainer = Trainer(run.out, model, sample, train, record,
                      parameter_groups=model.parameter_groups(train.learning_rate, run.pretrained_lr_scale))
    return trainer.run()


# --- rollout -----------------------------------------------------------------------------------------------------
def open_loop_rollout(model: AdaptedWorldModel, frames: np.ndarray, actions: np.ndarray, context: int, horizon: int,
                      sampling_steps: int | None = None, seed: int = 0) -> np.ndarray:
    """Predicted frames (horizon, H, W, 3) uint8 after the first ``context`` real frames of one demo."""
    ctx = torch.as_tensor(frames[None, :context])
    acts = torch.as_tensor(actions[None, context - 1:context - 1 + horizon])
    predicted = model.rollout(ctx, acts, sampling_steps, torch.Generator().manual_seed(seed))[0]
    return (predicted.clamp(0, 1) * 255).round().to(torch.uint8).numpy()


def rollout_gif(run: RolloutRun) -> dict[str, float]:
    import imageio.v2 as imageio

    model = loading.load(run.checkpoint, expect="adapted_world_model")
    trajectories = load_trajectories([run.data], "valid")
    if not 0 <= run.demo < len(trajectories.frames):
        raise ValueError(f"demo: {run.demo} out of range; the validation split has {len(trajectories.frames)} demos")
    frames, actions = trajectories.frames[run.demo], trajectories.actions[run.demo]
    if actions.shape[1] != model.adapter.config.action_dim:
        raise ValueError(f"{run.checkpoint} takes {model.adapter.config.action_dim}-d actions; {run.data} has "
                         f"{actions.shape[1]}-d ones")
    horizon = min(run.horizon, len(frames) - run.context)
    predicted = open_loop_rollout(model, frames, actions, run.context, horizon, run.sampling_steps or None)
    real = frames[run.context:run.context + horizon]
    scores = psnr(torch.as_tensor(predicted).float() / 255, torch.as_tensor(real).float() / 255)
    os.makedirs(os.path.dirname(os.path.abspath(run.out)), exist_ok=True)
    gif = [np.kron(np.concatenate([r, p], axis=1), np.ones((3, 3, 1), np.uint8)) for r, p in zip(real, predicted)]
    imageio.mimsave(run.out, gif, duration=0.3, loop=0)
    return {f"psnr_step_{i + 1}_db": float(s) for i, s in enumerate(scores)}
