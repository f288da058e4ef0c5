"""The motion encoder whose features FD is computed on (`scenemotion train encoder`).

As ACTOR does with its action classifier, a small network is trained to tell what a person is doing
in a 2 s window of motion, and its penultimate layer is the feature. A window is the SMPL-22 joint
positions in the frame of its middle pelvis (heading along +x, floor at z = 0), so features describe
the movement, not where in a room it happens. Classes: the five actions (procedural segments,
labelled by the middle frame) and the real retargeted DeepMimic clips' run, get-up and crawl; the
real walks are "walk". Clips reserved for evaluation are never read.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn

from core.body.anny_body import anny_body
from core.body.skeleton import NUM_JOINTS
from core.data.actions import ACTIONS
from core.data.motion import Motion
from core.metrics.physical import joints_of
from core.models.train import MODELS, TrainConfig, TrainResult, TrainState, load_checkpoint, publish, train

CHECKPOINT_NAME = "motion_encoder.pt"
DEFAULT_CHECKPOINT = MODELS / CHECKPOINT_NAME
REBUILD = "scenemotion train encoder"
WINDOW = 60  # frames (2 s at 30 fps)
REAL_CLASSES = {"walk": "walk", "walker_walk_forward": "walk", "run": "run", "getup_faceup": "getup",
                "getup_facedown": "getup", "crawl": "crawl"}


@dataclass
class EncoderConfig:
    width: int = 128
    feature: int = 32  # FD feature size: small, so covariances are well estimated from a few hundred windows
    window: int = WINDOW
    classes: list[str] = field(default_factory=lambda: [*ACTIONS, "run", "getup", "crawl"])


def windows(motion: Motion, stride: int, window: int = WINDOW) -> tuple[np.ndarray, np.ndarray]:
    """(n, window, 66) joint positions of every `stride`-th window, each in its middle pelvis' frame,
    and the (n,) middle frame of each. A clip shorter than a window gives none."""
    if len(motion) < window:
        return np.zeros((0, window, 3 * NUM_JOINTS), np.float32), np.zeros(0, int)
    j = joints_of(motion, anny_body().skeleton())  # (T, 22, 3)
    starts = np.arange(0, len(motion) - window + 1, stride)
    mid = starts + window // 2
    out = np.empty((len(starts), window, NUM_JOINTS, 3))
    for k, (a, m) in enumerate(zip(starts, mid)):
        w = j[a:a + window]
        hips = j[m, 2] - j[m, 1]  # left -> right hip: heading is 90 degrees to its left
        yaw = np.arctan2(hips[1], hips[0]) + np.pi / 2
        c, s = np.cos(yaw), np.sin(yaw)
        xy = w[..., :2] - j[m, 0, :2]
        out[k, ..., 0], out[k, ..., 1] = c * xy[..., 0] + s * xy[..., 1], -s * xy[..., 0] + c * xy[..., 1]
        out[k, ..., 2] = w[..., 2]
    return out.reshape(len(starts), window, -1).astype(np.float32), mid


class MotionEncoder(nn.Module):
    config_cls = EncoderConfig
    rebuild_command = REBUILD

    def __init__(self, config: EncoderConfig = EncoderConfig()) -> None:
        super().__init__()
        self.config = c = config
        self.net = nn.Sequential(
            nn.Conv1d(3 * NUM_JOINTS, c.width, 5, padding=2), nn.GELU(),
            nn.Conv1d(c.width, c.width, 5, stride=2, padding=2), nn.GELU(),
            nn.Conv1d(c.width, c.width, 5, stride=2, padding=2), nn.GELU())
        self.to_feature = nn.Linear(c.width, c.feature)
        self.classify = nn.Linear(c.feature, len(c.classes))
        self.register_buffer("mean", torch.zeros(3 * NUM_JOINTS))
        self.register_buffer("std", torch.ones(3 * NUM_JOINTS))

    def features(self, x: torch.Tensor) -> torch.Tensor:
        """(B, window, 66) -> (B, feature)."""
        h = self.net(((x - self.mean) / self.std).transpose(1, 2)).mean(-1)
        return torch.tanh(self.to_feature(h))

    def loss(self, batch: tuple[torch.Tensor, torch.Tensor], state: TrainState) -> dict[str, torch.Tensor]:
        x, y = batch
        logits = self.classify(self.features(x))
        ce = nn.functional.cross_entropy(logits, y)
        return {"loss": ce, "accuracy": (logits.argmax(-1) == y).float().mean()}


def encode(model: MotionEncoder, motions: list[Motion], stride: int = 15,
           frames: Callable[[Motion, np.ndarray], np.ndarray] | None = None) -> np.ndarray:
    """(n, feature) features of the windows of all `motions`; `frames(motion, middles)` may select
    windows by their middle frame (e.g. walking ones only)."""
    parts = []
    for m in motions:
        x, mid = windows(m, stride, model.config.window)
        if frames is not None:
            x = x[frames(m, mid)]
        if len(x):
            with torch.no_grad():
                parts.append(model.features(torch.from_numpy(x)).numpy())
    return np.concatenate(parts) if parts else np.zeros((0, model.config.feature), np.float32)


def encoder_examples(motions: list[Motion], cfg: EncoderConfig, stride: int) -> tuple[np.ndarray, np.ndarray, dict]:
    """Windows and class indices of the procedural motions and the real training clips."""
    from core.data.deepmimic import training_clips
    from core.data.motion import load_motion

    xs, ys, counts = [], [], {}
    for m in motions:
        x, mid = windows(m, stride, cfg.window)
        xs.append(x)
        ys.append(np.array([cfg.classes.index(str(a)) for a in m.actions[mid]], int))
    for path in training_clips():
        label = REAL_CLASSES.get(path.stem)
        if label is None:
            continue
        x, _ = windows(load_motion(path), 2, cfg.window)
        reps = max(1, 400 // max(len(x), 1))  # a few real clips against thousands of procedural windows
        xs.append(np.repeat(x, reps, 0))
        ys.append(np.full(len(x) * reps, cfg.classes.index(label)))
        counts[path.stem] = int(len(x))
    x, y = np.concatenate(xs), np.concatenate(ys)
    per_class = {c: int((y == i).sum()) for i, c in enumerate(cfg.classes)}
    return x, y, {"windows": int(len(y)), "per_class": per_class, "real_clip_windows": counts}


@dataclass(frozen=True)
class Recipe:
    motions: int
    stride: int
    train: TrainConfig


FULL = Recipe(1000, 12, TrainConfig(epochs=12, batch_size=256, lr=2e-3, weight_decay=1e-4, log_every=100,
                                     max_minutes=3.0))
QUICK = Recipe(6, 20, TrainConfig(epochs=15, batch_size=64, lr=3e-3, log_every=0))


def train_encoder(out_path: str | Path = DEFAULT_CHECKPOINT, quick: bool = False, seed: int = 0,
                  progress: Callable[[dict], None] | None = None) -> TrainResult:
    """Train the FD encoder on the (cached) procedural motions and the real clips; write checkpoint + manifest."""
    from core.motion.training import cached_motions

    recipe = QUICK if quick else FULL
    t0 = time.perf_counter()
    motions, card = cached_motions(seed, recipe.motions, cache=not quick)
    cfg = EncoderConfig()
    x, y, summary = encoder_examples(motions, cfg, recipe.stride)
    data_seconds = time.perf_counter() - t0
    torch.manual_seed(seed)
    model = MotionEncoder(cfg)
    flat = torch.from_numpy(x).reshape(-1, x.shape[-1])
    model.mean.copy_(flat.mean(0))
    model.std.copy_(flat.std(0).clamp_min(1e-2))
    tcfg = TrainConfig(**{**asdict(recipe.train), "seed": seed})
    result = train(model, MotionEncoder.loss, (torch.from_numpy(x), torch.from_numpy(y)), tcfg, progress)
    trained_on = {"source": "2 s windows of procedural segments (core.data.datasets.motion_dataset, train split) "
                            "and the real DeepMimic training clips (eval_* clips never read)",
                  "seed": seed, "split": "train", "count": recipe.motions, "window_stride": recipe.stride,
                  "regenerate": f"scenemotion data motions --seed {seed} --count {recipe.motions} --split train "
                                "--out DIR", **summary}
    command = REBUILD + (" --quick" if quick else "")
    publish(out_path, model, cfg, result, name="MotionEncoder", stage="3: features for Table 3's FD",
            command=command, trained_on=trained_on, train_config=tcfg, data_seconds=data_seconds,
            extra_meta={"quick": quick})
    return result


def load_encoder(path: str | Path | None = None) -> MotionEncoder:
    return load_checkpoint(path or DEFAULT_CHECKPOINT, MotionEncoder).model
