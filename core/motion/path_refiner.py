"""PathRefiner (paper §3.4): the planned path and the scene around it -> a root trajectory per token.

The planned path is a string of grid-cell centres smoothed into a polyline; people do not walk it at
constant speed or with the pelvis on it. The refiner's per-step condition is the sinusoidal time
encoding plus an FC encoding of the path resampled to one point per token (the paper's second
positional encoding); its context is a PointNet token of the furniture around the path and the two
anchor tokens (how long getting up and settling take depends on the actions and poses). A sample of
z gives one trajectory: pelvis position and 6D orientation in the segment frame, all steps at once.
"""

from __future__ import annotations

import torch
from torch import nn

from core.models.layers import PointNet
from core.motion.encoding import (
    PATH_FEATURES,
    POINT_FEATURES,
    ROOT_FEATURES,
    sinusoidal,
)
from core.motion.layers import AnchorToken, SequenceCVAE

PATH_SCALE = 2.0  # m: path coordinates reach the FC layer in these units


class PathRefiner(nn.Module):
    def __init__(self, width: int, latent: int, heads: int, layers: int, ff: int, dropout: float,
                 max_tokens: int) -> None:
        super().__init__()
        self.register_buffer("time", sinusoidal(max_tokens, width), persistent=False)
        self.path_in = nn.Linear(PATH_FEATURES, width)
        self.pointnet = PointNet(width, POINT_FEATURES)
        self.start, self.end = AnchorToken(width), AnchorToken(width)
        self.cvae = SequenceCVAE(ROOT_FEATURES, width, latent, heads, layers, ff, dropout)

    def condition(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        """Context tokens (B, 3, w) and per-step tokens (B, N, w)."""
        path = batch["path"] * torch.tensor([1 / PATH_SCALE, 1 / PATH_SCALE, 1.0, 1.0])
        steps = self.time[:path.shape[1]] + self.path_in(path)
        context = torch.stack([self.pointnet(batch["points"]), self.start(batch["start"], batch["start_action"]),
                               self.end(batch["end"], batch["end_action"])], 1)
        return context, steps
