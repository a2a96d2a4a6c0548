"""World-model speed on this machine: planning-sampler frames/s at batch 200, and training samples/s, per backbone.

Target: ≥ 1,000 predicted frames/s at batch 200 with the planning sampler (one MPPI call of 200 × 10 frames ≤ 2 s).

    .venv/bin/python benchmarks/bench_world_model.py [--batch 200] [--horizon 10] [--compile]
"""
from __future__ import annotations

import argparse
import time

import torch

from adaworld_robot.lam import LAMConfig, LatentActionModel
from adaworld_robot.train import cpu_has_bf16
from adaworld_robot.world_model import BACKBONES, WorldModel, WorldModelConfig, parameter_count


def planning_rate(model, batch, horizon, steps, dtype, compiled) -> float:
    context = torch.randint(0, 256, (batch, 2, 64, 64, 3), dtype=torch.uint8)
    actions = torch.randn(batch, horizon, model.config.action_dim)
    runner = model
    if compiled:
        model.denoiser = torch.compile(model.denoiser, dynamic=False)
    with torch.autocast("cpu", dtype=torch.bfloat16, enabled=dtype == "bf16"):
        runner.rollout(context, actions[:, :2], steps)  # warm-up (and compilation)
        started = time.perf_counter()
        runner.rollout(context, actions, steps)
        seconds = time.perf_counter() - started
    return batch * horizon / seconds


def training_rate(model, batch, dtype, iterations=5) -> float:
    optimizer = torch.optim.AdamW(model.parameters(), 1e-4)
    if isinstance(model, LatentActionModel):
        data = {"frames": torch.randint(0, 256, (batch, 2, 64, 64, 3), dtype=torch.uint8)}
    else:
        data = {"frames": torch.randint(0, 256, (batch, model.config.memory + 1, 64, 64, 3), dtype=torch.uint8),
                "actions": torch.randn(batch, model.config.action_dim)}
    model.train()
    for i in range(iterations + 1):
        if i == 1:
            started = time.perf_counter()
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=dtype == "bf16"):
            loss, _ = model(data)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    return batch * iterations / (time.perf_counter() - started)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--batch", type=int, default=200)
    parser.add_argument("--horizon", type=int, default=10)
    parser.add_argument("--compile", action="store_true", help="also measure torch.compile")
    parser.add_argument("--dim", type=int, default=WorldModelConfig.dim)
    parser.add_argument("--blocks", type=int, default=WorldModelConfig.blocks)
    parser.add_argument("--patch-size", type=int, default=WorldModelConfig.patch_size)
    parser.add_argument("--backbones", nargs="+", default=list(BACKBONES), choices=BACKBONES)
    parser.add_argument("--steps", type=int, nargs="+", default=[1, 2, 3], help="sampling steps to measure")
    parser.add_argument("--no-training", action="store_true", help="skip the training-throughput table")
    args = parser.parse_args()
    dtypes = ["fp32", "bf16"] if cpu_has_bf16() else ["fp32"]
    rows = []
    for backbone in args.backbones:
        config = WorldModelConfig(backbone=backbone, dim=args.dim, blocks=args.blocks, patch_size=args.patch_size)
        for dtype in dtypes:
            for compiled in ([False, True] if args.compile else [False]):
                for steps in args.steps:
                    model = WorldModel(config).eval()
                    rate = planning_rate(model, args.batch, args.horizon, steps, dtype, compiled)
                    rows.append((backbone, dtype, "yes" if compiled else "no", steps, rate,
                                 args.batch * 10 / rate, parameter_count(model) / 1e6))
                    print(*rows[-1], flush=True)
    print(f"\nplanning sampler, batch {args.batch}, world model dim {args.dim}, {args.blocks} blocks, "
          f"{args.patch_size}x{args.patch_size} patches, "
          f"torch threads {torch.get_num_threads()}")
    print(f"{'backbone':15s} {'dtype':5s} {'compile':7s} {'steps':>5s} {'frames/s':>9s} {'200x10 call s':>13s} "
          f"{'params M':>8s}")
    for backbone, dtype, compiled, steps, rate, call, params in rows:
        print(f"{backbone:15s} {dtype:5s} {compiled:7s} {steps:5d} {rate:9.0f} {call:13.2f} {params:8.2f}")
    if args.no_training:
        return
    print(f"\ntraining throughput, batch 32")
    for name, model in [("lam", LatentActionModel(LAMConfig())),
                        *[(f"world model {b}", WorldModel(WorldModelConfig(backbone=b, dim=args.dim, blocks=args.blocks,
                                                                           patch_size=args.patch_size)))
                          for b in args.backbones]]:
        for dtype in dtypes:
            print(f"{name:26s} {dtype:5s} {training_rate(model, 32, dtype):8.1f} samples/s", flush=True)


if __name__ == "__main__":
    main()
