"""Adaptation to a robot's raw actions (the paper's "Efficient world model adaptation").

A small MLP maps a raw continuous action onto the 32-d latent action interface. For AdaWorld it is first fitted on
(action, inferred latent action) pairs, then the whole model is finetuned briefly (pretrained weights at 0.1× the
learning rate). The action-agnostic twin gets a freshly initialised MLP. Discrete action spaces use one embedding per
action, initialised with the mean latent action of its samples.
"""
from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from adaworld_robot.world_model import WorldModel


@dataclass(frozen=True)
class AdapterConfig:
    action_dim: int  # raw action size, or the number of discrete actions when discrete
    latent_dim: int = 32
    hidden: int = 128
    discrete: bool = False


class ActionAdapter(nn.Module):
    def __init__(self, config: AdapterConfig):
        super().__init__()
        self.config = config
        if config.discrete:
            self.embedding = nn.Embedding(config.action_dim, config.latent_dim)
            nn.init.zeros_(self.embedding.weight)
        else:
            self.mlp = nn.Sequential(nn.Linear(config.action_dim, config.hidden), nn.SiLU(),
                                     nn.Linear(config.hidden, config.hidden), nn.SiLU(),
                                     nn.Linear(config.hidden, config.latent_dim))

    def forward(self, actions: torch.Tensor) -> torch.Tensor:
        """(…, action_dim) float or (…,) int64 action ids -> (…, latent_dim)."""
        if self.config.discrete:
            return self.embedding(actions.long())
        return self.mlp(actions.float())

    @torch.no_grad()
    def initialise_discrete(self, action_ids: torch.Tensor, latents: torch.Tensor) -> None:
        """Each action's embedding = the mean latent action of its samples (the paper's averaging)."""
        for action in range(self.config.action_dim):
            chosen = latents[action_ids == action]
            if len(chosen):
                self.embedding.weight[action] = chosen.mean(dim=0)


def fit_adapter(adapter: ActionAdapter, actions: torch.Tensor, latents: torch.Tensor, steps: int = 500,
                learning_rate: float = 1e-3, batch_size: int = 256, generator: torch.Generator | None = None) -> float:
    """Regress the adapter onto (raw action, inferred latent) pairs; returns the final MSE on all pairs."""
    if adapter.config.discrete:
        adapter.initialise_discrete(actions, latents)
    else:
        optimizer = torch.optim.Adam(adapter.parameters(), lr=learning_rate)
        for _ in range(steps):
            pick = torch.randint(len(actions), (min(batch_size, len(actions)),), generator=generator)
            loss = F.mse_loss(adapter(actions[pick]), latents[pick])
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
    with torch.no_grad():
        return F.mse_loss(adapter(actions), latents).item()


class AdaptedWorldModel(nn.Module):
    """A world model driven by raw robot actions through the adapter."""

    def __init__(self, world_model: WorldModel, adapter: ActionAdapter):
        super().__init__()
        self.world_model = world_model
        self.adapter = adapter

    def forward(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, dict[str, float]]:
        """batch['frames']: (B, K+1, H, W, 3); batch['actions']: (B, K, A) raw actions between the frames."""
        latent = self.adapter(batch["actions"][:, -1])
        return self.world_model({"frames": batch["frames"], "actions": latent})

    def parameter_groups(self, learning_rate: float, pretrained_scale: float = 0.1) -> list[dict]:
        return [{"params": list(self.world_model.parameters()), "lr": learning_rate * pretrained_scale},
                {"params": list(self.adapter.parameters()), "lr": learning_rate}]

    @torch.no_grad()
    def rollout(self, context: torch.Tensor, actions: torch.Tensor, steps: int | None = None,
                generator: torch.Generator | None = None) -> torch.Tensor:
        """context (B, T0, H, W, 3), raw actions (B, N, A) -> predicted frames (B, N, H, W, 3) in [0, 1]."""
        return self.world_model.rollout(context, self.adapter(actions), steps, generator)
