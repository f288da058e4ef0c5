"""The Transformer CVAE both stage-3 networks are made of, and the encoders of their conditions.

`SequenceCVAE` is ACTOR's recipe (Petrovich et al. 2021) with a context: a Transformer encoder reads
two query tokens, the context tokens (scene, anchors) and the per-step condition tokens plus the
target sequence, and the query tokens become mu and log-variance; the decoder, another Transformer
encoder, reads a token made from z, the same context tokens and the per-step condition tokens, and
returns one output per step, all steps at once. Padded steps are masked out of the attention.
"""

from __future__ import annotations

import torch
from torch import nn

from core.data.actions import ACTIONS
from core.motion.encoding import ANCHOR_FEATURES


def _transformer(width: int, heads: int, layers: int, ff: int, dropout: float) -> nn.TransformerEncoder:
    layer = nn.TransformerEncoderLayer(width, heads, ff, dropout, batch_first=True, norm_first=True,
                                       activation="gelu")
    return nn.TransformerEncoder(layer, layers, enable_nested_tensor=False)


class AnchorToken(nn.Module):
    """An anchor's action label and pose -> one learnable token (the paper's FC-encoded anchor)."""

    def __init__(self, width: int) -> None:
        super().__init__()
        self.action = nn.Embedding(len(ACTIONS), width)
        self.pose = nn.Sequential(nn.Linear(ANCHOR_FEATURES, width), nn.GELU(), nn.Linear(width, width))

    def forward(self, features: torch.Tensor, action: torch.Tensor) -> torch.Tensor:  # -> (B, width)
        return self.pose(features) + self.action(action)


class SequenceCVAE(nn.Module):
    def __init__(self, target: int, width: int, latent: int, heads: int, layers: int, ff: int,
                 dropout: float) -> None:
        super().__init__()
        self.latent = latent
        self.queries = nn.Parameter(torch.randn(2, width) * 0.02)  # mu, logvar
        self.target_in = nn.Linear(target, width)
        self.encoder = _transformer(width, heads, layers, ff, dropout)
        self.to_stats = nn.Linear(width, 2 * latent)
        self.z_in = nn.Linear(latent, width)
        self.decoder = _transformer(width, heads, layers, ff, dropout)
        self.out = nn.Linear(width, target)

    @staticmethod
    def _padding(context: torch.Tensor, mask: torch.Tensor, lead: int) -> torch.Tensor:
        """Key padding mask (True = ignore) for `lead` + context tokens followed by the steps."""
        keep = torch.ones(len(mask), lead + context.shape[1], dtype=torch.bool, device=mask.device)
        return ~torch.cat([keep, mask], 1)

    def encode(self, context: torch.Tensor, steps: torch.Tensor, mask: torch.Tensor,
               target: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """context (B, C, w), steps (B, N, w), mask (B, N) True on real steps, target (B, N, F) -> mu, logvar."""
        q = self.queries.expand(len(steps), -1, -1)
        h = self.encoder(torch.cat([q, context, steps + self.target_in(target)], 1),
                         src_key_padding_mask=self._padding(context, mask, 2))
        mu, logvar = self.to_stats(h[:, 0]).chunk(2, -1)
        return mu, logvar.clamp(-10.0, 6.0)

    def decode(self, z: torch.Tensor, context: torch.Tensor, steps: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """(B, latent) -> (B, N, F), every step at once."""
        h = self.decoder(torch.cat([self.z_in(z)[:, None], context, steps], 1),
                         src_key_padding_mask=self._padding(context, mask, 1))
        return self.out(h[:, 1 + context.shape[1]:])


def kl_divergence(mu: torch.Tensor, logvar: torch.Tensor) -> torch.Tensor:
    return (-0.5 * (1 + logvar - mu.square() - logvar.exp())).sum(-1).mean()
