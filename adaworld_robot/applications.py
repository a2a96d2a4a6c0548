"""What the latent actions give without any training (the paper's Sec. "Adaptable world models"): action transfer
(``adaworld-robot transfer``) and action creation by clustering (``adaworld-robot action-options``).

Transfer: the LAM encoder reads the latent actions of a demonstration, and the latent-action world model replays them
from another trajectory's first frame. How well the action carried over is measured the same way it was read: the
encoder re-reads the generated video, and the cosine similarity of its latents to the demonstration's says whether
the same action happened (the paper's FVD and I3D-embedding metrics need models this project cannot download);
the target's own latents give the chance level (another action in the same scene).

Creation: k-means over the latent actions of a dataset gives k control options; their ΔPSNR (the paper's Table
"action creation", after Genie) is the LAM decoder's PSNR with the option nearest each pair's latent minus with another
option drawn at random.
"""
from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass, field

import h5py
import numpy as np
import torch
import torch.nn.functional as F

from adaworld_robot import checkpoints, loading
from adaworld_robot.data import FRAME_SHAPE, ClipSampler, DataError, load_trajectories
from adaworld_robot.lam import to_unit_range
from adaworld_robot.metrics import psnr
from adaworld_robot.recipes import LATENT_CONDITIONS


@dataclass
class TransferRun:
    lam: str = field(default="", metadata={"help": "LAM checkpoint whose encoder reads the demonstration's actions"})
    world_model: str = field(default="", metadata={"help": "pretrained latent-action (AdaWorld) world model"})
    demo: str = field(default="", metadata={"help": "the demonstration, FILE:demo_N"})
    target: str = field(default="", metadata={"help": "the trajectory whose first frame starts the replay, FILE:demo_N"})
    horizon: int = field(default=20, metadata={"help": "latent actions transferred (at most the demo's length)"})
    sampling_steps: int = field(default=0, metadata={"help": "denoising steps (0: the model's default)"})
    seed: int = field(default=0, metadata={"help": "seed of the sampler's noise"})
    out: str = field(default="out/transfer.gif", metadata={"help": "GIF: demonstration | target | transferred"})


@dataclass
class ActionOptionsRun:
    lam: str = field(default="", metadata={"help": "LAM checkpoint"})
    data: tuple[str, ...] = field(default=(), metadata={"help": "dataset HDF5 files (their validation split)"})
    k: tuple[int, ...] = field(default=tuple(range(4, 13)), metadata={"help": "numbers of control options"})
    pairs: int = field(default=4096, metadata={"help": "frame pairs clustered and scored"})
    iterations: int = field(default=50, metadata={"help": "k-means iterations"})
    seed: int = field(default=0, metadata={"help": "seed of the pair sample, the k-means start and the random options"})
    out: str = field(default="", metadata={"help": "write the table as JSON here too"})


def read_demo(spec: str) -> np.ndarray:
    """Frames (T+1, 64, 64, 3) uint8 of ``FILE:demo_N``."""
    path, sep, name = spec.rpartition(":")
    if not sep or not path or not name.startswith("demo_"):
        raise ValueError(f"{spec!r}: expected FILE:demo_N, e.g. data/robosuite_push.hdf5:demo_3")
    if not os.path.exists(path):
        raise DataError(f"{path}: no such dataset file")
    with h5py.File(path, "r") as f:
        if "data" not in f or name not in f["data"]:
            raise DataError(f"{path} has no data/{name}")
        frames = f["data"][name]["obs"]["image"][()]
    if frames.dtype != np.uint8 or frames.shape[1:] != FRAME_SHAPE:
        raise DataError(f"{spec}: frames are {frames.dtype} {frames.shape[1:]}, expected uint8 {FRAME_SHAPE}")
    return frames


def _load_pair(lam_path: str, world_model_path: str):
    lam = loading.load(lam_path, expect="lam").eval()
    world_model = loading.load(world_model_path, expect="world_model").eval()
    condition = checkpoints.read_config(world_model_path).get("action_condition")
    if condition not in LATENT_CONDITIONS:
        from adaworld_robot.evaluation import CONDITION_NAMES

        raise ValueError(f"{world_model_path} is an {CONDITION_NAMES.get(condition, condition)} world model; transfer "
                         "needs a latent-action one")
    if world_model.config.action_dim != lam.config.latent_dim:
        raise ValueError(f"{world_model_path} takes {world_model.config.action_dim}-d actions; {lam_path} gives "
                         f"{lam.config.latent_dim}-d latents")
    return lam, world_model


@torch.no_grad()
def transfer(run: TransferRun) -> dict:
    """Replay the demo's latent actions from the target's first frame; write the GIF, return the consistency."""
    import imageio.v2 as imageio

    if run.horizon < 1:
        raise ValueError(f"horizon must be >= 1, got {run.horizon}")
    lam, world_model = _load_pair(run.lam, run.world_model)
    source, target = read_demo(run.demo), read_demo(run.target)
    horizon = min(run.horizon, len(source) - 1, len(target) - 1)
    source, target = torch.as_tensor(source[:horizon + 1]), torch.as_tensor(target[:horizon + 1])
    latents = lam.infer(source[None])  # 1 H D
    generated = world_model.rollout(target[None, :1], latents, run.sampling_steps or None,
                                    torch.Generator().manual_seed(run.seed)).clamp(0, 1)
    generated_u8 = (generated * 255).round().to(torch.uint8)
    replayed = lam.infer(torch.cat([target[None, :1], generated_u8], dim=1))
    own = lam.infer(target[None])
    result = {"run": asdict(run), "steps": horizon,
              "latent_cosine_transferred": F.cosine_similarity(replayed, latents, dim=-1).mean().item(),
              "latent_cosine_target_own": F.cosine_similarity(own, latents, dim=-1).mean().item()}
    os.makedirs(os.path.dirname(os.path.abspath(run.out)) or ".", exist_ok=True)
    rows = [np.concatenate([source[t].numpy(), target[t].numpy(),
                            target[0].numpy() if t == 0 else generated_u8[0, t - 1].numpy()], axis=1)
            for t in range(horizon + 1)]
    tmp = run.out + ".tmp.gif"
    imageio.mimsave(tmp, [np.kron(r, np.ones((3, 3, 1), np.uint8)) for r in rows], duration=0.3, loop=0)
    os.replace(tmp, run.out)
    return result


def kmeans(points: torch.Tensor, k: int, iterations: int, generator: torch.Generator) -> torch.Tensor:
    """Lloyd's k-means from a k-means++ start: (N, D) -> (k, D) centres."""
    centres = points[torch.randint(len(points), (1,), generator=generator)]
    for _ in range(1, k):
        distance = torch.cdist(points, centres).min(dim=1).values.pow(2)
        centres = torch.cat([centres, points[torch.multinomial(distance + 1e-12, 1, generator=generator)]])
    for _ in range(iterations):
        assignment = torch.cdist(points, centres).argmin(dim=1)
        for c in range(k):
            members = points[assignment == c]
            if len(members):
                centres[c] = members.mean(dim=0)
    return centres


@torch.no_grad()
def action_options(run: ActionOptionsRun) -> dict:
    """ΔPSNR of k control options made by clustering the LAM's latents, per k, beside the raw latents' ΔPSNR."""
    if not run.k or min(run.k) < 2:
        raise ValueError(f"k: give numbers of options >= 2, got {list(run.k)}")
    if run.pairs < max(run.k):
        raise ValueError(f"pairs ({run.pairs}) must be at least the largest k ({max(run.k)})")
    lam = loading.load(run.lam, expect="lam").eval()
    sampler = ClipSampler(load_trajectories(run.data, "valid"), length=2)
    pairs = torch.as_tensor(sampler.sample(np.random.default_rng(run.seed), run.pairs)["frames"])
    chunks = pairs.split(256)
    latents = torch.cat([lam.infer(chunk)[:, 0] for chunk in chunks])
    x_now = [to_unit_range(chunk)[:, 0] for chunk in chunks]
    x_next = torch.cat([to_unit_range(chunk)[:, 1] for chunk in chunks])

    def decoder_psnr(conditions: torch.Tensor) -> float:
        predicted = torch.cat([lam.decoder(frame, c).clamp(0, 1) for frame, c in zip(x_now, conditions.split(256))])
        return psnr(predicted, x_next).mean().item()

    generator = torch.Generator().manual_seed(run.seed)
    raw_own, raw_other = decoder_psnr(latents), decoder_psnr(latents.roll(1, dims=0))
    table = {"run": asdict(run), "pairs": len(pairs),
             "raw_latents": {"psnr_db": raw_own, "psnr_other_db": raw_other, "delta_psnr_db": raw_own - raw_other},
             "options": {}}
    for k in run.k:
        centres = kmeans(latents, k, run.iterations, generator)
        assignment = torch.cdist(latents, centres).argmin(dim=1)
        other = (assignment + torch.randint(1, k, assignment.shape, generator=generator)) % k  # never the same
        own_db, other_db = decoder_psnr(centres[assignment]), decoder_psnr(centres[other])
        sizes = torch.bincount(assignment, minlength=k)
        table["options"][str(k)] = {"psnr_db": own_db, "psnr_other_db": other_db, "delta_psnr_db": own_db - other_db,
                                    "smallest_option_share": sizes.min().item() / len(latents)}
    if run.out:
        os.makedirs(os.path.dirname(os.path.abspath(run.out)) or ".", exist_ok=True)
        with open(run.out + ".tmp", "w") as f:
            json.dump(table, f, indent=1)
        os.replace(run.out + ".tmp", run.out)
    return table


def format_options(table: dict) -> str:
    lines = [f"control options from k-means over {table['pairs']} latent actions; LAM decoder PSNR dB",
             f"{'options':>8} {'ΔPSNR':>7} {'nearest':>8} {'random other':>13} {'smallest share':>15}"]
    raw = table["raw_latents"]
    lines.append(f"{'raw':>8} {raw['delta_psnr_db']:>7.2f} {raw['psnr_db']:>8.2f} {raw['psnr_other_db']:>13.2f} "
                 f"{'-':>15}")
    for k, row in table["options"].items():
        lines.append(f"{k:>8} {row['delta_psnr_db']:>7.2f} {row['psnr_db']:>8.2f} {row['psnr_other_db']:>13.2f} "
                     f"{100 * row['smallest_option_share']:>14.1f}%")
    return "\n".join(lines)
