"""Training data and recipe of the PlaceRefiner (`scenemotion train refiner`).

In procedural training rooms, poses from the data generator are scored, a handful of candidates is
drawn the way stage 1 draws them (penalty + sampling), and from each candidate the rigid
post-optimisation starts from several jittered placements. Every end point that is valid and fits
at least nearly as well as the candidate is a target offset: several per candidate, so the CVAE
learns a distribution of good offsets, not one.
"""

from __future__ import annotations

import hashlib
import io
import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch

from core.anchors.optimise import optimise_rigid
from core.anchors.placement import PlacementScene, PosedBody, score_at, score_pose
from core.anchors.refiner import (
    CHECKPOINT_NAME,
    DEFAULT_CHECKPOINT,
    REBUILD,
    PlaceRefiner,
    RefinerConfig,
    condition_batch,
)
from core.anchors.sampling import choose
from core.data.actions import ACTIONS
from core.data.static_poses import sample_poses
from core.models.train import TrainConfig, TrainResult, publish, train
from core.paths import CACHE

__all__ = ["CHECKPOINT_NAME", "train_refiner", "refiner_examples", "refiner_dataset"]

FIT_SLACK = 0.8  # an end point counts as well-fitting when its score is >= this share of the candidate's


@dataclass(frozen=True)
class ExampleConfig:
    candidates: int = 6  # per pose
    starts: int = 4  # jittered starts per candidate
    jitter_xy: float = 0.15  # m, uniform
    jitter_yaw: float = np.pi / 8  # rad, uniform


def refiner_examples(ps: PlacementScene, body: PosedBody, rng: np.random.Generator, cfg: RefinerConfig,
                     ex: ExampleConfig = ExampleConfig()) -> dict[str, np.ndarray]:
    """Condition + target arrays for one body in one room (possibly empty)."""
    placements = score_pose(ps, body)
    chosen = []
    for _ in range(ex.candidates):
        c = choose(placements, body.action, rng, chosen)
        if c is None:
            break
        chosen.append(c)
    if not chosen:
        return {}
    n = len(chosen) * ex.starts
    cxy = np.repeat(np.array([c.xy for c in chosen]), ex.starts, 0)
    cyaw = np.repeat(np.array([c.yaw for c in chosen]), ex.starts)
    cz = np.repeat(np.array([c.z for c in chosen]), ex.starts)
    sxy = cxy + rng.uniform(-ex.jitter_xy, ex.jitter_xy, (n, 2))
    syaw = cyaw + rng.uniform(-ex.jitter_yaw, ex.jitter_yaw, n)
    _, sz = score_at(ps, body, torch.from_numpy(sxy), torch.from_numpy(syaw))
    sz = np.where(np.isfinite(sz), sz, cz)  # rest jittered starts on what is under them when possible
    end = optimise_rigid(ps, body, sxy, syaw, sz)
    score, _ = score_at(ps, body, torch.from_numpy(end.xy), torch.from_numpy(end.yaw))
    raw = np.array([placements.score[c.cell[0], c.cell[1], c.yaw_index] for c in chosen]).repeat(ex.starts)
    good = np.isfinite(score) & (score >= FIT_SLACK * np.nan_to_num(raw, nan=np.inf))
    if not good.any():
        return {}
    d = end.xy[good] - cxy[good]
    c, s = np.cos(cyaw[good]), np.sin(cyaw[good])
    target = np.stack([(c * d[:, 0] + s * d[:, 1]) / cfg.xy_unit, (-s * d[:, 0] + c * d[:, 1]) / cfg.xy_unit,
                       (end.yaw[good] - cyaw[good]) / cfg.yaw_unit], -1)
    batch = condition_batch(ps, body, cxy[good], cyaw[good], cz[good], cfg, seed=int(rng.integers(1 << 31)))
    return {**{k: v.numpy() for k, v in batch.items()}, "target": target.astype(np.float32)}


def _room_examples(job: tuple) -> list[dict[str, np.ndarray]]:
    """One training room's examples, from its own generator (a job of core.parallel.ordered_map)."""
    from core.scene.procedural import generate_room

    seed, poses_per_action, rng_seed, cfg = job
    rng = np.random.default_rng([rng_seed, seed])
    ps = PlacementScene.build(generate_room(seed))
    parts = []
    for action in ACTIONS:
        for pose in sample_poses(action, poses_per_action, rng):
            ex = refiner_examples(ps, PosedBody.of(pose), rng, cfg)
            if ex:
                parts.append(ex)
    return parts


def refiner_dataset(seeds: list[int], poses_per_action: int, rng_seed: int, cfg: RefinerConfig,
                    progress: Callable[[dict], None] | None = None) -> tuple[dict[str, np.ndarray], dict]:
    """Examples from the procedural training rooms `seeds` (every core at once), every action, and a summary."""
    from core.parallel import ordered_map

    per_room = ordered_map(_room_examples, [(seed, poses_per_action, rng_seed, cfg) for seed in seeds])
    if progress:
        progress({"rooms": len(seeds), "of": len(seeds)})
    parts = [ex for room in per_room for ex in room]
    arrays = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]} if parts else {}
    per_action = {a: int((arrays["action"] == i).sum()) if arrays else 0 for i, a in enumerate(cfg.actions)}
    return arrays, {"rooms": len(seeds), "room_seeds": seeds, "poses_per_action": poses_per_action,
                    "examples": int(len(arrays.get("target", ()))), "per_action": per_action, "rng_seed": rng_seed}


def _source_digest() -> str:
    """Changes when the code that makes the examples changes, so a stale cache is never reused."""
    import core.anchors.optimise as o
    import core.anchors.placement as p

    h = hashlib.sha256()
    for m in (o, p):
        h.update(Path(m.__file__).read_bytes())
    h.update(Path(__file__).read_bytes())
    return h.hexdigest()[:12]


def _cached_dataset(seeds, poses_per_action, rng_seed, cfg, progress) -> tuple[dict[str, np.ndarray], dict]:
    from core.fileio import write_atomically

    cache = CACHE / "refiner" / f"examples_r{len(seeds)}_p{poses_per_action}_s{rng_seed}_{_source_digest()}"
    npz, card = cache.with_suffix(".npz"), cache.with_suffix(".json")
    if npz.is_file() and card.is_file():
        with np.load(npz) as f:
            return {k: f[k] for k in f.files}, json.loads(card.read_text())
    arrays, summary = refiner_dataset(seeds, poses_per_action, rng_seed, cfg, progress)
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    cache.parent.mkdir(parents=True, exist_ok=True)
    write_atomically({npz: buf.getvalue(), card: json.dumps(summary).encode()})
    return arrays, summary


@dataclass(frozen=True)
class Recipe:
    rooms: int
    poses_per_action: int
    train: TrainConfig


FULL = Recipe(rooms=30, poses_per_action=2, train=TrainConfig(epochs=60, batch_size=256, lr=1e-3, log_every=100))
QUICK = Recipe(rooms=1, poses_per_action=1, train=TrainConfig(epochs=40, batch_size=32, lr=2e-3, log_every=0))


def train_refiner(out_path: str | Path = DEFAULT_CHECKPOINT, quick: bool = False, seed: int = 0,
                  progress: Callable[[dict], None] | None = None) -> TrainResult:
    """Make the examples (a full run caches them under .cache/refiner), train the PlaceRefiner, write the
    checkpoint and its manifest entry."""
    from core.data.datasets import _rng

    recipe = QUICK if quick else FULL
    cfg = RefinerConfig()
    seeds = [int(s) for s in _rng(seed, "train").choice(100_000, size=recipe.rooms, replace=False)]
    t0 = time.perf_counter()
    build = refiner_dataset if quick else _cached_dataset  # a quick run's rooms are cheap; keep the cache clean
    arrays, summary = build(seeds, recipe.poses_per_action, seed, cfg, progress)
    data_seconds = time.perf_counter() - t0
    if not arrays:
        raise RuntimeError("no refiner examples were found in the training rooms")
    data = {k: torch.from_numpy(v) for k, v in arrays.items()}
    tcfg = TrainConfig(**{**asdict(recipe.train), "seed": seed})
    torch.manual_seed(seed)
    model = PlaceRefiner(cfg)
    result = train(model, PlaceRefiner.loss, data, tcfg, progress)
    trained_on = {"source": "procedural training rooms; targets from rigid post-optimisation of jittered grid "
                  "candidates of data-generator poses (core.anchors.refiner_training)", **summary}
    publish(out_path, model, cfg, result, name="PlaceRefiner", stage="1: micro-diversity of anchor placements",
            command=REBUILD + (" --quick" if quick else ""), trained_on=trained_on, train_config=tcfg,
            data_seconds=data_seconds, extra_meta={"quick": quick})
    return result
