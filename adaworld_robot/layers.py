"""Transformer building blocks shared by the latent action autoencoder and the world model."""
from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn


def patchify(frames: torch.Tensor, patch: int) -> torch.Tensor:
    """(B, T, H, W, C) -> (B, T, N, patch*patch*C), patches in row-major order."""
    b, t, h, w, c = frames.shape
    x = frames.reshape(b, t, h // patch, patch, w // patch, patch, c)  # B T h p w p C
    x = x.permute(0, 1, 2, 4, 3, 5, 6)  # B T h w p p C
    return x.reshape(b, t, (h // patch) * (w // patch), patch * patch * c)


def unpatchify(patches: torch.Tensor, patch: int, height: int, width: int) -> torch.Tensor:
    """(B, T, N, patch*patch*C) -> (B, T, H, W, C)."""
    b, t, n, d = patches.shape
    c = d // (patch * patch)
    x = patches.reshape(b, t, height // patch, width // patch, patch, patch, c)  # B T h w p p C
    x = x.permute(0, 1, 2, 4, 3, 5, 6)  # B T h p w p C
    return x.reshape(b, t, height, width, c)


def sinusoidal_position_embedding_2d(grid: int, dim: int) -> torch.Tensor:
    """(grid*grid, dim) fixed sin/cos embedding of patch rows and columns (half the channels each)."""
    quarter = dim // 4
    frequencies = 1.0 / (10000 ** (torch.arange(quarter, dtype=torch.float32) / quarter))
    coordinates = torch.arange(grid, dtype=torch.float32)
    angles = coordinates[:, None] * frequencies[None]  # grid, quarter
    axis = torch.cat([angles.sin(), angles.cos()], dim=1)  # grid, dim/2
    rows = axis[:, None, :].expand(grid, grid, dim // 2)
    cols = axis[None, :, :].expand(grid, grid, dim // 2)
    return torch.cat([rows, cols], dim=-1).reshape(grid * grid, dim)


def timestep_embedding(values: torch.Tensor, dim: int) -> torch.Tensor:
    """(B,) scalars -> (B, dim) sin/cos features (noise levels, augmentation levels, memory lengths)."""
    half = dim // 2
    frequencies = torch.exp(-math.log(10000.0) * torch.arange(half, device=values.device) / half)
    angles = values.float()[:, None] * frequencies[None]
    return torch.cat([angles.sin(), angles.cos()], dim=1)


def apply_rotary(x: torch.Tensor, positions: torch.Tensor) -> torch.Tensor:
    """Rotary position embedding over the last dim of x (..., L, D) at integer positions (L,)."""
    d = x.shape[-1]
    half = d // 2
    frequencies = 1.0 / (10000 ** (torch.arange(half, device=x.device, dtype=torch.float32) / half))
    angles = positions.float()[:, None] * frequencies[None]  # L, half
    cos, sin = angles.cos().to(x.dtype), angles.sin().to(x.dtype)
    x1, x2 = x[..., :half], x[..., half:]
    return torch.cat([x1 * cos - x2 * sin, x1 * sin + x2 * cos], dim=-1)


class Attention(nn.Module):
    def __init__(self, dim: int, heads: int, rotary: bool = False, causal: bool = False):
        super().__init__()
        self.heads, self.rotary, self.causal = heads, rotary, causal
        self.qkv = nn.Linear(dim, 3 * dim)
        self.out = nn.Linear(dim, dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """x: (S, L, D) — S independent sequences of L tokens."""
        s, l, d = x.shape
        q, k, v = self.qkv(x).reshape(s, l, 3, self.heads, d // self.heads).permute(2, 0, 3, 1, 4)  # 3 S H L Dh
        if self.rotary:
            positions = torch.arange(l, device=x.device)
            q, k = apply_rotary(q, positions), apply_rotary(k, positions)
        y = F.scaled_dot_product_attention(q, k, v, is_causal=self.causal)  # S H L Dh
        return self.out(y.transpose(1, 2).reshape(s, l, d))


class FeedForward(nn.Sequential):
    """Exact (erf) GELU: on an AVX2 CPU (AMD EPYC) torch's tanh approximation took 3x as long (23 vs 7.5 ms on
    12,800 x 512), 17 % of a planning call; checkpoints trained with the approximation predict the same frames with
    either (96 dB apart)."""

    def __init__(self, dim: int, ratio: int = 4):
        super().__init__(nn.Linear(dim, ratio * dim), nn.GELU(), nn.Linear(ratio * dim, dim))


class SpatioTemporalBlock(nn.Module):
    """Spatial attention within each frame, causal temporal attention (rotary) across frames at the same position,
    then a feed-forward network (Genie's ST-transformer block); optional AdaLN conditioning on a vector."""

    def __init__(self, dim: int, heads: int, condition_dim: int = 0):
        super().__init__()
        self.spatial_norm, self.temporal_norm, self.ff_norm = (nn.LayerNorm(dim, elementwise_affine=not condition_dim)
                                                               for _ in range(3))
        self.spatial = Attention(dim, heads)
        self.temporal = Attention(dim, heads, rotary=True, causal=True)
        self.ff = FeedForward(dim)
        self.modulation = nn.Linear(condition_dim, 9 * dim) if condition_dim else None
        if self.modulation is not None:
            nn.init.zeros_(self.modulation.weight)
            nn.init.zeros_(self.modulation.bias)

    def forward(self, x: torch.Tensor, condition: torch.Tensor | None = None) -> torch.Tensor:
        """x: (B, T, N, D); condition: (B, C) or None."""
        b, t, n, d = x.shape
        if self.modulation is not None:
            shift_s, scale_s, gate_s, shift_t, scale_t, gate_t, shift_f, scale_f, gate_f = (
                self.modulation(condition)[:, None, None, :].chunk(9, dim=-1))  # 9 × (B, 1, 1, D)
            gate_s, gate_t, gate_f = 1 + gate_s, 1 + gate_t, 1 + gate_f
        else:
            shift_s = scale_s = shift_t = scale_t = shift_f = scale_f = 0.0
            gate_s = gate_t = gate_f = 1.0
        h = self.spatial_norm(x) * (1 + scale_s) + shift_s
        x = x + gate_s * self.spatial(h.reshape(b * t, n, d)).reshape(b, t, n, d)
        h = self.temporal_norm(x) * (1 + scale_t) + shift_t
        h = h.permute(0, 2, 1, 3).reshape(b * n, t, d)  # sequences over time at each position
        x = x + gate_t * self.temporal(h).reshape(b, n, t, d).permute(0, 2, 1, 3)
        h = self.ff_norm(x) * (1 + scale_f) + shift_f
        return x + gate_f * self.ff(h)


class SpatialBlock(nn.Module):
    """Attention within one frame and a feed-forward network; optional AdaLN conditioning on a vector."""

    def __init__(self, dim: int, heads: int, condition_dim: int = 0):
        super().__init__()
        self.attention_norm = nn.LayerNorm(dim, elementwise_affine=not condition_dim)
        self.ff_norm = nn.LayerNorm(dim, elementwise_affine=not condition_dim)
        self.attention = Attention(dim, heads)
        self.ff = FeedForward(dim)
        self.modulation = nn.Linear(condition_dim, 6 * dim) if condition_dim else None
        if self.modulation is not None:
            nn.init.zeros_(self.modulation.weight)
            nn.init.zeros_(self.modulation.bias)

    def forward(self, x: torch.Tensor, condition: torch.Tensor | None = None) -> torch.Tensor:
        """x: (B, N, D); condition: (B, C) or None."""
        if self.modulation is None:
            x = x + self.attention(self.attention_norm(x))
            return x + self.ff(self.ff_norm(x))
        shift_a, scale_a, gate_a, shift_f, scale_f, gate_f = self.modulation(condition)[:, None, :].chunk(6, dim=-1)
        x = x + (1 + gate_a) * self.attention(self.attention_norm(x) * (1 + scale_a) + shift_a)
        return x + (1 + gate_f) * self.ff(self.ff_norm(x) * (1 + scale_f) + shift_f)
