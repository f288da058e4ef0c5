"""Small building blocks shared by the models of every stage."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn


def mlp(sizes: Sequence[int], activation: type[nn.Module] = nn.ReLU) -> nn.Sequential:
    """Linear layers of the given sizes with `activation` between them (none after the last)."""
    layers: list[nn.Module] = []
    for a, b in zip(sizes[:-2], sizes[1:-1]):
        layers += [nn.Linear(a, b), activation()]
    layers.append(nn.Linear(sizes[-2], sizes[-1]))
    return nn.Sequential(*layers)


class PointNet(nn.Module):
    """Shared per-point MLP + max pool: an order-free feature of a point set (B, n, features) -> (B, width)."""

    def __init__(self, width: int, features: int = 4) -> None:
        super().__init__()
        self.mlp = mlp([features, 64, 128, width])

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        return self.mlp(points).max(dim=1).values
