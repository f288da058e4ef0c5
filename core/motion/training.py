"""Training data and recipe of the motion completion network (`scenemotion train motion`).

Examples come from the procedural motion dataset (core.data.datasets.motion_dataset): segments
between two anchors in training rooms. Each segment gives one example, or, when it is longer than
one pass (MAX_FRAMES), two: its first and its last MAX_FRAMES frames, whose cut ends are mid-walk
anchors like the ones chaining produces. The planned path a segment stands for is a coarse, jittered
polyline through its pelvis track (the dataset keeps anchors, not the planner's polyline); the
scene is the furniture of its room around that path. Motions and examples are cached under
.cache/motion, keyed by seed, count, builder version and a digest of the code that makes them.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
import torch

from core.body.rotations import axis_angle_to_matrix
from core.body.skeleton import heading_of
from core.data.actions import ACTIONS
from core.data.motion import Motion
from core.data.walk import WALK_SPEEDS
from core.models.train import MODELS, TrainConfig, TrainResult, publish, train
from core.motion.encoding import (MAX_FRAMES, PoseAnchor, SegmentFrame, action_index, anchor_features,
                                  motion_tokens, pad, path_length, path_features, path_of_motion, scene_points,
                                  token_count)
from core.motion.model import REBUILD, MotionConfig, MotionModel
from core.paths import CACHE, ROOT

CHECKPOINT_NAME = "motion_cvae.pt"
DEFAULT_CHECKPOINT = MODELS / CHECKPOINT_NAME
BUILDER_VERSION = 1
PATH_JITTER = 0.05  # m of noise on the derived path's vertices: planned paths are not the walked track

__all__ = ["CHECKPOINT_NAME", "train_motion", "cached_motions", "build_examples", "Batches"]


# --- motions ----------------------------------------------------------------------------------


def _digest(*modules) -> str:
    h = hashlib.sha256()
    for m in modules:
        h.update(Path(m.__file__).read_bytes())
    return h.hexdigest()[:12]


def _motion_digest() -> str:
    import core.data.datasets as d
    import core.data.legik as k
    import core.data.segments as s
    import core.data.transitions as t
    import core.data.walk as w

    return _digest(d, k, s, t, w)


def _cached(path: Path, make: Callable[[], tuple[dict, dict]]) -> tuple[dict[str, np.ndarray], dict]:
    from core.fileio import write_atomically

    npz, card = path.with_suffix(".npz"), path.with_suffix(".json")
    if npz.is_file() and card.is_file():
        with np.load(npz, allow_pickle=False) as f:
            return {k: f[k] for k in f.files}, json.loads(card.read_text())
    arrays, summary = make()
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    npz.parent.mkdir(parents=True, exist_ok=True)
    write_atomically({npz: buf.getvalue(), card: json.dumps(summary, default=float).encode()})
    return arrays, summary


def cached_motions(seed: int, count: int, split: str = "train", cache: bool = True) -> tuple[list[Motion], dict]:
    """The procedural motion dataset's segments (cached under .cache/motion unless `cache` is False)."""
    from core.data.datasets import motion_dataset, unpack_motions

    def make():
        return motion_dataset(seed, count, split)

    key = CACHE / "motion" / f"motions_{split}_n{count}_s{seed}_{_motion_digest()}"
    arrays, card = _cached(key, make) if cache else make()
    return unpack_motions(arrays), card


def room_of(motion: Motion):
    """The procedural room a dataset segment was made in (its meta names it)."""
    from core.scene.procedural import generate_room

    return generate_room(int(str(motion.meta["scene"]).rsplit(":", 1)[-1]))


# --- examples ---------------------------------------------------------------------------------


def windows(frames: int) -> list[tuple[int, int]]:
    """The frame ranges one segment is learned from: itself, or its first and last MAX_FRAMES."""
    return [(0, frames)] if frames <= MAX_FRAMES else [(0, MAX_FRAMES), (frames - MAX_FRAMES, frames)]


def window_example(motion: Motion, sp, rng: np.random.Generator, cfg: MotionConfig) -> dict[str, np.ndarray]:
    """Condition and target arrays of one segment (or window of one), in its segment frame."""
    start, end = PoseAnchor.of_frame(motion, 0), PoseAnchor.of_frame(motion, len(motion) - 1)
    fallback = float(heading_of(axis_angle_to_matrix(torch.from_numpy(start.rotations[0]))))
    frame = SegmentFrame.between(start.trans[:2], end.trans[:2], fallback)
    n = token_count(len(motion))
    root, body = motion_tokens(motion, frame, n)
    path_world = path_of_motion(motion.trans[:, :2], rng, PATH_JITTER)
    return {"root": root, "body": body, "path": path_features(frame.xy_to_local(path_world), n),
            "points": scene_points(sp, path_world, frame, end.action, cfg.points, cfg.scene_radius, rng),
            "start": anchor_features(start, frame), "end": anchor_features(end, frame, known=end.action != "walk"),
            "start_action": np.int64(action_index(start.action)), "end_action": np.int64(action_index(end.action)),
            "frames": np.int64(len(motion)), "length": np.float32(path_length(path_world))}


def _slice(m: Motion, lo: int, hi: int) -> Motion:
    return Motion(m.trans[lo:hi], m.rotations[lo:hi], m.fps, m.actions[lo:hi], m.meta)


def build_examples(motions: list[Motion], cfg: MotionConfig, seed: int,
                   progress: Callable[[dict], None] | None = None) -> tuple[dict[str, np.ndarray], dict]:
    """Padded example arrays for every window of every motion, and a summary."""
    from core.anchors.local_scene import ScenePoints

    rng = np.random.default_rng([seed, 3])
    rooms: dict[str, object] = {}
    parts, whole = [], []
    for i, m in enumerate(motions):
        key = str(m.meta["scene"])
        if key not in rooms:
            rooms[key] = ScenePoints.sample(room_of(m))
        spans = windows(len(m))
        for lo, hi in spans:
            parts.append(window_example(_slice(m, lo, hi), rooms[key], rng, cfg))
        whole.append(len(spans) == 1)
        if progress and (i + 1) % 50 == 0:
            progress({"examples": i + 1, "of": len(motions)})
    arrays = {}
    for k in parts[0]:
        if parts[0][k].ndim == 2 and k in ("root", "body", "path"):
            arrays[k], arrays["mask"] = pad([p[k] for p in parts])
        else:
            arrays[k] = np.stack([p[k] for p in parts])
    arrays["whole"] = np.repeat(np.array(whole), [len(windows(len(m))) for m in motions])
    summary = {"motions": len(motions), "examples": len(parts), "rooms": len(rooms),
               "tokens": int(arrays["mask"].sum()), "frames": int(sum(len(m) for m in motions)),
               "per_end_action": {a: int((arrays["end_action"] == i).sum()) for i, a in enumerate(ACTIONS)}}
    return arrays, summary


def fit_frames(arrays: dict[str, np.ndarray]) -> dict:
    """Least-squares frames ~ start action + end action + per metre, on whole segments."""
    keep = arrays["whole"].astype(bool)
    a, b, length = arrays["start_action"][keep], arrays["end_action"][keep], arrays["length"][keep]
    k = len(ACTIONS)
    x = np.zeros((keep.sum(), 2 * k + 1))
    x[np.arange(len(a)), a] = 1
    x[np.arange(len(b)), k + b] = 1
    x[:, -1] = length
    # A small ridge keeps actions the data never start or end with at a neutral value.
    coef = np.linalg.solve(x.T @ x + 1e-2 * np.eye(2 * k + 1), x.T @ arrays["frames"][keep].astype(float))
    return {"start_frames": [float(v) for v in coef[:k]], "end_frames": [float(v) for v in coef[k:2 * k]],
            "frames_per_metre": float(coef[-1])}


def _examples_digest() -> str:
    """The code that makes examples: encoding.py and the example builders here (not the recipe, so
    retuning the training reuses the cached examples)."""
    import inspect

    import core.motion.encoding as e

    source = "".join(inspect.getsource(f) for f in (windows, window_example, _slice, build_examples))
    source += f"{PATH_JITTER}"
    return _digest(e) + _motion_digest()[:6] + hashlib.sha256(source.encode()).hexdigest()[:6]


def cached_examples(seed: int, count: int, cfg: MotionConfig, progress=None, cache: bool = True):
    motions, card = cached_motions(seed, count, cache=cache)

    def make():
        arrays, summary = build_examples(motions, cfg, seed, progress)
        return arrays, {**summary, "room_seeds": card["room_seeds"]}

    key = CACHE / "motion" / f"examples_n{count}_s{seed}_b{BUILDER_VERSION}_{_examples_digest()}"
    return _cached(key, make) if cache else make()


# --- batches ----------------------------------------------------------------------------------


class Batches:
    """Seeded mini-batches of similar lengths, each cut to its longest segment (padding costs time)."""

    def __init__(self, data: dict[str, torch.Tensor], batch_size: int, seed: int) -> None:
        self.data, self.batch_size = data, batch_size
        self.lengths = data["mask"].sum(1)
        self.generator = torch.Generator().manual_seed(seed)

    def __len__(self) -> int:
        return math.ceil(len(self.lengths) / self.batch_size)

    def __iter__(self) -> Iterator[dict[str, torch.Tensor]]:
        order = torch.randperm(len(self.lengths), generator=self.generator)
        pool = self.batch_size * 8
        batches = []
        for i in range(0, len(order), pool):
            group = order[i:i + pool]
            group = group[torch.argsort(self.lengths[group], stable=True)]
            batches += [group[j:j + self.batch_size] for j in range(0, len(group), self.batch_size)]
        for k in torch.randperm(len(batches), generator=self.generator).tolist():
            idx = batches[k]
            n = int(self.lengths[idx].max())
            yield {key: v[idx, :n] if v.dim() >= 2 and key in SEQUENCES else v[idx] for key, v in self.data.items()}


SEQUENCES = ("root", "body", "path", "mask", "joints", "contacts")


# --- the recipe -------------------------------------------------------------------------------


@dataclass(frozen=True)
class Recipe:
    motions: int
    train: TrainConfig


FULL = Recipe(motions=1000, train=TrainConfig(epochs=20, batch_size=32, lr=8e-4, weight_decay=1e-4,
                                               warmup_steps=40, log_every=50, max_minutes=8.3))
QUICK = Recipe(motions=6, train=TrainConfig(epochs=25, batch_size=4, lr=1e-3, log_every=0))
# Hours on one core, twice the segments: run in the background, resumed from its last epoch when run again.
LONG = Recipe(motions=2000, train=TrainConfig(epochs=60, batch_size=32, lr=8e-4, weight_decay=1e-4,
                                               warmup_steps=200, log_every=50))
RECIPES = {"quick": QUICK, "full": FULL, "long": LONG}


def training_tensors(arrays: dict[str, np.ndarray], model: MotionModel) -> dict[str, torch.Tensor]:
    from core.body.anny_body import anny_body

    data = {k: torch.from_numpy(np.asarray(v)) for k, v in arrays.items()
            if k in ("root", "body", "path", "mask", "points", "start", "end", "start_action", "end_action")}
    mask = data["mask"]
    model.set_statistics(data["root"][mask], data["body"][mask], anny_body().skeleton().offsets)
    with torch.no_grad():
        data["joints"] = model.joints(data["root"], data["body"])
        if model.config.contacts:
            data["contacts"] = model.foot_contacts(data["joints"], mask)
    return data


def train_motion(out_path: str | Path = DEFAULT_CHECKPOINT, quick: bool = False, seed: int = 0,
                 progress: Callable[[dict], None] | None = None, long: bool = False) -> TrainResult:
    """Build (or load) the examples, train the network, write checkpoint + manifest entry. The `long`
    recipe keeps its state under .cache/motion and goes on from there when run again."""
    name = "quick" if quick else "long" if long else "full"
    recipe = RECIPES[name]
    t0 = time.perf_counter()
    base = MotionConfig()
    arrays, summary = cached_examples(seed, recipe.motions, base, progress, cache=not quick)
    from core.body.anny_body import anny_body

    cfg = replace(base, **fit_frames(arrays)) if arrays["whole"].any() else base
    cfg = replace(cfg, stand_height=anny_body().standing_pelvis_height(), trajectory_motion=True, contacts=True,
                  hold_rotations=True, max_walk=WALK_SPEEDS[1] + 0.1)
    data_seconds = time.perf_counter() - t0
    torch.manual_seed(seed)
    model = MotionModel(cfg)
    data = training_tensors(arrays, model)
    # Keyed by recipe and seed alone: an edit elsewhere must not lose hours of training (a state that no
    # longer fits the model is refused in a sentence).
    resume = str(CACHE / "motion" / f"{name}_state_s{seed}.pt") if name == "long" else None
    tcfg = TrainConfig(**{**asdict(recipe.train), "seed": seed, "resume": resume})
    result = train(model, MotionModel.loss, Batches(data, tcfg.batch_size, seed), tcfg, progress)
    trained_on = {"source": "procedural segments between two anchors in training rooms "
                            "(core.data.datasets.motion_dataset), windows of at most "
                            f"{MAX_FRAMES} frames; planned paths derived from the pelvis track",
                  "generator": "core.data.segments", "seed": seed, "split": "train", "count": recipe.motions,
                  "regenerate": f"scenemotion data motions --seed {seed} --count {recipe.motions} --split train "
                                "--out DIR", **{k: v for k, v in summary.items() if k != "room_seeds"},
                  "rooms_seeds_first": summary.get("room_seeds", [])[:10]}
    command = REBUILD + {"quick": " --quick", "long": " --long", "full": ""}[name]
    publish(out_path, model, cfg, result, name="MotionModel", stage="3: motion completion (PathRefiner + "
            "MotionSynthesizer)", command=command, trained_on=trained_on,
            train_config=replace(tcfg, resume=resume and str(Path(resume).relative_to(ROOT))),
            data_seconds=data_seconds, extra_meta={"quick": quick, "recipe": name})
    return result


def load_motion_model(path: str | Path | None = None) -> MotionModel:
    from core.models.train import load_checkpoint

    return load_checkpoint(path or DEFAULT_CHECKPOINT, MotionModel).model
