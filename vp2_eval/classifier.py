"""Per-task RoboDesk success classifiers: the learned half of the protocol's RoboDesk planning cost.

Two architectures (``ClassifierConfig.architecture``):

- ``vp2``: VP²'s own (s-tian/vp2 ``util/conv_predictor.py``, ``ConvPredictor(num_linear_layers=1)``): a 3→32
  convolution, three 32-channel residual blocks at full 64×64 resolution, a 32→3 convolution, then Linear
  12288→1024→1 on frames in [0, 1]; 12.6M weights (50 MB per task) and ~0.3 GMAC per frame.
- ``small`` (the default, and what the shipped v1 classifiers are): the three residual blocks each followed by a
  stride-2 convolution (64→8 pixels, 3→32 channels), then Linear 2048→128→1: ~0.3M weights, 1.2 MB per task, so they
  ship beside the task sets.

Labels are "task solved" from the simulator: every frame of a data-gen RoboDesk dataset is labelled by restoring its
state in the env and asking ``success()``. VP²'s training (``scripts/train_task_success_classifier.py``): Adam at
1e-3, 32 windows of 10 frames per batch without class balancing, gradients clipped to norm 1, 10 × 302 steps; here
``--architecture vp2 --batch-size 320 --no-balanced --clip-grad-norm 1 --steps 3020`` (frames drawn singly, not in
windows).
"""
from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass, field

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F


ARCHITECTURES = ("small", "vp2")


@dataclass(frozen=True)
class ClassifierConfig:
    architecture: str = "small"  # one of ARCHITECTURES; records written before it existed are "small"
    channels: tuple[int, ...] = (8, 16, 32)  # small: after each residual block's stride-2 convolution
    hidden: int = 128  # small: the hidden linear layer (vp2's is 1024)


class ResidualBlock(nn.Module):
    """x + conv(relu(conv(relu(x)))); VP²'s block has no activation before its first convolution."""

    def __init__(self, channels: int, activate_input: bool = True):
        super().__init__()
        self.conv1 = nn.Conv2d(channels, channels, 3, padding=1)
        self.conv2 = nn.Conv2d(channels, channels, 3, padding=1)
        self.activate_input = activate_input

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.conv2(F.relu(self.conv1(F.relu(x) if self.activate_input else x)))


class VP2SuccessClassifier(nn.Module):
    """VP²'s ``ConvPredictor(num_linear_layers=1)``, layer for layer."""

    def __init__(self, config: ClassifierConfig):
        super().__init__()
        self.config = config
        self.features = nn.Sequential(
            nn.Conv2d(3, 32, 3, padding=1),
            *[layer for _ in range(3) for layer in (ResidualBlock(32, activate_input=False), nn.ReLU())],
            nn.Conv2d(32, 3, 3, padding=1))
        self.head = nn.Sequential(nn.Flatten(), nn.Linear(12288, 1024), nn.ReLU(), nn.Linear(1024, 1))

    def forward(self, frames: torch.Tensor) -> torch.Tensor:
        """frames (B, 64, 64, 3) in [0, 1] -> success logits (B,); VP²'s net reads [0, 1] as it is."""
        return self.head(self.features(frames.permute(0, 3, 1, 2)))[:, 0]


class SuccessClassifier(nn.Module):
    """The small classifier: three residual blocks, each followed by a stride-2 convolution."""

    def __init__(self, config: ClassifierConfig | None = None):
        super().__init__()
        self.config = c = config or ClassifierConfig()
        layers, previous = [], 3
        for channels in c.channels:
            layers += [ResidualBlock(previous), nn.Conv2d(previous, channels, 3, stride=2, padding=1)]
            previous = channels
        self.features = nn.Sequential(*layers)
        side = 64 // 2 ** len(c.channels)
        self.head = nn.Sequential(nn.Flatten(), nn.Linear(previous * side * side, c.hidden), nn.ReLU(),
                                  nn.Linear(c.hidden, 1))

    def forward(self, frames: torch.Tensor) -> torch.Tensor:
        """frames (B, 64, 64, 3) in [0, 1] -> success logits (B,)."""
        x = frames.permute(0, 3, 1, 2) * 2 - 1  # B 3 H W in [-1, 1]
        return self.head(F.relu(self.features(x)))[:, 0]


def check_architecture(architecture: str) -> None:
    if architecture not in ARCHITECTURES:
        raise ValueError(f"architecture: unknown {architecture!r}; valid choices: {', '.join(ARCHITECTURES)}")


def build_classifier(config: ClassifierConfig | None = None) -> nn.Module:
    config = config or ClassifierConfig()
    check_architecture(config.architecture)
    return VP2SuccessClassifier(config) if config.architecture == "vp2" else SuccessClassifier(config)


@dataclass(frozen=True)
class TrainClassifierConfig:
    """Train a RoboDesk task's success classifier from data-gen data, labelled by simulator success."""

    task: str = field(default="vp2/RoboDesk-PushRed-v1", metadata={"help": "RoboDesk task id"})
    data: tuple[str, ...] = field(default=("data/robodesk.hdf5",), metadata={
        "help": "data-gen datasets holding episodes of the task"})
    architecture: str = field(default="small", metadata={
        "help": f"the network: {' or '.join(ARCHITECTURES)} (vp2: VP²'s ConvPredictor, 12.6M weights)"})
    steps: int = field(default=1500, metadata={"help": "optimiser steps"})
    batch_size: int = field(default=64, metadata={"help": "frames per step"})
    balanced: bool = field(default=True, metadata={
        "help": "half of each batch solved frames (--no-balanced: frames drawn uniformly, as VP²'s batches)"})
    clip_grad_norm: float = field(default=0.0, metadata={
        "help": "clip the gradients' norm to this (0: no clipping; VP² clips to 1)"})
    learning_rate: float = field(default=1e-3, metadata={"help": "Adam learning rate"})
    seed: int = field(default=0, metadata={"help": "seed of initialisation and batch sampling"})
    threads: int = field(default=0, metadata={"help": "torch threads (0: torch's default)"})
    out: str = field(default="", metadata={"help": "output folder (default: tasks/classifiers)"})
    progress: bool = field(default=True, metadata={"help": "show a progress bar"})


def classifier_path(tasks_dir: str, task: str) -> str:
    return os.path.join(tasks_dir, "classifiers", task.removeprefix("vp2/") + ".safetensors")


def label_frames(task: str, paths: tuple[str, ...], split: str) -> tuple[np.ndarray, np.ndarray]:
    """(frames (N, 64, 64, 3) uint8, solved (N,) bool) of every recorded state of the task's episodes."""
    import sim_envs
    from data_gen.dataset import demo_names, open_dataset

    env = sim_envs.make(task).unwrapped
    frames, labels = [], []
    for path in paths:
        with open_dataset(path) as f:
            for name in demo_names(f, split):
                demo = f["data"][name]
                if str(demo.attrs.get("env_id", "")) != task:
                    continue
                states = demo["states"][()]
                for state in states:
                    env.set_state(state)
                    labels.append(env.success())
                frames.append(demo["obs"]["image"][()])
    env.close()
    if not frames:
        raise ValueError(f"no {split} episodes of {task} in {', '.join(paths)}; collect some with data-gen collect "
                         f"--env {task}")
    return np.concatenate(frames), np.asarray(labels, dtype=bool)


def _batch(rng: np.random.Generator, labels: np.ndarray, batch: int, balanced: bool) -> np.ndarray:
    if not balanced:
        return rng.integers(0, len(labels), batch)
    positives, negatives = np.flatnonzero(labels), np.flatnonzero(~labels)
    half = batch // 2
    return np.concatenate([rng.choice(positives, half), rng.choice(negatives, batch - half)])


@torch.no_grad()
def accuracy(model: nn.Module, frames: np.ndarray, labels: np.ndarray) -> dict[str, float]:
    predicted = np.concatenate([
        (model(torch.as_tensor(frames[i:i + 512]).float() / 255.0) > 0).numpy() for i in range(0, len(frames), 512)])
    correct = predicted == labels
    rates = [correct[labels].mean() if labels.any() else 1.0, correct[~labels].mean() if (~labels).any() else 1.0]
    return {"accuracy": float(correct.mean()), "balanced_accuracy": float(np.mean(rates)),
            "solved_recall": float(rates[0]), "unsolved_recall": float(rates[1]), "frames": int(len(labels)),
            "solved_frames": int(labels.sum())}


def train_classifier(config: TrainClassifierConfig, tasks_dir: str) -> dict:
    from safetensors.torch import save_file
    from tqdm import tqdm

    from sim_envs.files import write_atomically

    if "RoboDesk" not in config.task:
        raise ValueError(f"task {config.task!r}: success classifiers are for the RoboDesk tasks")
    for name in ("steps", "batch_size"):
        if getattr(config, name) <= 0:
            raise ValueError(f"{name} must be > 0, got {getattr(config, name)}")
    if config.clip_grad_norm < 0:
        raise ValueError(f"clip_grad_norm must be >= 0 (0: no clipping), got {config.clip_grad_norm}")
    check_architecture(config.architecture)
    if config.threads:
        torch.set_num_threads(config.threads)
    frames, labels = label_frames(config.task, config.data, "train")
    valid_frames, valid_labels = label_frames(config.task, config.data, "valid")
    if labels.all() or not labels.any():
        raise ValueError(f"{config.task}: the training frames are all {'solved' if labels.any() else 'unsolved'}; "
                         "the data needs both")
    torch.manual_seed(config.seed)
    rng = np.random.default_rng(config.seed)
    model = build_classifier(ClassifierConfig(architecture=config.architecture))
    optimiser = torch.optim.Adam(model.parameters(), lr=config.learning_rate)
    progress = tqdm(range(config.steps), desc=f"classifier {config.task}", unit="step", mininterval=1.0,
                    disable=not config.progress)
    for _ in progress:
        index = _batch(rng, labels, config.batch_size, config.balanced)
        batch = torch.as_tensor(frames[index]).float() / 255.0
        loss = F.binary_cross_entropy_with_logits(model(batch), torch.as_tensor(labels[index]).float())
        optimiser.zero_grad()
        loss.backward()
        if config.clip_grad_norm:
            torch.nn.utils.clip_grad_norm_(model.parameters(), config.clip_grad_norm)
        optimiser.step()
        progress.set_postfix(bce=f"{loss.item():.3f}")
    model.eval()
    report = {"task": config.task, "config": asdict(model.config), "train": asdict(config),
              "held_out": accuracy(model, valid_frames, valid_labels),
              "train_fit": accuracy(model, frames, labels)}
    folder = config.out or os.path.join(tasks_dir, "classifiers")
    path = os.path.join(folder, config.task.removeprefix("vp2/") + ".safetensors")
    os.makedirs(os.path.dirname(path), exist_ok=True)
    write_atomically(path, lambda tmp: save_file({k: v.contiguous() for k, v in model.state_dict().items()}, tmp))

    def write_report(tmp: str) -> None:
        with open(tmp, "w") as f:
            json.dump(report, f, indent=1)
    write_atomically(path.replace(".safetensors", ".json"), write_report)
    report["path"] = path
    return report


def load_classifier(tasks_dir: str, task: str) -> nn.Module:
    from safetensors.torch import load_file

    path = classifier_path(tasks_dir, task)
    if not os.path.exists(path):
        raise ValueError(f"no success classifier for {task} at {path}; train it with: vp2-eval train-classifier "
                         f"--task {task} --data <data-gen RoboDesk dataset>")
    with open(path.replace(".safetensors", ".json")) as f:
        config = ClassifierConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in json.load(f)["config"].items()})
    model = build_classifier(config)
    model.load_state_dict(load_file(path))
    return model.eval()
