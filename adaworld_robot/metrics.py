"""Image-prediction metrics on frames in [0, 1], (B, H, W, C): PSNR and SSIM per sample."""
from __future__ import annotations

import torch
from torch.nn import functional as F


def psnr(prediction: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Per-sample PSNR in dB: (B, H, W, C) -> (B,)."""
    mse = (prediction - target).pow(2).flatten(1).mean(dim=1).clamp_min(1e-10)
    return 10 * torch.log10(1.0 / mse)


def _gaussian_window(size: int = 11, sigma: float = 1.5) -> torch.Tensor:
    x = torch.arange(size, dtype=torch.float32) - (size - 1) / 2
    g = torch.exp(-x ** 2 / (2 * sigma ** 2))
    g = g / g.sum()
    return g[:, None] * g[None, :]


def ssim(prediction: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Per-sample SSIM (Wang et al. 2004: 11×11 Gaussian window, σ 1.5, K1 0.01, K2 0.03, valid region, mean over
    channels): (B, H, W, C) -> (B,)."""
    x, y = prediction.permute(0, 3, 1, 2).float(), target.permute(0, 3, 1, 2).float()  # B C H W
    channels = x.shape[1]
    window = _gaussian_window().to(x)[None, None].expand(channels, 1, -1, -1)
    blur = lambda image: F.conv2d(image, window, groups=channels)  # noqa: E731
    mu_x, mu_y = blur(x), blur(y)
    var_x, var_y = blur(x * x) - mu_x ** 2, blur(y * y) - mu_y ** 2
    covariance = blur(x * y) - mu_x * mu_y
    c1, c2 = 0.01 ** 2, 0.03 ** 2
    index = ((2 * mu_x * mu_y + c1) * (2 * covariance + c2)) / ((mu_x ** 2 + mu_y ** 2 + c1) * (var_x + var_y + c2))
    return index.flatten(1).mean(dim=1)
