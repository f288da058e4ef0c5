"""The motion completion network: PathRefiner and MotionSynthesizer trained together, end to end.

Both networks are anchored: the refiner predicts the trajectory as a residual from the *planned
trajectory* (the path walked with the learned timing: standing up in place for as long as the start
action takes, even progress along the path, settling for as long as the end action takes, pelvis
height and orientation easing from and into the anchors'), and both outputs are held to the anchors
at the first and last tokens, the hold fading out over about a second (`hold`); the losses read the
held outputs, so the network learns transitions that end where the anchors are instead of leaving a
gap for the post-processing to close.

During training the refiner reconstructs the true trajectory from its posterior, and the synthesizer
reads either that reconstruction (gradients flow back into the refiner) or, for a share of the batch,
the true trajectory, so it learns to follow a good trajectory before the refiner makes them. Losses:
feature reconstruction of both (normalised 6D + pelvis), forward-kinematics joint positions and
their frame-to-frame motion (what keeps feet from sliding), and the two KL terms, warmed up. A model
configured with `contacts` also learns which foot joints are on the ground (cross-entropy against the
data's: low and slow at that token), which the clean-up pins.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch
from torch import nn

from core.body.rotations import axis_angle_to_matrix, matrix_to_axis_angle, matrix_to_rot6d, rot6d_to_matrix
from core.body.skeleton import INDEX, NUM_JOINTS, Skeleton, standing_root
from core.data.actions import ACTIONS
from core.models.train import TrainState
from core.metrics.physical import FOOT_JOINTS, grounded_heights
from core.motion.encoding import (BODY_FEATURES, FOOT_CONTACTS, MAX_FRAMES, ROOT_FEATURES, STRIDE, decode_body,
                                  decode_root, token_count, trajectory_motion)
from core.motion.layers import kl_divergence
from core.motion.path_refiner import PathRefiner
from core.motion.synthesizer import MotionSynthesizer

REBUILD = "scenemotion train motion"
EASE = 0.6  # share of the time getting up (settling) takes in which the pelvis rises to (leaves) standing
CONTACT_HEIGHT = 0.03  # m over its flat-standing height: a foot joint this low may be on the ground...
CONTACT_SLIDE = 0.07  # m per token (0.7 m/s): ...when it also moves slower than this


@dataclass
class MotionConfig:
    width: int = 128
    latent: int = 32
    heads: int = 4
    layers: int = 2  # per Transformer (each CVAE has an encoder and a decoder)
    ff: int = 256
    dropout: float = 0.0  # ~1000 segments over ~15 epochs do not overfit; dropout cost a fifth of each step
    max_tokens: int = token_count(MAX_FRAMES)
    points: int = 256  # scene points the PointNets read
    scene_radius: float = 0.8  # m around the path
    w_root: float = 1.0
    w_body: float = 1.0
    w_joints: float = 4.0  # per metre, mean joint distance
    w_velocity: float = 20.0  # per metre, mean error of joint displacement between tokens
    w_contact: float = 1.0  # per nat of foot-contact cross-entropy
    trajectory_motion: bool = False  # the synthesizer reads the trajectory's speed and turn rate per token
    contacts: bool = False  # the synthesizer also predicts the foot joints' ground contact
    beta: float = 2e-3
    kl_warmup: float = 0.3
    teacher_forcing: float = 0.5  # share of samples whose synthesizer reads the true trajectory
    hold_tokens: float = 10.0  # tokens over which the hold of an output on its anchor fades (half a short segment at most)
    hold_rotations: bool = False  # the root orientation is held by turning it (`hold_orientation`), not by adding 6D
    stand_height: float = 0.93  # m, standing pelvis height of the planned trajectory (set by training)
    max_walk: float = 1.5  # m/s, past the fastest walk the training data holds (set by training)
    # Segment length: frames = start_frames[start action] + end_frames[end action] + frames_per_metre * path
    # length, fitted to the training data (core.motion.training).
    start_frames: list[float] = field(default_factory=lambda: [60.0] * len(ACTIONS))
    end_frames: list[float] = field(default_factory=lambda: [60.0] * len(ACTIONS))
    frames_per_metre: float = 25.0
    actions: list[str] = field(default_factory=lambda: list(ACTIONS))


def _smoothstep(x: torch.Tensor) -> torch.Tensor:
    x = x.clamp(0, 1)
    return x * x * (3 - 2 * x)


def _take(x: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """x (B, N, F), index (B, M) -> (B, M, F)."""
    return torch.gather(x, 1, index[..., None].expand(-1, -1, x.shape[-1]))


def _take_rotation(rot: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """rot (B, N, 3, 3), index (B,) -> (B, 3, 3)."""
    return rot[torch.arange(len(rot)), index]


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
        self.synthesizer = MotionSynthesizer(*args, motion=c.trajectory_motion,
                                             contacts=FOOT_CONTACTS if c.contacts else 0)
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

    # --- anchoring -----------------------------------------------------------------------------

    def planned_trajectory(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """Raw (B, N, 9): the path (batch["path"], one point per token) walked with the learned timing,
        upright at standing height facing along it, easing from the start anchor and into the end one."""
        c, path, mask = self.config, batch["path"], batch["mask"]
        last = (mask.sum(1) - 1).clamp_min(1)
        total = (STRIDE * last).float()
        lead = torch.tensor(c.start_frames, dtype=torch.float32).clamp_min(0)[batch["start_action"]]
        tail = torch.tensor(c.end_frames, dtype=torch.float32).clamp_min(0)[batch["end_action"]]
        tail = tail * batch["end"][:, -1]  # an unknown (mid-walk) end is reached walking
        squeeze = (0.8 * total / (lead + tail).clamp_min(1e-6)).clamp(max=1.0)
        lead, tail = (lead * squeeze)[:, None], (tail * squeeze)[:, None]
        f = STRIDE * torch.arange(mask.shape[1], dtype=torch.float32)[None]
        u = ((f - lead) / (total[:, None] - lead - tail).clamp_min(1.0)).clamp(0, 1) * last[:, None]
        lo = u.floor().long().clamp(max=(last - 1)[:, None])
        w = (u - lo)[..., None]
        p = _take(path, lo) * (1 - w) + _take(path, lo + 1) * w
        heading = torch.atan2(p[..., 3], p[..., 2]).double()
        upright = matrix_to_rot6d(standing_root(heading)).float()
        out = torch.cat([p[..., :2], torch.full_like(p[..., :1], c.stand_height), upright], -1)
        w_start = _smoothstep(f / (EASE * lead).clamp_min(1e-6))[..., None]
        w_end = _smoothstep((total[:, None] - f) / (EASE * tail).clamp_min(1e-6))[..., None]
        out = w_start * out + (1 - w_start) * batch["start"][:, None, :ROOT_FEATURES]
        known = batch["end"][:, -1:, None] > 0.5
        return torch.where(known, w_end * out + (1 - w_end) * batch["end"][:, None, :ROOT_FEATURES], out)

    def _fades(self, known: torch.Tensor, mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(B, N) weights of the hold on the first and on the last real token (1 there, fading out over
        hold_tokens, smoothly, never past half the segment; none at an unknown end), and the last token."""
        last = mask.sum(1) - 1
        width = (last.float() / 2).clamp(1.0, self.config.hold_tokens)[:, None]
        i = torch.arange(mask.shape[1], dtype=torch.float32)[None]
        f_start = (1 - _smoothstep(i / width)) * mask
        f_end = (1 - _smoothstep((last[:, None] - i) / width)) * mask * known[:, None]
        return f_start, f_end, last

    def hold(self, x: torch.Tensor, first: torch.Tensor, final: torch.Tensor, known: torch.Tensor,
             mask: torch.Tensor) -> torch.Tensor:
        """Hold (B, N, F) outputs on `first` at token 0 and, where `known`, on `final` at the last real
        token, each correction added in full there and fading out (`_fades`)."""
        f_start, f_end, last = self._fades(known, mask)
        x_last = _take(x, last[:, None])
        return x + f_start[..., None] * (first[:, None] - x[:, :1]) + f_end[..., None] * (final[:, None] - x_last)

    def hold_orientation(self, rot: torch.Tensor, first: torch.Tensor, final: torch.Tensor, known: torch.Tensor,
                         mask: torch.Tensor) -> torch.Tensor:
        """The hold of (B, N, 3, 3) root orientations on `first` / `final` (B, 3, 3) as rotations: each
        correction is a turn, applied in full at its end token and a fading share of its angle after.
        Added 6D vectors would turn at an uneven rate, all at once where the two orientations are half a
        turn apart (a body getting up from lying on its side)."""
        f_start, f_end, last = self._fades(known, mask)
        to_first = matrix_to_axis_angle(first @ rot[:, 0].transpose(-1, -2))
        to_final = matrix_to_axis_angle(final @ _take_rotation(rot, last).transpose(-1, -2))
        turn = axis_angle_to_matrix(f_start[..., None] * to_first[:, None] + f_end[..., None] * to_final[:, None])
        return turn @ rot

    def _held_root(self, residual: torch.Tensor, batch: dict[str, torch.Tensor], base_n: torch.Tensor) -> torch.Tensor:
        known = batch["end"][:, -1].to(residual)
        first, final = batch["start"][:, :ROOT_FEATURES], batch["end"][:, :ROOT_FEATURES]
        x = base_n + residual
        held = self.hold(x, self.norm_root(first), self.norm_root(final), known, batch["mask"])
        if not self.config.hold_rotations:
            return held
        orient = slice(ROOT_FEATURES - 6, ROOT_FEATURES)
        rot = self.hold_orientation(rot6d_to_matrix(self.raw_root(x)[..., orient]), rot6d_to_matrix(first[:, orient]),
                                    rot6d_to_matrix(final[:, orient]), known, batch["mask"])
        raw = torch.cat([self.raw_root(held)[..., :orient.start], matrix_to_rot6d(rot)], -1)
        return self.norm_root(raw)

    def _held_body(self, out: torch.Tensor, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        """The synthesizer's output split into the held pose (B, N, 126) and contact logits (B, N, 0 or 4)."""
        body_n, contacts = out[..., :BODY_FEATURES], out[..., BODY_FEATURES:]
        known = batch["end"][:, -1].to(body_n)
        pose = slice(ROOT_FEATURES, ROOT_FEATURES + BODY_FEATURES)
        return self.hold(body_n, self.norm_body(batch["start"][:, pose]), self.norm_body(batch["end"][:, pose]),
                         known, batch["mask"]), contacts

    def _motion_of(self, root_n: torch.Tensor, mask: torch.Tensor) -> torch.Tensor | None:
        return trajectory_motion(self.raw_root(root_n), mask) if self.config.trajectory_motion else None

    def foot_contacts(self, joints: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """(B, N, 22, 3) segment-frame joints -> (B, N, 4) 1 where a foot joint of FOOT_JOINTS is on the
        ground: within CONTACT_HEIGHT of its flat-standing height and sliding less than CONTACT_SLIDE."""
        feet = joints[..., [INDEX[j] for j in FOOT_JOINTS], :]
        grounded = torch.from_numpy(grounded_heights(Skeleton(self.offsets), self.config.stand_height)).to(feet)
        low = feet[..., 2] < grounded + CONTACT_HEIGHT
        step = (feet[:, 1:, :, :2] - feet[:, :-1, :, :2]).norm(dim=-1)
        step = step.masked_fill(~(mask[:, 1:] & mask[:, :-1])[..., None], float("inf"))
        none = torch.full_like(step[:, :1], float("inf"))
        slide = torch.minimum(torch.cat([step, none], 1), torch.cat([none, step], 1))  # the slower neighbouring move
        return (low & (slide < CONTACT_SLIDE)).float()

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
        base_n = self.norm_root(self.planned_trajectory(batch))
        ctx_r, steps_r = self.refiner.condition(batch)
        mu_r, lv_r = self.refiner.cvae.encode(ctx_r, steps_r, mask, root_n - base_n)
        root_hat = self._held_root(self.refiner.cvae.decode(mu_r + torch.randn_like(mu_r) * (0.5 * lv_r).exp(),
                                                            ctx_r, steps_r, mask), batch, base_n)
        forced = torch.rand(len(mask), 1, 1) < c.teacher_forcing
        trajectory = torch.where(forced, root_n, root_hat)
        ctx_s, steps_s = self.synthesizer.condition(batch, trajectory, self._motion_of(trajectory, mask))
        target = torch.cat([body_n, 2 * batch["contacts"] - 1], -1) if c.contacts else body_n
        mu_s, lv_s = self.synthesizer.cvae.encode(ctx_s, steps_s, mask, target)
        body_hat, contact_logits = self._held_body(
            self.synthesizer.cvae.decode(mu_s + torch.randn_like(mu_s) * (0.5 * lv_s).exp(), ctx_s, steps_s, mask),
            batch)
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
        if c.contacts:
            bce = nn.functional.binary_cross_entropy_with_logits(contact_logits, batch["contacts"], reduction="none")
            terms["contact"] = _masked_mean(bce, mask)
            loss = loss + c.w_contact * terms["contact"]
        return {"loss": loss, **terms}

    # --- sampling -----------------------------------------------------------------------------

    @torch.no_grad()
    def sample(self, batch: dict[str, torch.Tensor], generator: torch.Generator,
               refine: bool = True) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
        """Raw (B, N, 9) root and (B, N, 126) body features, one z per sample, and the (B, N, 4)
        probability that each foot joint is on the ground (None for a model without contacts); without
        `refine` the trajectory is `batch["straight"]` (the planned path used directly)."""
        mask, latent = batch["mask"], self.config.latent
        if refine:
            ctx, steps = self.refiner.condition(batch)
            z = torch.randn(len(mask), latent, generator=generator)
            base_n = self.norm_root(self.planned_trajectory(batch))
            root_n = self._held_root(self.refiner.cvae.decode(z, ctx, steps, mask), batch, base_n)
        else:
            root_n = self.norm_root(batch["straight"])
        ctx, steps = self.synthesizer.condition(batch, root_n, self._motion_of(root_n, mask))
        z = torch.randn(len(mask), latent, generator=generator)
        body_n, contacts = self._held_body(self.synthesizer.cvae.decode(z, ctx, steps, mask), batch)
        return self.raw_root(root_n), self.raw_body(body_n), contacts.sigmoid() if self.config.contacts else None
