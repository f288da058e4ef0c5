"""The motion completion network: PathRefiner and MotionSynthesizer trained together, end to end.

During training the refiner reconstructs the true trajectory from its posterior, and the synthesizer
reads either that reconstruction (gradients flow back into the refiner) or, for a share of the batch,
the true trajectory, so it learns to follow a good trajectory before the refiner makes them. Losses:
feature reconstruction of both (normalised 6D + pelvis), forward-kinematics joint positions and
their frame-to-frame motion (what keeps feet from sliding), and the two KL terms, warmed up.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch
from torch import nn

from core.body.skeleton import NUM_JOINTS, Skeleton
from core.data.actions import ACTIONS
from core.models.train import TrainState
from core.motion.encoding import (BODY_FEATURES, MAX_FRAMES, ROOT_FEATURES, STRIDE, decode_body, decode_root,
                                  token_count)
from core.motion.layers import kl_divergence
from core.motion.path_refiner import PathRefiner
from core.motion.synthesizer import MotionSynthesizer

REBUILD = "scenemotion train motion"


@dataclass
class MotionConfig:
    width: int = 128
    latent: int = 32
    heads: int = 4
    layers: int = 2  # per Transformer (each CVAE has an encoder and a decoder)
    ff: int = 256
    dropout: float = 0.1
    max_tokens: int = token_count(MAX_FRAMES)
    points: int = 256  # scene points the PointNets read
    scene_radius: float = 0.8  # m around the path
    w_root: float = 1.0
    w_body: float = 1.0
    w_joints: float = 4.0  # per metre, mean joint distance
    w_velocity: float = 20.0  # per metre, mean error of joint displacement between tokens
    beta: float = 2e-3
    kl_warmup: float = 0.3
    teacher_forcing: float = 0.5  # share of samples whose synthesizer reads the true trajectory
    # Segment length: frames = start_frames[start action] + end_frames[end action] + frames_per_metre * path
    # length, fitted to the training data (core.motion.training).
    start_frames: list[float] = field(default_factory=lambda: [60.0] * len(ACTIONS))
    end_frames: list[float] = field(default_factory=lambda: [60.0] * len(ACTIONS))
    frames_per_metre: float = 25.0
    actions: list[str] = field(default_factory=lambda: list(ACTIONS))


def _masked_mean(x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean of (B, N, ...) over real tokens."""
    m = mask.reshape(*mask.shape, *([1] * (x.dim() - 2))).to(x)
    return (x * m).sum() / (m.sum() * x[0, 0].numel()).clamp_min(1)


class MotionModel(nn.Module):
    config_cls = MotionConfig
    rebuild_command = REBUILD

    def __init__(self, config: MotionConfig = MotionConfig()) -> None:
        super().__init__()
        self.config = c = config
        args = (c.width, c.latent, c.heads, c.layers, c.ff, c.dropout, c.max_tokens)
        self.refiner = PathRefiner(*args)
        self.synthesizer = MotionSynthesizer(*args)
        # Feature statistics and the skeleton are data: set by training, saved with the weights.
        self.register_buffer("root_mean", torch.zeros(ROOT_FEATURES))
        self.register_buffer("root_std", torch.ones(ROOT_FEATURES))
        self.register_buffer("body_mean", torch.zeros(BODY_FEATURES))
        self.register_buffer("body_std", torch.ones(BODY_FEATURES))
        self.register_buffer("offsets", torch.zeros(NUM_JOINTS, 3))

    def set_statistics(self, root: torch.Tensor, body: torch.Tensor, offsets: torch.Tensor) -> None:
        """Normalisation from (n, 9) / (n, 126) real-token features; the skeleton's rest offsets."""
        self.root_mean.copy_(root.mean(0))
        self.root_std.copy_(root.std(0).clamp_min(1e-2))
        self.body_mean.copy_(body.mean(0))
        self.body_std.copy_(body.std(0).clamp_min(1e-2))
        self.offsets.copy_(offsets)

    def frames_for(self, length: float, start_action: str, end_action: str) -> int:
        c = self.config
        frames = (c.start_frames[c.actions.index(start_action)] + c.end_frames[c.actions.index(end_action)]
                  + c.frames_per_metre * length)
        return int(round(max(frames, 2 * STRIDE + 1)))

    # --- features <-> network space ------------------------------------------------------------

    def norm_root(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.root_mean) / self.root_std

    def norm_body(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.body_mean) / self.body_std

    def raw_root(self, x: torch.Tensor) -> torch.Tensor:
        return x * self.root_std + self.root_mean

    def raw_body(self, x: torch.Tensor) -> torch.Tensor:
        return x * self.body_std + self.body_mean

    def joints(self, root: torch.Tensor, body: torch.Tensor) -> torch.Tensor:
        """Raw (B, N, 9) and (B, N, 126) -> (B, N, 22, 3) joint positions in the segment frame."""
        trans, orient = decode_root(root)
        rot = torch.cat([orient[..., None, :, :], decode_body(body)], -3)
        return Skeleton(self.offsets).forward_kinematics(trans, rot)[0]

    # --- training -----------------------------------------------------------------------------

    def loss(self, batch: dict[str, torch.Tensor], state: TrainState) -> dict[str, torch.Tensor]:
        c, mask = self.config, batch["mask"]
        root_n, body_n = self.norm_root(batch["root"]), self.norm_body(batch["body"])
        ctx_r, steps_r = self.refiner.condition(batch)
        mu_r, lv_r = self.refiner.cvae.encode(ctx_r, steps_r, mask, root_n)
        root_hat = self.refiner.cvae.decode(mu_r + torch.randn_like(mu_r) * (0.5 * lv_r).exp(), ctx_r, steps_r, mask)
        forced = torch.rand(len(mask), 1, 1) < c.teacher_forcing
        trajectory = torch.where(forced, root_n, root_hat)
        ctx_s, steps_s = self.synthesizer.condition(batch, trajectory)
        mu_s, lv_s = self.synthesizer.cvae.encode(ctx_s, steps_s, mask, body_n)
        body_hat = self.synthesizer.cvae.decode(mu_s + torch.randn_like(mu_s) * (0.5 * lv_s).exp(), ctx_s,
                                                steps_s, mask)
        joints = self.joints(self.raw_root(trajectory), self.raw_body(body_hat))
        err = (joints - batch["joints"]).norm(dim=-1)
        both = mask[:, 1:] & mask[:, :-1]
        vel = (joints.diff(dim=1) - batch["joints"].diff(dim=1)).norm(dim=-1)
        terms = {"root": _masked_mean((root_hat - root_n).square(), mask),
                 "body": _masked_mean((body_hat - body_n).square(), mask),
                 "joints": _masked_mean(err, mask), "velocity": _masked_mean(vel, both),
                 "kl_path": kl_divergence(mu_r, lv_r), "kl_motion": kl_divergence(mu_s, lv_s)}
        beta = c.beta * min(1.0, state.fraction / c.kl_warmup) if c.kl_warmup > 0 else c.beta
        loss = (c.w_root * terms["root"] + c.w_body * terms["body"] + c.w_joints * terms["joints"]
                + c.w_velocity * terms["velocity"] + beta * (terms["kl_path"] + terms["kl_motion"]))
        return {"loss": loss, **terms}

    # --- sampling -----------------------------------------------------------------------------

    @torch.no_grad()
    def sample(self, batch: dict[str, torch.Tensor], generator: torch.Generator,
               refine: bool = True) -> tuple[torch.Tensor, torch.Tensor]:
        """Raw (B, N, 9) root and (B, N, 126) body features, one z per sample; without `refine` the
        trajectory is `batch["straight"]` (the planned path used directly)."""
        mask, latent = batch["mask"], self.config.latent
        if refine:
            ctx, steps = self.refiner.condition(batch)
            z = torch.randn(len(mask), latent, generator=generator)
            root_n = self.refiner.cvae.decode(z, ctx, steps, mask)
        else:
            root_n = self.norm_root(batch["straight"])
        ctx, steps = self.synthesizer.condition(batch, root_n)
        z = torch.randn(len(mask), latent, generator=generator)
        return self.raw_root(root_n), self.raw_body(self.synthesizer.cvae.decode(z, ctx, steps, mask))
