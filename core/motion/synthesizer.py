"""MotionSynthesizer (paper §3.4): a root trajectory and the two anchors -> the body pose of every token.

The per-step condition is the sinusoidal time encoding plus an FC encoding of the (refined)
trajectory, the paper's "refined path as additional positional encoding", and, in models trained
with it, of how fast and which way the trajectory moves and turns at that step in the body's own
frame (gait follows speed; positions in the segment frame only imply it). Such models also predict,
with the pose, which foot joints are on the ground, for the clean-up to pin. The start and end anchors
(action label + pose) become learnable tokens carrying the time encoding of the first and the last
step, i.e. they sit at the beginning and the end of the sequence, as ACTOR's action token does;
with the scene's PointNet token they form the context every step attends to.
"""

from __future__ import annotations

import torch
from torch import nn

from core.models.layers import PointNet
from core.motion.encoding import (
    BODY_FEATURES,
    MOTION_FEATURES,
    POINT_FEATURES,
    ROOT_FEATURES,
    sinusoidal,
)
from core.motion.layers import AnchorToken, SequenceCVAE


class MotionSynthesizer(nn.Module):
    def __init__(self, width: int, latent: int, heads: int, layers: int, ff: int, dropout: float,
                 max_tokens: int, motion: bool = False, contacts: int = 0) -> None:
        super().__init__()
        self.register_buffer("time", sinusoidal(max_tokens, width), persistent=False)
        self.trajectory_in = nn.Linear(ROOT_FEATURES, width)
        self.motion_in = nn.Linear(MOTION_FEATURES, width) if motion else None
        self.pointnet = PointNet(width, POINT_FEATURES)
        self.start, self.end = AnchorToken(width), AnchorToken(width)
        self.cvae = SequenceCVAE(BODY_FEATURES + contacts, width, latent, heads, layers, ff, dropout)

    def condition(self, batch: dict[str, torch.Tensor], trajectory: torch.Tensor,
                  motion: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """`trajectory` (B, N, 9), normalised, and its `motion` (B, N, MOTION_FEATURES) -> context tokens
        (B, 3, w) and per-step tokens (B, N, w)."""
        n = trajectory.shape[1]
        last = batch["mask"].sum(1) - 1
        steps = self.time[:n] + self.trajectory_in(trajectory)
        if self.motion_in is not None:
            steps = steps + self.motion_in(motion)
        context = torch.stack([self.pointnet(batch["points"]),
                               self.start(batch["start"], batch["start_action"]) + self.time[0],
                               self.end(batch["end"], batch["end_action"]) + self.time[last]], 1)
        return context, steps
