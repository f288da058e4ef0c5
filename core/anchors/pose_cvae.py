"""Stage 1, scene-agnostic pose synthesis: an action-conditioned pose CVAE (paper §3.2, Fig. 3a).

Decoder, as the paper has it: noise z -> FC, one-hot action -> FC, the two features summed and fed,
beside the noise itself, to an MLP that outputs an SMPL-22 pose in 6D (22 x 6, the root included, in
the canonical frame of `core.data.static_poses`: upright poses face +x, lying poses lie along +x)
plus the pelvis height above the support. An encoder (pose + height + action -> mu, logvar) exists
for training only. Loss: 6D L2 + joint-position L2 (FK of the default Anny skeleton, pelvis at its
height, metres) + beta * KL, beta warmed up linearly over the first part of training.

The shipped checkpoint is `assets/models/pose_cvae.pt`, trained by `train_pose_cvae` on procedural
poses (`scenemotion train pose` rebuilds it; `assets/models/manifest.json` says on what data).
"""

from __future__ import annotations

import functools
import hashlib
import io
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn

from core.body.rotations import axis_angle_to_matrix, matrix_to_rot6d, rot6d_to_matrix
from core.body.skeleton import NUM_JOINTS, Skeleton
from core.data.actions import ACTIONS
from core.errors import UserError
from core.models.layers import mlp
from core.models.train import (
    MODELS,
    TrainConfig,
    TrainResult,
    TrainState,
    load_checkpoint,
    publish,
    train,
)

CHECKPOINT_NAME = "pose_cvae.pt"
DEFAULT_CHECKPOINT = MODELS / CHECKPOINT_NAME
REBUILD = "scenemotion train pose"
POSE_DIM = NUM_JOINTS * 6 + 1  # 6D per joint + pelvis height


@dataclass
class PoseCVAEConfig:
    latent: int = 32
    hidden: int = 256
    layers: int = 3  # hidden layers of the decoder MLP (and of the encoder)
    actions: list[str] = field(default_factory=lambda: list(ACTIONS))
    # Loss weights (kept with the model, so a checkpoint says how it was trained).
    w_rot6d: float = 1.0
    w_joints: float = 10.0  # joint-position L2 in m^2
    beta: float = 1e-3  # KL weight after warm-up
    kl_warmup: float = 0.25  # share of the training steps over which beta rises from 0


@functools.cache
def default_skeleton() -> Skeleton:
    """The skeleton of the default Anny body (joint positions in the loss and in checks)."""
    from core.body.anny_body import anny_body

    return anny_body().skeleton()


def pose_joints(rotations: torch.Tensor, pelvis_height: torch.Tensor, skeleton: Skeleton | None = None) -> torch.Tensor:
    """(B, 22, 3, 3) canonical rotations + (B,) pelvis height -> (B, 22, 3) joints, support at z = 0."""
    skeleton = skeleton or default_skeleton()
    h = pelvis_height.to(rotations.dtype)
    trans = torch.stack([torch.zeros_like(h), torch.zeros_like(h), h], -1)
    joints, _ = skeleton.forward_kinematics(trans, rotations)
    return joints


class PoseCVAE(nn.Module):
    config_cls = PoseCVAEConfig
    rebuild_command = REBUILD

    def __init__(self, config: PoseCVAEConfig | None = None) -> None:
        super().__init__()
        self.config = config = config or PoseCVAEConfig()
        self.actions = tuple(config.actions)
        n_act, h = len(self.actions), config.hidden
        self.fc_noise = nn.Linear(config.latent, h)
        self.fc_action = nn.Linear(n_act, h)
        self.decoder = mlp([config.latent + h] + [h] * config.layers + [POSE_DIM], nn.SiLU)
        self.encoder = mlp([POSE_DIM + n_act] + [h] * config.layers + [2 * config.latent], nn.SiLU)

    # --- conditioning ----------------------------------------------------------------------------

    def action_index(self, actions: Sequence[str] | torch.Tensor) -> torch.Tensor:
        """Action names, (B,) indices or (B, A) one-hot -> (B,) long indices."""
        if isinstance(actions, torch.Tensor):
            idx = actions.argmax(-1) if actions.ndim == 2 else actions.long()
            if idx.ndim != 1 or (len(idx) and (idx.min() < 0 or idx.max() >= len(self.actions))):
                raise ValueError(f"action indices must be (B,) in [0, {len(self.actions)}); got {tuple(actions.shape)}")
            return idx
        if isinstance(actions, str):
            actions = [actions]
        unknown = sorted({a for a in actions if a not in self.actions})
        if unknown:
            raise UserError(f"action {unknown[0]!r} is not one of {', '.join(self.actions)}.")
        return torch.tensor([self.actions.index(a) for a in actions], dtype=torch.long)

    def _one_hot(self, idx: torch.Tensor) -> torch.Tensor:
        return nn.functional.one_hot(idx, len(self.actions)).to(self.fc_action.weight.dtype)

    # --- the two halves --------------------------------------------------------------------------

    def encode(self, pose6d: torch.Tensor, height: torch.Tensor, actions: torch.Tensor):
        """(B, 22, 6), (B,), (B,) indices -> mu, logvar (B, latent)."""
        x = torch.cat([pose6d.flatten(1), height[:, None], self._one_hot(actions)], -1)
        mu, logvar = self.encoder(x).chunk(2, -1)
        return mu, logvar.clamp(-12.0, 6.0)

    def decode(self, z: torch.Tensor, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(B, latent) noise, (B,) action indices -> raw 6D (B, 22, 6) and pelvis height (B,). Differentiable."""
        feature = self.fc_noise(z) + self.fc_action(self._one_hot(actions))
        out = self.decoder(torch.cat([z, feature], -1))
        return out[:, :-1].unflatten(1, (NUM_JOINTS, 6)), out[:, -1]

    @torch.no_grad()
    def sample(self, actions: Sequence[str] | torch.Tensor, generator: torch.Generator,
               temperature: float = 1.0) -> tuple[torch.Tensor, torch.Tensor]:
        """One pose per action: rotations (B, 22, 3, 3) ([0] = root_orient, canonical frame) and
        pelvis height above the support (B,). Same generator state, same poses."""
        idx = self.action_index(actions)
        z = torch.randn(len(idx), self.config.latent, generator=generator) * temperature
        pose6d, height = self.decode(z.to(self.fc_noise.weight), idx)
        return rot6d_to_matrix(pose6d), height.clamp_min(0.0)

    # --- training --------------------------------------------------------------------------------

    def loss(self, batch: dict[str, torch.Tensor], state: TrainState) -> dict[str, torch.Tensor]:
        c = self.config
        mu, logvar = self.encode(batch["pose6d"], batch["height"], batch["action"])
        z = mu + torch.randn_like(mu) * (0.5 * logvar).exp()
        pose6d, height = self.decode(z, batch["action"])
        rot6d = (pose6d - batch["pose6d"]).square().sum(-1).mean()
        joints = pose_joints(rot6d_to_matrix(pose6d), height)
        joint_sq = (joints - batch["joints"]).square().sum(-1)
        kl = (-0.5 * (1 + logvar - mu.square() - logvar.exp())).sum(-1).mean()
        beta = c.beta * min(1.0, state.fraction / c.kl_warmup) if c.kl_warmup > 0 else c.beta
        loss = c.w_rot6d * rot6d + c.w_joints * joint_sq.mean() + beta * kl
        return {"loss": loss, "rot6d": rot6d.detach(), "joints_m2": joint_sq.mean().detach(), "kl": kl.detach(),
                "mpjpe_m": joint_sq.detach().sqrt().mean(), "height_err_m": (height - batch["height"]).detach().abs().mean(),
                "beta": torch.tensor(beta)}

    @torch.no_grad()
    def evaluate(self, data: dict[str, torch.Tensor]) -> dict[str, float]:
        """Held-out reconstruction through the posterior mean, and the KL, averaged over `data`."""
        mu, logvar = self.encode(data["pose6d"], data["height"], data["action"])
        pose6d, height = self.decode(mu, data["action"])
        joints = pose_joints(rot6d_to_matrix(pose6d), height)
        joint_sq = (joints - data["joints"]).square().sum(-1)
        return {"rot6d": float((pose6d - data["pose6d"]).square().sum(-1).mean()),
                "joints_m2": float(joint_sq.mean()), "mpjpe_m": float(joint_sq.sqrt().mean()),
                "kl": float((-0.5 * (1 + logvar - mu.square() - logvar.exp())).sum(-1).mean())}


# --- data ---------------------------------------------------------------------------------------


def _source_digest() -> str:
    """Changes whenever the pose generator's code does, so a cached dataset never goes stale."""
    from core.data import datasets, legik, static_poses, walk

    h = hashlib.sha256()
    for module in (datasets, static_poses, legik, walk):
        h.update(Path(module.__file__).read_bytes())
    return h.hexdigest()[:12]


def _pose_arrays(seed: int, count: int, split: str, cache_dir: str | Path | None) -> tuple[dict, dict]:
    from core.data.datasets import pose_dataset

    if cache_dir is None:
        return pose_dataset(seed, count, split)
    import json

    from core.fileio import write_atomically

    cache = Path(cache_dir) / f"poses_{split}_s{seed}_n{count}_{_source_digest()}"
    npz, card = cache.with_suffix(".npz"), cache.with_suffix(".json")
    if npz.is_file() and card.is_file():
        with np.load(npz) as f:
            return {k: f[k] for k in f.files}, json.loads(card.read_text())
    arrays, meta = pose_dataset(seed, count, split)
    cache.parent.mkdir(parents=True, exist_ok=True)
    buf = io.BytesIO()
    np.savez(buf, **{k: v for k, v in arrays.items() if k != "params"})
    write_atomically({npz: buf.getvalue(), card: json.dumps(meta, default=float).encode()})
    return arrays, meta


def build_pose_training_set(seed: int, count: int, split: str = "train",
                            cache_dir: str | Path | None = None) -> tuple[dict[str, torch.Tensor], dict]:
    """Procedural poses (`core.data.datasets.pose_dataset`) as training tensors, and the dataset card.

    Tensors: "pose6d" (N, 22, 6), "height" (N,) pelvis above the support, "action" (N,) indices into
    ACTIONS, "joints" (N, 22, 3) FK joints with the support at z = 0. `cache_dir` keeps the
    generated arrays between runs (keyed by seed, count, split and the generator's source).
    """
    arrays, card = _pose_arrays(seed, count, split, cache_dir)
    rot = axis_angle_to_matrix(torch.from_numpy(np.asarray(arrays["rotations"], np.float32)))
    height = torch.from_numpy(np.asarray(arrays["pelvis_height"], np.float32))
    action = torch.tensor([ACTIONS.index(str(a)) for a in arrays["action"]], dtype=torch.long)
    with torch.no_grad():
        joints = pose_joints(rot, height)
    return {"pose6d": matrix_to_rot6d(rot), "height": height, "action": action, "joints": joints}, card


# --- the training recipe ------------------------------------------------------------------------


@dataclass(frozen=True)
class Recipe:
    count: int
    val_count: int
    train: TrainConfig


FULL = Recipe(count=20_000, val_count=1_000,
              train=TrainConfig(epochs=60, batch_size=256, lr=1e-3, weight_decay=1e-4, log_every=200))
QUICK = Recipe(count=300, val_count=100, train=TrainConfig(epochs=6, batch_size=32, lr=1e-3, log_every=0))


def train_pose_cvae(out_path: str | Path = DEFAULT_CHECKPOINT, quick: bool = False, seed: int = 0,
                    progress: Callable[[dict], None] | None = None,
                    cache_dir: str | Path | None = None) -> TrainResult:
    """Generate the procedural pose set, train a PoseCVAE on it, write the checkpoint + manifest entry.

    Full: 20k poses, ~6 minutes on 2 CPU cores; quick: 300 poses, a few seconds (for tests).
    """
    recipe = QUICK if quick else FULL
    tcfg = TrainConfig(**{**asdict(recipe.train), "seed": seed})
    t0 = time.perf_counter()
    data, card = build_pose_training_set(seed, recipe.count, "train", cache_dir)
    val, val_card = build_pose_training_set(seed, recipe.val_count, "test", cache_dir)
    data_seconds = time.perf_counter() - t0
    torch.manual_seed(seed)
    config = PoseCVAEConfig()
    model = PoseCVAE(config)
    result = train(model, PoseCVAE.loss, data, tcfg, progress)
    validation = model.evaluate(val)
    trained_on = {"source": "procedural poses (core.data.static_poses via core.data.datasets.pose_dataset)",
                  "kind": card["kind"], "generator_version": card["generator_version"], "seed": card["seed"],
                  "split": card["split"], "count": card["count"], "per_action": card["summary"]["per_action"],
                  "regenerate": card["regenerate"]}
    publish(out_path, model, config, result, name="PoseCVAE", stage="1: scene-agnostic anchor poses",
            command=REBUILD + (" --quick" if quick else ""), trained_on=trained_on, train_config=tcfg,
            data_seconds=data_seconds, validation=validation,
            extra_meta={"quick": quick, "validated_on": {k: val_card[k] for k in ("seed", "split", "count")}})
    return result


def load_pose_cvae(path: str | Path | None = None) -> PoseCVAE:
    """The shipped (or a given) PoseCVAE checkpoint, ready to sample; a UserError if it is unusable."""
    return load_checkpoint(path or DEFAULT_CHECKPOINT, PoseCVAE).model


def default_cache_dir() -> Path:
    return Path(tempfile.gettempdir()) / "scenemotion-cache"
