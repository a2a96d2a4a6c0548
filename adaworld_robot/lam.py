"""Latent action autoencoder (the paper's "Latent Action Autoencoder", at 64×64).

Encoder: two consecutive frames as 8×8 patches with a learnable action token per frame, L spatiotemporal blocks; the
second frame's token gives μ and log σ of a 32-d latent action. Decoder: a spatial transformer predicting frame t+1
in pixels from frame t's patches and the latent. β-VAE objective (reconstruction + β·KL, β = 2e-4, the paper's).
``discrete=True`` swaps the Gaussian for an 8-code VQ codebook (the paper's discrete condition), with dead codes
restarted in training and a warm-up as the continuous model while the codebook follows the encodings.

Invariants: ``infer`` gives one latent per consecutive frame pair (μ, or its code), of the configured dimension for
either variant.
Deviations from the paper (``difference_input``, ``position_scale``, the discrete warm-up) and the measurements
behind them: docs/decisions/models.md.
"""
from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from adaworld_robot.layers import SpatialBlock, SpatioTemporalBlock, patchify, sinusoidal_position_embedding_2d, \
    unpatchify
from adaworld_robot.metrics import psnr


@dataclass(frozen=True)
class LAMConfig:
    image_size: int = 64
    patch_size: int = 8
    dim: int = 128
    heads: int = 4
    encoder_blocks: int = 4
    decoder_blocks: int = 4
    latent_dim: int = 32
    beta: float = 2e-4
    discrete: bool = False
    codebook_size: int = 8
    commitment: float = 0.25
    dead_code_share: float = 0.01  # discrete: restart a code used by less than this share of recent clips
    code_usage_decay: float = 0.99  # ... its share an exponential average over training batches
    # discrete, deviation (see the module docstring): train as the continuous model for this many steps while the
    # codebook follows the encodings as online k-means, then quantize; and weigh the VQ loss by this
    discrete_warmup_steps: int = 1500  # half the recipe's 3,000 steps
    codebook_follow_decay: float = 0.95  # the online k-means: each code's exponential average of its encodings
    vq_weight: float = 0.1
    difference_input: bool = True  # deviation: see the module docstring
    position_scale: float = 0.02  # deviation: see the module docstring

    @property
    def grid(self) -> int:
        return self.image_size // self.patch_size

    @property
    def patch_dim(self) -> int:
        return self.patch_size * self.patch_size * 3


def to_unit_range(frames: torch.Tensor) -> torch.Tensor:
    """uint8 (…, H, W, 3) frames -> float in [0, 1]; float input is taken as already in [0, 1]."""
    return frames.float() / 255.0 if frames.dtype == torch.uint8 else frames.float()


class LatentActionEncoder(nn.Module):
    def __init__(self, config: LAMConfig):
        super().__init__()
        c = config
        self.config = c
        self.patch_embed = nn.Linear(c.patch_dim, c.dim)
        self.difference_embed = nn.Linear(c.patch_dim, c.dim) if c.difference_input else None
        self.register_buffer("position", c.position_scale * sinusoidal_position_embedding_2d(c.grid, c.dim),
                             persistent=False)
        self.action_tokens = nn.Parameter(torch.zeros(2, c.dim))  # one learnable token per frame
        nn.init.normal_(self.action_tokens, std=0.02)
        self.blocks = nn.ModuleList(SpatioTemporalBlock(c.dim, c.heads) for _ in range(c.encoder_blocks))
        self.norm = nn.LayerNorm(c.dim)
        self.head = nn.Linear(c.dim, 2 * c.latent_dim)

    def forward(self, pair: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """pair: (B, 2, H, W, 3) in [0, 1] -> μ, log σ: (B, latent_dim) each."""
        b, patch = pair.shape[0], self.config.patch_size
        x = self.patch_embed(patchify(pair, patch)) + self.position  # B 2 N D
        if self.difference_embed is not None:  # the second frame's tokens also see what changed
            change = self.difference_embed(patchify((pair[:, 1] - pair[:, 0])[:, None], patch))  # B 1 N D
            x = torch.cat([x[:, :1], x[:, 1:] + change], dim=1)
        tokens = self.action_tokens[None, :, None, :].expand(b, 2, 1, -1)  # B 2 1 D
        x = torch.cat([tokens, x], dim=2)  # B 2 N+1 D
        for block in self.blocks:
            x = block(x)
        mu, log_sigma = self.head(self.norm(x[:, 1, 0])).chunk(2, dim=-1)  # the second frame's action token
        return mu, log_sigma.clamp(-10.0, 5.0)


class LatentActionDecoder(nn.Module):
    def __init__(self, config: LAMConfig):
        super().__init__()
        c = config
        self.config = c
        self.patch_embed = nn.Linear(c.patch_dim, c.dim)
        self.register_buffer("position", c.position_scale * sinusoidal_position_embedding_2d(c.grid, c.dim),
                             persistent=False)
        self.action_embed = nn.Linear(c.latent_dim, c.dim)
        self.blocks = nn.ModuleList(SpatialBlock(c.dim, c.heads) for _ in range(c.decoder_blocks))
        self.norm = nn.LayerNorm(c.dim)
        self.head = nn.Linear(c.dim, c.patch_dim)
        # Zero-initialised residual: the decoder starts as "copy frame t" (on the pretraining corpus, a random head
        # left it below the copy baseline for 500+ steps, 24.2 vs 25.4 dB, with the latent unused: ΔPSNR 0.02 dB).
        nn.init.zeros_(self.head.weight)
        nn.init.zeros_(self.head.bias)

    def forward(self, frame: torch.Tensor, latent_action: torch.Tensor) -> torch.Tensor:
        """frame: (B, H, W, 3) in [0, 1], latent_action: (B, latent_dim) -> predicted next frame (B, H, W, 3)."""
        c = self.config
        x = self.patch_embed(patchify(frame[:, None], c.patch_size)[:, 0]) + self.position  # B N D
        action = self.action_embed(latent_action)[:, None]  # B 1 D
        x = torch.cat([action, x + action], dim=1)  # the action as a token and added to every patch
        for block in self.blocks:
            x = block(x)
        patches = self.head(self.norm(x[:, 1:]))  # B N patch_dim
        residual = unpatchify(patches[:, None], c.patch_size, c.image_size, c.image_size)[:, 0]
        return frame + residual  # predict the change from frame t: most pixels do not move


class LatentActionModel(nn.Module):
    def __init__(self, config: LAMConfig | None = None):
        super().__init__()
        self.config = config or LAMConfig()
        self.encoder = LatentActionEncoder(self.config)
        self.decoder = LatentActionDecoder(self.config)
        if self.config.discrete:
            self.codebook = nn.Parameter(torch.randn(self.config.codebook_size, self.config.latent_dim) * 0.5)
            size = self.config.codebook_size
            self.register_buffer("code_usage", torch.full((size,), 1.0 / size))  # each code's recent share
            self.register_buffer("training_steps", torch.zeros((), dtype=torch.long))  # the warm-up's clock

    def quantize(self, mu: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Nearest code (straight-through gradient), its index, and the VQ loss (codebook + commitment)."""
        distances = torch.cdist(mu, self.codebook)  # B K
        index = distances.argmin(dim=1)
        code = self.codebook[index]
        loss = F.mse_loss(code, mu.detach()) + self.config.commitment * F.mse_loss(mu, code.detach())
        return mu + (code - mu).detach(), index, loss

    @torch.no_grad()
    def follow_encodings(self, mu: torch.Tensor, first_step: bool) -> torch.Tensor:
        """One online k-means step of the codebook towards this batch's encodings (the discrete warm-up); returns
        each encoding's nearest code."""
        if first_step:  # codes onto encodings (N(0, 0.5²) draws lie far off)
            picks = torch.randperm(len(mu), device=mu.device)[:self.config.codebook_size]
            picks = picks[torch.arange(self.config.codebook_size, device=mu.device) % len(picks)]
            self.codebook.data.copy_(mu[picks].detach().to(self.codebook.dtype))
        distances = torch.cdist(mu, self.codebook)
        index = distances.argmin(dim=1)
        counts = torch.bincount(index, minlength=self.config.codebook_size).to(mu.dtype)
        sums = torch.zeros_like(self.codebook).index_add_(0, index, mu.detach().to(self.codebook.dtype))
        used = counts > 0
        decay = self.config.codebook_follow_decay
        self.codebook.data[used] = decay * self.codebook.data[used] + (1 - decay) * sums[used] / counts[used, None]
        # A code no encoding of the batch chose moves onto the encodings its nearest codes fit worst (as
        # k-means++ seeds): the encodings spread out as the encoder learns, and one code would take them all.
        unused = (~used).nonzero().flatten()
        if len(unused):
            worst = distances.min(dim=1).values.argsort(descending=True)[:len(unused)]
            self.codebook.data[unused[:len(worst)]] = mu[worst].detach().to(self.codebook.dtype)
        return index

    @torch.no_grad()
    def restart_dead_codes(self, mu: torch.Tensor, index: torch.Tensor) -> None:
        """Track each code's share of the batches; move the codes below ``dead_code_share`` onto random encodings
        of this batch. Under torch.distributed rank 0's codebook is then everyone's, so the ranks stay one model."""
        share = torch.bincount(index, minlength=self.config.codebook_size).float() / len(index)
        self.code_usage.mul_(self.config.code_usage_decay).add_(share, alpha=1 - self.config.code_usage_decay)
        dead = (self.code_usage < self.config.dead_code_share).nonzero().flatten()
        if len(dead):
            picks = torch.randint(len(mu), (len(dead),), device=mu.device)
            self.codebook.data[dead] = mu[picks].detach().to(self.codebook.dtype)
            self.code_usage[dead] = 1.0 / self.config.codebook_size
        if torch.distributed.is_available() and torch.distributed.is_initialized():
            torch.distributed.broadcast(self.codebook.data, 0)
            torch.distributed.broadcast(self.code_usage, 0)

    @torch.no_grad()
    def infer(self, frames: torch.Tensor) -> torch.Tensor:
        """Latent actions between consecutive frames: (B, T, H, W, 3) -> (B, T-1, latent_dim), μ (or its code)."""
        x = to_unit_range(frames)
        b, t = x.shape[:2]
        pairs = torch.stack([x[:, :-1], x[:, 1:]], dim=2).reshape(b * (t - 1), 2, *x.shape[2:])  # B(T-1) 2 H W C
        mu, _ = self.encoder(pairs)
        if self.config.discrete:
            mu = self.codebook[self.quantize(mu)[1]]
        return mu.reshape(b, t - 1, -1)

    def forward(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, dict[str, float]]:
        """batch['frames']: (B, 2, H, W, 3) uint8 or [0, 1] -> (loss, logs). Reparameterised sample in training,
        μ otherwise."""
        x = to_unit_range(batch["frames"])
        mu, log_sigma = self.encoder(x)
        step = int(self.training_steps) if self.config.discrete and self.training else None  # steps taken before
        warming_up = step is not None and step < self.config.discrete_warmup_steps
        if step is not None:
            self.training_steps += 1
        if self.config.discrete and not warming_up:
            latent, index, vq_loss = self.quantize(mu)
            if self.training:
                self.restart_dead_codes(mu, index)
            kl = torch.zeros((), device=x.device)
            regulariser = self.config.vq_weight * vq_loss
        else:
            if warming_up:  # the continuous model's step, and the codebook's k-means step on its encodings
                self.restart_dead_codes(mu, self.follow_encodings(mu, first_step=step == 0))
            latent = mu + torch.randn_like(mu) * log_sigma.exp() if self.training else mu
            kl = 0.5 * (mu.pow(2) + (2 * log_sigma).exp() - 1 - 2 * log_sigma).sum(dim=1).mean()
            # β weighs the KL against a likelihood summed over pixels (the paper's); the reconstruction here is a
            # per-pixel mean, so β is divided by the pixel count. With β on the mean, the KL term is ~30 % of the
            # loss and the posterior collapses (measured: KL 20 -> 0.06 nats in 400 steps on robosuite pushes).
            regulariser = self.config.beta * kl / x[0, 1].numel()
            if warming_up:  # the codebook in the graph at weight 0: DistributedDataParallel wants every parameter used
                regulariser = regulariser + 0.0 * self.codebook.sum()
        prediction = self.decoder(x[:, 0], latent)
        reconstruction = F.mse_loss(prediction, x[:, 1])
        loss = reconstruction + regulariser
        logs = {"loss": loss.item(), "reconstruction_mse": reconstruction.item(), "kl": kl.item()}
        if self.config.discrete:  # how many codes recent batches use, in effect (1: collapsed; codebook_size: all)
            share = (self.code_usage / self.code_usage.sum()).clamp_min(1e-12)
            logs["code_perplexity"] = float(torch.exp(-(share * share.log()).sum()))
        return loss, logs

    @torch.no_grad()
    def controllability(self, pair: torch.Tensor) -> dict[str, float]:
        """ΔPSNR: decoder PSNR with each clip's own latent minus with a latent inferred from another clip."""
        x = to_unit_range(pair)
        mu, _ = self.encoder(x)
        if self.config.discrete:
            mu = self.quantize(mu)[0]
        own = self.decoder(x[:, 0], mu).clamp(0, 1)
        other = self.decoder(x[:, 0], mu.roll(1, dims=0)).clamp(0, 1)
        psnr_own, psnr_other = psnr(own, x[:, 1]).mean().item(), psnr(other, x[:, 1]).mean().item()
        return {"psnr_db": psnr_own, "psnr_other_latent_db": psnr_other, "delta_psnr_db": psnr_own - psnr_other}
