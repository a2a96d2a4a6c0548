"""World model conditioned on a 32-d action (the paper's "Action-Aware Pretraining", at 64×64 on a CPU budget).

Next-frame prediction by EDM denoising from a memory of 1..K history frames (random length in training, given to the
model), with noise augmentation of the history, and autoregressive rollout by appending predictions to the memory.
Planning samples in 1-3 Euler steps. The denoiser is a small transformer on 8×8 patches (``stacked`` backbone by
default, ``spatiotemporal`` as the alternative), conditioned through AdaLN; it denoises the next frame's change from
the last history frame (``predict_change``).

Invariants: ``rollout`` takes context frames as uint8 or in [0, 1] and returns N frames in [0, 1] for N actions, frame
i following action i; the same generator state gives the same rollout. Deviations from the paper (backbone, predicted
change, noise levels, position scale, action tokens) and the measurements behind them: docs/decisions/models.md.
"""
from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from adaworld_robot.layers import SpatialBlock, SpatioTemporalBlock, patchify, sinusoidal_position_embedding_2d, \
    timestep_embedding, unpatchify
from adaworld_robot.lam import to_unit_range

BACKBONES = ("stacked", "spatiotemporal")
AUGMENTATION_LEVELS = tuple(round(0.1 * i, 1) for i in range(8))  # 0.0 .. 0.7


@dataclass(frozen=True)
class WorldModelConfig:
    image_size: int = 64
    patch_size: int = 8
    dim: int = 128
    heads: int = 4
    blocks: int = 6
    memory: int = 4  # K: history frames the model sees
    action_dim: int = 32  # the latent action interface
    backbone: str = "stacked"
    predict_change: bool = True  # denoise the change from the last history frame (a deviation, see above)
    position_scale: float = 0.02
    action_tokens: bool = True  # the action also added to every patch token, not only through AdaLN (see above)
    sigma_data: float = 0.15  # the denoised target's spread: 0.15 for the change, ~0.5 for whole frames
    train_log_sigma_mean: float = 0.5  # training noise levels: ln σ ~ N(mean, std²); see the module docstring
    train_log_sigma_std: float = 1.2
    sigma_min: float = 2e-3
    sigma_max: float = 5.0
    rho: float = 7.0
    sampling_steps: int = 2
    inference_augmentation: float = 0.1  # the paper conditions on 0.1 at inference without adding noise

    @property
    def grid(self) -> int:
        return self.image_size // self.patch_size

    @property
    def patch_dim(self) -> int:
        return self.patch_size * self.patch_size * 3


def build_sigmas(steps: int, sigma_min: float, sigma_max: float, rho: float) -> torch.Tensor:
    """Karras et al.'s noise levels from sigma_max down to sigma_min (steps values), then 0."""
    ramp = torch.linspace(0, 1, steps) if steps > 1 else torch.zeros(1)
    sigmas = (sigma_max ** (1 / rho) + ramp * (sigma_min ** (1 / rho) - sigma_max ** (1 / rho))) ** rho
    return torch.cat([sigmas, torch.zeros(1)])


class Denoiser(nn.Module):
    """F(c_in·x_σ, memory, condition) -> the network output that EDM's preconditioning turns into x̂0."""

    def __init__(self, config: WorldModelConfig):
        super().__init__()
        c = config
        self.config = c
        frames_per_token = c.memory + 1 if c.backbone == "stacked" else 1
        self.patch_embed = nn.Linear(frames_per_token * c.patch_dim, c.dim)
        self.register_buffer("position", c.position_scale * sinusoidal_position_embedding_2d(c.grid, c.dim),
                             persistent=False)
        condition_dim = c.dim
        self.condition = nn.Sequential(nn.Linear(4 * c.dim, condition_dim), nn.SiLU(), nn.Linear(condition_dim, condition_dim))
        self.action_embed = nn.Linear(c.action_dim, c.dim)
        self.action_token_embed = nn.Linear(c.action_dim, c.dim) if c.action_tokens else None
        block = SpatialBlock if c.backbone == "stacked" else SpatioTemporalBlock
        self.blocks = nn.ModuleList(block(c.dim, c.heads, condition_dim) for _ in range(c.blocks))
        self.norm = nn.LayerNorm(c.dim)
        self.head = nn.Linear(c.dim, c.patch_dim)
        nn.init.zeros_(self.head.weight)
        nn.init.zeros_(self.head.bias)

    def forward(self, noisy: torch.Tensor, memory: torch.Tensor, c_noise: torch.Tensor, augmentation: torch.Tensor,
                memory_length: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """noisy: (B, H, W, 3); memory: (B, K, H, W, 3), oldest first, unused slots zero; c_noise, augmentation,
        memory_length: (B,); action: (B, action_dim) -> (B, H, W, 3)."""
        c = self.config
        d = c.dim
        condition = self.condition(torch.cat([timestep_embedding(c_noise * 250.0, d),
                                              timestep_embedding(augmentation * 100.0, d),
                                              timestep_embedding(memory_length.float(), d),
                                              self.action_embed(action)], dim=1))
        frames = torch.cat([memory, noisy[:, None]], dim=1)  # B K+1 H W C
        patches = patchify(frames, c.patch_size)  # B K+1 N P
        on_tokens = 0.0 if self.action_token_embed is None else self.action_token_embed(action)[:, None]  # B 1 D
        if c.backbone == "stacked":
            x = self.patch_embed(patches.permute(0, 2, 1, 3).flatten(2)) + self.position + on_tokens  # B N D
            for block in self.blocks:
                x = block(x, condition)
            out = self.head(self.norm(x))[:, None]  # B 1 N P
        else:
            x = self.patch_embed(patches) + self.position  # B K+1 N D
            if self.action_token_embed is not None:
                x = x + on_tokens[:, None]
            for block in self.blocks:
                x = block(x, condition)
            out = self.head(self.norm(x[:, -1:]))  # the noisy frame's tokens: B 1 N P
        return unpatchify(out, c.patch_size, c.image_size, c.image_size)[:, 0]


class WorldModel(nn.Module):
    def __init__(self, config: WorldModelConfig | None = None):
        super().__init__()
        self.config = config or WorldModelConfig()
        if self.config.backbone not in BACKBONES:
            raise ValueError(f"unknown backbone {self.config.backbone!r}; valid choices: {', '.join(BACKBONES)}")
        self.denoiser = Denoiser(self.config)

    # --- EDM ---------------------------------------------------------------------------------------------------------
    def denoise(self, noisy, sigma, memory, augmentation, memory_length, action) -> torch.Tensor:
        """x̂0 = c_skip·x_σ + c_out·F(c_in·x_σ, …), all frames in [-1, 1]."""
        sd = self.config.sigma_data
        s = sigma[:, None, None, None]
        c_in = 1 / torch.sqrt(s**2 + sd**2)
        c_skip = sd**2 / (s**2 + sd**2)
        c_out = s * sd / torch.sqrt(s**2 + sd**2)
        c_noise = sigma.log() / 4
        return c_skip * noisy + c_out * self.denoiser(c_in * noisy, memory, c_noise, augmentation, memory_length, action)

    @staticmethod
    def memory_from_history(history: torch.Tensor, memory: int) -> tuple[torch.Tensor, torch.Tensor]:
        """The last K frames of history (B, T, H, W, 3) in [-1, 1], left-padded with zeros, and their count (B,)."""
        b, t = history.shape[:2]
        kept = history[:, -memory:]
        pad = memory - kept.shape[1]
        if pad > 0:
            kept = torch.cat([kept.new_zeros(b, pad, *kept.shape[2:]), kept], dim=1)
        return kept, torch.full((b,), min(t, memory), device=history.device)

    def forward(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, dict[str, float]]:
        """batch['frames']: (B, K+1, H, W, 3) uint8 clips, the last frame the one to predict; batch['actions']:
        (B, action_dim), the condition between the last two frames. Random memory length 1..K, random history noise."""
        c = self.config
        frames = to_unit_range(batch["frames"]) * 2 - 1
        b = frames.shape[0]
        history, target = frames[:, :-1], frames[:, -1]
        if c.predict_change:
            target = target - history[:, -1]
        device = frames.device
        lengths = torch.randint(1, c.memory + 1, (b,), device=device)
        slots = torch.arange(c.memory, device=device)[None]
        visible = (slots >= c.memory - lengths[:, None]).float()[:, :, None, None, None]  # B K 1 1 1
        levels = torch.tensor(AUGMENTATION_LEVELS, device=device)[torch.randint(len(AUGMENTATION_LEVELS), (b,), device=device)]
        memory = (history + levels[:, None, None, None, None] * torch.randn_like(history)) * visible
        sigma = (torch.randn(b, device=device) * c.train_log_sigma_std + c.train_log_sigma_mean).exp()
        noisy = target + sigma[:, None, None, None] * torch.randn_like(target)
        x0 = self.denoise(noisy, sigma, memory, levels, lengths, batch["actions"])
        weight = (sigma**2 + c.sigma_data**2) / (sigma * c.sigma_data) ** 2  # EDM's loss weighting λ(σ)
        per_sample = (x0 - target).pow(2).flatten(1).mean(dim=1)
        loss = (weight * per_sample).mean()
        return loss, {"loss": loss.item(), "x0_mse": per_sample.mean().item()}

    # --- sampling ----------------------------------------------------------------------------------------------------
    @torch.no_grad()
    def predict_next(self, history: torch.Tensor, action: torch.Tensor, steps: int | None = None,
                     generator: torch.Generator | None = None) -> torch.Tensor:
        """history: (B, T, H, W, 3) in [-1, 1]; action: (B, action_dim) -> next frame (B, H, W, 3) in [-1, 1]."""
        c = self.config
        b = history.shape[0]
        memory, lengths = self.memory_from_history(history, c.memory)
        augmentation = torch.full((b,), c.inference_augmentation, device=history.device)
        sigmas = build_sigmas(steps or c.sampling_steps, c.sigma_min, c.sigma_max, c.rho).to(history.device)
        x = torch.randn(history.shape[:1] + history.shape[2:], device=history.device, generator=generator,
                        dtype=history.dtype) * sigmas[0]
        for sigma, next_sigma in zip(sigmas[:-1], sigmas[1:]):
            x0 = self.denoise(x, sigma.expand(b), memory, augmentation, lengths, action)
            x = x0 + (x - x0) * (next_sigma / sigma)  # Euler step of the probability-flow ODE
        if c.predict_change:
            x = x + history[:, -1]
        return x.clamp(-1, 1)

    @torch.no_grad()
    def rollout(self, context: torch.Tensor, actions: torch.Tensor, steps: int | None = None,
                generator: torch.Generator | None = None) -> torch.Tensor:
        """Autoregressive prediction: context (B, T0, H, W, 3) uint8 or [0, 1], actions (B, N, action_dim) ->
        (B, N, H, W, 3) in [0, 1], frame i following action i."""
        history = to_unit_range(context) * 2 - 1
        predicted = []
        for i in range(actions.shape[1]):
            frame = self.predict_next(history, actions[:, i], steps, generator)
            predicted.append(frame)
            history = torch.cat([history[:, -(self.config.memory - 1):], frame[:, None]], dim=1) \
                if self.config.memory > 1 else frame[:, None]
        return (torch.stack(predicted, dim=1) + 1) / 2


def parameter_count(module: nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())


__all__ = ["BACKBONES", "WorldModel", "WorldModelConfig", "build_sigmas", "parameter_count"]
