"""The paper's Table 1 on unseen rooms: how diverse the anchors of stage 1 are, and whether they fit.

For every test room and action, `samples` PoseCVAE poses are scored once; the rows differ only in
how each pose's anchor is then chosen:
- Baseline: the best-scoring placement (POSA-style), no penalty, no sampling;
- +S: the same-action penalty against the anchors already placed, and sampling among the top;
- +S+R: +S, then moved by the PlaceRefiner;
each without and with the rigid post-optimisation. Diversity (the paper's Table 1 measure): K-means (K = 20) on
(theta, t, phi) = "Anchor" and on (t, phi) = "Position"; the entropy of the cluster sizes (natural
log) and the mean distance of the anchors to their centroid, averaged over rooms and actions.
Fit, in place of the user study: non-collision (share of body vertices not inside the scene) and
contact (share of anchors touching a surface).
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
import torch
from scipy.cluster.vq import kmeans2

from core.anchors.optimise import optimise_rigid
from core.anchors.placement import PlacementScene, PosedBody, _world, score_pose
from core.anchors.pose_cvae import load_pose_cvae
from core.anchors.refiner import load_refiner, refine
from core.anchors.sampling import Choice, SamplingConfig, choose
from core.body.rotations import matrix_to_axis_angle
from core.data.actions import ACTIONS
from core.metrics.physical import CONTACT_TOLERANCE
from core.metrics.table import Table

ROWS = ("Baseline", "+S", "+S+R")
CLUSTERS = 20
DIVERSITY = ("Anchor entropy", "Anchor cluster", "Position entropy", "Position cluster")
FIT = ("Non-collision", "Contact")
COLUMNS = [f"{c} {o}" for o in ("w/o opt", "w/ opt") for c in DIVERSITY + FIT]
GREEDY = SamplingConfig(penalty=False, sample=False)


@dataclass
class Placed:
    body: PosedBody
    choice: Choice


def diversity(features: np.ndarray, seed: int = 0, restarts: int = 10) -> tuple[float, float]:
    """(entropy of K-means cluster sizes, mean distance of the samples to their centroid).

    K-means is run from `restarts` seeded k-means++ starts and the tightest clustering kept, so the
    figures measure the anchors rather than one unlucky initialisation."""
    k = min(CLUSTERS, len(features))
    x = features.astype(np.float64)
    best = None
    with warnings.catch_warnings():  # identical anchors leave clusters empty, which is the point
        warnings.simplefilter("ignore")
        for r in range(restarts):
            c, lab = kmeans2(x, k, seed=seed + r, minit="++")
            inertia = float(np.square(x - c[lab]).sum())
            if best is None or inertia < best[0]:
                best = (inertia, c, lab)
    _, centroids, label = best
    p = np.bincount(label, minlength=k) / len(label)
    p = p[p > 0]
    return float(-(p * np.log(p)).sum()), float(np.linalg.norm(features - centroids[label], axis=1).mean())


def _features(placed: list[Placed]) -> tuple[np.ndarray, np.ndarray]:
    """(theta, t, phi) and (t, phi) rows: body-joint axis-angles, position, yaw as (cos, sin)."""
    theta = np.stack([matrix_to_axis_angle(torch.from_numpy(p.body.pose.rotations[1:])).numpy().ravel()
                      for p in placed])
    t = np.array([[*p.choice.xy, p.choice.z] for p in placed])
    phi = np.array([[np.cos(p.choice.yaw), np.sin(p.choice.yaw)] for p in placed])
    return np.concatenate([theta, t, phi], 1), np.concatenate([t, phi], 1)


def fit(ps: PlacementScene, placed: list[Placed]) -> tuple[float, float]:
    """(mean share of vertices not inside the scene, share of anchors touching a surface)."""
    free, touch = [], []
    with torch.no_grad():
        for p in placed:
            c = p.choice
            f32 = torch.float32
            v = _world(torch.from_numpy(p.body.vertices.astype(np.float32)), torch.tensor(c.xy[None], dtype=f32),
                       torch.tensor([c.yaw], dtype=f32), torch.tensor([c.z], dtype=f32))
            d = ps.sdf(v)[0]
            free.append(float((d > -CONTACT_TOLERANCE).float().mean()))
            touch.append(bool((d < CONTACT_TOLERANCE).any()))
    return float(np.mean(free)), float(np.mean(touch))


def _polished(ps: PlacementScene, placed: list[Placed]) -> list[Placed]:
    o = optimise_rigid(ps, [p.body for p in placed], np.array([p.choice.xy for p in placed]),
                       np.array([p.choice.yaw for p in placed]), np.array([p.choice.z for p in placed]))
    return [Placed(p.body, replace(p.choice, xy=o.xy[i].astype(float), yaw=float(o.yaw[i]), z=float(o.z[i])))
            for i, p in enumerate(placed)]


def room_rows(ps: PlacementScene, action: str, samples: int, seed: int, pose_model, refiner
              ) -> dict[str, list[Placed]] | None:
    """Each row's anchors for one action in one room (None when the room offers nowhere to do it)."""
    gen, rgen = torch.Generator().manual_seed(seed), torch.Generator().manual_seed(seed + 1)
    rng = np.random.default_rng(seed)
    rot, height = pose_model.sample([action] * samples, gen)
    scored = [(b, score_pose(ps, b)) for b in PosedBody.from_samples(action, rot.numpy(), height.numpy())]
    scored = [(b, pl) for b, pl in scored if np.isfinite(pl.score).any()]
    if not scored:
        return None
    baseline = [Placed(b, choose(pl, action, rng, (), GREEDY)) for b, pl in scored]
    spread: list[Placed] = []
    for b, pl in scored:
        spread.append(Placed(b, choose(pl, action, rng, [p.choice for p in spread])))
    refined = [Placed(p.body, refine(ps, p.body, p.choice, refiner, rgen)) for p in spread]
    return dict(zip(ROWS, (baseline, spread, refined)))


def table1(scenes: int = 10, samples: int = 100, seed: int = 0, actions: tuple[str, ...] = ACTIONS,
           progress: Callable[[str], None] | None = None, refiner_path=None) -> Table:
    """Table 1 with the shipped models (or a PlaceRefiner checkpoint at `refiner_path`)."""
    from core.scene.procedural import TEST_SEEDS, generate_room

    pose_model, refiner = load_pose_cvae(), load_refiner(refiner_path)
    figures: dict[str, list[list[float]]] = {r: [] for r in ROWS}
    skipped, t0 = [], time.perf_counter()
    for k in range(scenes):
        ps = PlacementScene.build(generate_room(TEST_SEEDS[k]))
        for a_i, action in enumerate(actions):
            if progress:
                progress(f"Table 1: room {k + 1}/{scenes}, {action}")
            rows = room_rows(ps, action, samples, seed + 1000 * k + a_i, pose_model, refiner)
            if rows is None:
                skipped.append(f"{ps.scene.name}:{action}")
                continue
            for name, placed in rows.items():
                values = []
                for p in (placed, _polished(ps, placed)):
                    anchor, position = _features(p)
                    values += [*diversity(anchor, seed), *diversity(position, seed), *fit(ps, p)]
                figures[name].append(values)
    rows = {name: list(np.mean(v, axis=0)) if v else [float("nan")] * len(COLUMNS) for name, v in figures.items()}
    notes = [f"{scenes} unseen procedural rooms (test seeds {TEST_SEEDS[0]}..{TEST_SEEDS[scenes - 1]}), "
             f"{samples} PoseCVAE poses per action ({', '.join(actions)}), figures averaged over room x action.",
             f"K-means K = {CLUSTERS}; entropy in nats; cluster = mean distance to the centroid "
             "(theta in rad, t in m, phi as cos/sin).",
             f"Non-collision: share of body vertices with SDF > -{CONTACT_TOLERANCE} m; "
             f"contact: share of anchors with a vertex within {CONTACT_TOLERANCE} m of a surface.",
             f"{time.perf_counter() - t0:.0f} s on this machine."]
    if skipped:
        notes.append("No placement possible (skipped): " + ", ".join(skipped) + ".")
    return Table("Table 1: anchor diversity (higher is more diverse)", COLUMNS, rows, notes,
                 {"scenes": scenes, "samples": samples, "seed": seed, "actions": list(actions),
                  "room_seeds": list(TEST_SEEDS[:scenes]), "command": f"scenemotion eval --table 1 --scenes {scenes} "
                  f"--samples {samples} --seed {seed}"})
