"""One training loop for every model here: AdamW with warmup + cosine decay, EMA weights, bf16 autocast where the
hardware has it, a JSONL metrics log, a checkpoint every N steps, and ``resume`` that continues bit for bit. SIGTERM
(a cluster's time limit, ``kill``) stops the loop at the next step boundary with a checkpoint of that step, so a
preempted run loses no finished step.

A model is anything with ``forward(batch) -> (loss, logs)``; the data comes from ``sample_batch(rng, batch_size)``,
driven by a numpy generator whose state is checkpointed with the rest. Under ``torchrun`` the loop is data-parallel
(see ``distributed``); resuming with another process count continues the run (weights, optimizer, EMA, step) with a
fresh data order, while a resume at the same count continues bit for bit.
"""
from __future__ import annotations

import contextlib
import copy
import json
import math
import os
import signal
import threading
import time
from dataclasses import asdict, dataclass, field
from typing import Callable

import numpy as np
import torch

from adaworld_robot import checkpoints
from adaworld_robot.distributed import Distributed


class TrainingError(RuntimeError):
    pass


@contextlib.contextmanager
def sigterm_requests_a_stop():
    """Within it, SIGTERM sets the yielded flag (``flag[0]``) instead of ending the process: the loop checks it
    between steps, where the weights and optimizer are whole (a signal raised mid-``optimizer.step()`` could leave
    them half-updated). Signal handlers live in the main thread only; elsewhere the flag never sets."""
    flag = [False]
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return

    def request(signum, frame):
        flag[0] = True

    previous = signal.signal(signal.SIGTERM, request)
    try:
        yield flag
    finally:
        signal.signal(signal.SIGTERM, previous)



@dataclass
class TrainConfig:
    steps: int = field(default=2000, metadata={"help": "optimizer steps in total (a resumed run continues to it)"})
    batch_size: int = field(default=32, metadata={"help": "samples per step"})
    learning_rate: float = field(default=5e-4, metadata={"help": "peak learning rate"})
    weight_decay: float = field(default=0.01, metadata={"help": "AdamW weight decay"})
    warmup_steps: int = field(default=100, metadata={"help": "linear warmup, then cosine decay to 10 percent"})
    ema_decay: float = field(default=0.999, metadata={"help": "EMA of the weights (0 disables)"})
    grad_clip: float = field(default=1.0, metadata={"help": "gradient norm clip"})
    checkpoint_every: int = field(default=250, metadata={"help": "steps between checkpoints"})
    log_every: int = field(default=25, metadata={"help": "steps between metrics lines"})
    seed: int = field(default=0, metadata={"help": "seed of the weights, the data order and the noise"})
    precision: str = field(default="auto", metadata={"help": "auto (bf16 where the hardware has it), fp32 or bf16"})
    threads: int = field(default=0, metadata={"help": "torch CPU threads (0: all cores)"})
    resume: bool = field(default=False, metadata={"help": "continue the run in --out from its last checkpoint"})
    progress: bool = field(default=True, metadata={"help": "show a progress bar"})


def resolve_device() -> torch.device:
    """CUDA when present, else CPU; decided once per process."""
    return torch.device("cuda" if torch.cuda.is_available() else "cpu")


def cpu_has_bf16() -> bool:
    try:
        with open("/proc/cpuinfo") as f:
            flags = f.read()
    except OSError:
        return False
    return "amx_bf16" in flags or "avx512_bf16" in flags


def resolve_precision(precision: str, device: torch.device) -> torch.dtype | None:
    """The autocast dtype, or None for plain fp32."""
    if precision not in ("auto", "fp32", "bf16"):
        raise ValueError(f"precision: unknown {precision!r}; valid choices: auto, fp32, bf16")
    if precision == "fp32":
        return None
    if precision == "bf16" or device.type == "cuda" or cpu_has_bf16():
        return torch.bfloat16
    return None


def learning_rate_at(step: int, config: TrainConfig) -> float:
    if step < config.warmup_steps:
        return config.learning_rate * (step + 1) / config.warmup_steps
    progress = (step - config.warmup_steps) / max(1, config.steps - config.warmup_steps)
    return config.learning_rate * (0.1 + 0.9 * 0.5 * (1 + math.cos(math.pi * min(1.0, progress))))


class Trainer:
    def __init__(self, run_dir: str, model: torch.nn.Module, sample_batch: Callable, config: TrainConfig,
                 checkpoint_config: dict, parameter_groups: list[dict] | None = None,
                 distributed: Distributed | None = None, keep_steps: tuple[int, ...] = ()):
        """``keep_steps``: checkpoints never pruned (otherwise only the last two stay)."""
        self.run_dir, self.config, self.checkpoint_config = run_dir, config, checkpoint_config
        self.keep_steps = tuple(keep_steps)
        self.distributed = distributed or Distributed.from_environment()
        self.distributed.init()
        self.device = self.distributed.device() if self.distributed.enabled else resolve_device()
        self.autocast = resolve_precision(config.precision, self.device)
        if config.threads:
            torch.set_num_threads(config.threads)
        self.model = model.to(self.device)
        self.ema = copy.deepcopy(self.model).eval().requires_grad_(False)
        groups = parameter_groups or [{"params": list(self.model.parameters()), "lr": config.learning_rate}]
        for group in groups:
            group["base_scale"] = group["lr"] / config.learning_rate
        self.optimizer = torch.optim.AdamW(groups, lr=config.learning_rate, weight_decay=config.weight_decay)
        self.sample_batch = sample_batch
        self.batch_per_rank = self.distributed.per_rank_batch(config.batch_size)
        self.step = self.saved_step = 0
        self._seed_streams(self.step)
        # DDP broadcasts rank 0's weights and averages gradients; self.model stays the bare module for saving.
        self.stepped = self.model
        if self.distributed.enabled:
            from torch.nn.parallel import DistributedDataParallel

            self.stepped = DistributedDataParallel(self.model)

    def _seed_streams(self, step: int) -> None:
        """Data order and model noise: one process keeps the run seed's streams; each of N takes its own."""
        d = self.distributed
        if not d.enabled:
            self.rng = np.random.default_rng(self.config.seed)
            return
        self.rng = np.random.default_rng([self.config.seed, d.rank, d.world_size, step])
        torch.manual_seed(int(self.rng.integers(2**62)))

    # --- checkpoints ------------------------------------------------------------------------------------------------
    def _trainer_state(self) -> dict:
        return {"step": self.step, "optimizer": self.optimizer.state_dict(), "torch_rng": torch.get_rng_state(),
                "numpy_rng": self.rng.bit_generator.state, "world_size": self.distributed.world_size,
                "cuda_rng": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else None}

    def save(self) -> str | None:
        """Rank 0 writes the checkpoint; the other ranks wait for it."""
        path = None
        if self.distributed.is_main:
            path = checkpoints.save(self.run_dir, self.step, self.checkpoint_config, self.ema.state_dict(),
                                    self.model.state_dict(), self._trainer_state(), protected=self.keep_steps)
        self.distributed.barrier()
        self.saved_step = self.step
        return path

    def restore(self) -> None:
        folder = checkpoints.latest(self.run_dir)
        if folder is None:
            raise checkpoints.CheckpointError(f"resume: {self.run_dir} has no checkpoint to resume from")
        saved = checkpoints.read_config(folder)
        for key, value in self.checkpoint_config.items():
            if key != "train" and saved.get(key) != value:
                raise checkpoints.CheckpointError(
                    f"resume: {folder} was trained with another {key} ({saved.get(key)!r}, now {value!r})")
        self.model.load_state_dict(checkpoints.load_weights(folder, checkpoints.WEIGHTS))
        self.ema.load_state_dict(checkpoints.load_weights(folder, checkpoints.EMA))
        state = checkpoints.load_trainer_state(folder)
        self.optimizer.load_state_dict(state["optimizer"])
        self.step = self.saved_step = state["step"]
        if self.distributed.enabled:  # a stream per rank, from the step on (rank 0's saved one is not enough)
            self._seed_streams(self.step)
        else:
            torch.set_rng_state(state["torch_rng"])
            if state.get("cuda_rng") is not None and torch.cuda.is_available():
                torch.cuda.set_rng_state_all(state["cuda_rng"])
            self.rng.bit_generator.state = state["numpy_rng"]
        if self.distributed.is_main:
            self._truncate_metrics()
        self.distributed.barrier()

    def _metrics_path(self) -> str:
        return os.path.join(self.run_dir, "metrics.jsonl")

    def _truncate_metrics(self) -> None:
        """Drop log lines written after the checkpoint being resumed, so the log matches an uninterrupted run."""
        path = self._metrics_path()
        if not os.path.exists(path):
            return
        with open(path) as f:
            kept = [line for line in f if line.strip() and json.loads(line)["step"] <= self.step]
        with open(path + ".tmp", "w") as f:
            f.writelines(kept)
        os.replace(path + ".tmp", path)

    # --- the loop ---------------------------------------------------------------------------------------------------
    def _to_device(self, batch: dict) -> dict:
        return {k: torch.as_tensor(v).to(self.device) for k, v in batch.items()}

    def _ema_update(self) -> None:
        decay = min(self.config.ema_decay, (1 + self.step) / (10 + self.step))
        with torch.no_grad():
            for ema, live in zip(self.ema.parameters(), self.model.parameters()):
                ema.lerp_(live, 1 - decay)
            for ema, live in zip(self.ema.buffers(), self.model.buffers()):
                ema.copy_(live)

    def run(self) -> list[dict]:
        from tqdm import tqdm

        cfg, main = self.config, self.distributed.is_main
        os.makedirs(self.run_dir, exist_ok=True)
        if cfg.resume:
            self.restore()
        elif checkpoints.completed_steps(self.run_dir):
            raise checkpoints.CheckpointError(f"out: {self.run_dir} already holds a run; pass --resume to continue it "
                                              "or choose another --out")
        elif main:
            with open(os.path.join(self.run_dir, "run_config.json"), "w") as f:
                json.dump(self.checkpoint_config, f, indent=1)
        history: list[dict] = []
        bar = tqdm(total=cfg.steps, initial=self.step, unit="step", disable=not (cfg.progress and main),
                   dynamic_ncols=True, mininterval=1.0)
        started, samples = time.perf_counter(), 0
        self.model.train()
        with sigterm_requests_a_stop() as stop_requested:
            while self.step < cfg.steps:
                if self._everyone_stops(stop_requested[0]):
                    if self.step != self.saved_step:
                        self.save()
                    bar.close()
                    raise KeyboardInterrupt  # what Ctrl-C raises: the command says how to continue with --resume
                for group in self.optimizer.param_groups:
                    group["lr"] = learning_rate_at(self.step, cfg) * group["base_scale"]
                batch = self._to_device(self.sample_batch(self.rng, self.batch_per_rank))
                with torch.autocast(self.device.type, dtype=self.autocast, enabled=self.autocast is not None):
                    loss, logs = self.stepped(batch)
                finite = bool(torch.isfinite(loss))
                if self.distributed.enabled:  # every rank stops together
                    finite = self.distributed.mean({"finite": float(finite)})["finite"] == 1.0
                if not finite:
                    last = checkpoints.latest(self.run_dir)
                    raise TrainingError(f"loss is {loss.item()} at step {self.step}; stopped, the last good "
                                        f"checkpoint is {last or 'none (no checkpoint yet)'}")
                self.optimizer.zero_grad(set_to_none=True)
                loss.backward()
                grad_norm = torch.nn.utils.clip_grad_norm_(self.model.parameters(), cfg.grad_clip)
                self.optimizer.step()
                self._ema_update()
                self.step += 1
                samples += cfg.batch_size
                bar.update(1)
                if self.step % cfg.log_every == 0 or self.step == cfg.steps:
                    logs = self.distributed.mean(logs)  # the losses of the whole batch, on every rank
                    rate = samples / (time.perf_counter() - started)
                    record = {"step": self.step, **logs, "grad_norm": float(grad_norm),
                              "lr": self.optimizer.param_groups[-1]["lr"], "samples_per_s": rate}
                    history.append(record)
                    if main:
                        with open(self._metrics_path(), "a") as f:
                            f.write(json.dumps({k: v for k, v in record.items() if k != "samples_per_s"}) + "\n")
                    bar.set_postfix(loss=f"{logs['loss']:.4f}", samples_s=f"{rate:.0f}")
                if self.step % cfg.checkpoint_every == 0 or self.step == cfg.steps:
                    self.save()
        bar.close()
        return history

    def _everyone_stops(self, requested_here: bool) -> bool:
        """Whether any rank was asked to stop: all ranks stop at the same step, or one would wait in a collective
        for the others forever."""
        if not self.distributed.enabled:
            return requested_here
        return self.distributed.mean({"stop": float(requested_here)})["stop"] > 0


def train_config_record(config: TrainConfig) -> dict:
    return {k: v for k, v in asdict(config).items() if k not in ("resume", "progress", "threads")}


if __name__ == "__main__":  # torchrun --nproc-per-node N -m adaworld_robot.train train-lam|train-wm|adapt ...
    from adaworld_robot.cli import main as cli_main

    raise SystemExit(cli_main())
