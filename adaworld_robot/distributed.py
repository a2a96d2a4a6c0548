"""Data-parallel training under ``torchrun`` (DistributedDataParallel: gloo on CPU, NCCL on GPU).

``torchrun --nproc-per-node N -m adaworld_robot.train train-wm ...`` starts N copies of a training command; each reads
its rank from the environment torchrun sets, loads its shard of the demos (every N-th, from its rank on), draws
``batch_size / N`` clips a step from it, and DDP averages the gradients, so one step sees ``batch_size`` clips in all,
as one process does. Rank 0 alone writes checkpoints and metrics (losses averaged over the ranks). Without torchrun
(no ``WORLD_SIZE``) nothing here does anything.
"""
from __future__ import annotations

import os
from dataclasses import dataclass

import torch
import torch.distributed as dist


@dataclass(frozen=True)
class Distributed:
    rank: int = 0
    world_size: int = 1
    local_rank: int = 0

    @classmethod
    def from_environment(cls) -> "Distributed":
        return cls(int(os.environ.get("RANK", 0)), int(os.environ.get("WORLD_SIZE", 1)),
                   int(os.environ.get("LOCAL_RANK", 0)))

    @property
    def enabled(self) -> bool:
        return self.world_size > 1

    @property
    def is_main(self) -> bool:
        return self.rank == 0

    @property
    def shard(self) -> tuple[int, int]:
        """(this rank, ranks): the slice of the demos this process loads."""
        return self.rank, self.world_size

    def device(self) -> torch.device:
        if torch.cuda.is_available():
            return torch.device("cuda", self.local_rank)
        return torch.device("cpu")

    def init(self) -> None:
        """Join the process group torchrun set up (once per process)."""
        if self.enabled and not dist.is_initialized():
            dist.init_process_group("nccl" if torch.cuda.is_available() else "gloo")

    def per_rank_batch(self, batch_size: int) -> int:
        if batch_size % self.world_size:
            raise ValueError(f"batch_size: {batch_size} clips do not split evenly over {self.world_size} processes")
        return batch_size // self.world_size

    def mean(self, values: dict[str, float]) -> dict[str, float]:
        """Each value averaged over the ranks (the same on every rank)."""
        if not self.enabled:
            return values
        keys = sorted(values)
        tensor = torch.tensor([float(values[k]) for k in keys], dtype=torch.float64)
        dist.all_reduce(tensor)
        return {k: float(v) / self.world_size for k, v in zip(keys, tensor.tolist())}

    def barrier(self) -> None:
        if self.enabled:
            dist.barrier()
