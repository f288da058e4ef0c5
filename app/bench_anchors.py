"""Stage-1 benchmarks: the validity heatmap against a POSA-style scorer, and one anchor end to end."""

from __future__ import annotations

import numpy as np
import torch

from app.bench import BenchResult, _ms

POSA_SAMPLE = 1500  # candidates the POSA-style scorer is timed on; its time is scaled to the full set


def _studio_sit():
    from core.anchors.placement import PlacementScene, PosedBody
    from core.data.static_poses import sample_poses
    from core.scene.builtin import DEFAULT_SCENE, resolve_scene

    ps = PlacementScene.build(resolve_scene(DEFAULT_SCENE))
    return ps, PosedBody.of(sample_poses("sit", 1, np.random.default_rng(0))[0])


def posa_style_scorer(ps, body, candidates: np.ndarray) -> np.ndarray:
    """The straightforward scorer: for every candidate (cell, yaw) in turn, place all scoring vertices
    and look each up in the SDF volume (trilinear), contact + penetration as POSA's code does."""
    from core.anchors.placement import YAWS, _world

    v = torch.from_numpy(body.vertices.astype(np.float32))
    contact = torch.zeros(len(v), dtype=torch.bool)
    contact[torch.from_numpy(body.support)] = True
    out = np.empty(len(candidates), np.float32)
    with torch.no_grad():
        for n, (i, j, k) in enumerate(candidates):
            xy = torch.tensor(ps.grid.center_of(np.array([i, j]))[None], dtype=torch.float32)
            d = ps.sdf(_world(v, xy, torch.tensor([2 * np.pi * k / YAWS], dtype=torch.float32)))[0]
            out[n] = float(d[contact].abs().mean() + torch.relu(-d[~contact]).mean())
    return out


def bench_heatmap(repeat: int) -> BenchResult:
    from core.anchors.placement import YAWS, score_pose

    ps, body = _studio_sit()
    rows, cols = ps.grid.shape
    full = rows * cols * YAWS
    cand = np.stack(np.unravel_index(np.random.default_rng(0).choice(full, POSA_SAMPLE, replace=False),
                                     (rows, cols, YAWS)), -1)
    posa = _ms(lambda: posa_style_scorer(ps, body, cand), 1) * full / POSA_SAMPLE
    return BenchResult(f"heatmap_one_pose_{rows}x{cols}x{YAWS}", _ms(lambda: score_pose(ps, body), repeat), 150.0,
                       {"posa_style_per_candidate": posa})


def bench_anchor(repeat: int) -> BenchResult:
    from core.anchors.pose_cvae import load_pose_cvae
    from core.anchors.refiner import load_refiner
    from core.anchors.stage import place_anchors

    ps, _ = _studio_sit()
    model, refiner = load_pose_cvae(), load_refiner()
    seeds = iter(range(10_000))
    return BenchResult("one_sit_anchor_end_to_end", _ms(lambda: place_anchors(ps, ["sit"], model, next(seeds),
                                                                             refiner=refiner), repeat), 250.0)


BENCHMARKS = (bench_heatmap, bench_anchor)
