"""The paper's Table 2 on unseen procedural rooms.

For each held-out start/goal pair of the human-like path dataset on test rooms (TEST_SEEDS, never
trained on), every method plans `samples` paths through the same planner (snap, A*, smoothing):
Standard A* (m = 1, one path: it is deterministic), Random Noise, Shared Noise (core.planning.noise)
and the Neural Mapper, all with the A* edge cost step + w (1 - m).

The weight w sets how strongly m bends a path. The mapper plans with the weight it was trained for
(w = 2). At that weight independent per-cell noise barely moves a path: the noise averages out along
it and the smoothing irons out the local zig-zags that remain, so Random Noise at w = 2 is neither
diverse nor unnatural, which is not the baseline the paper means (noise strong enough to make A*
wander). The noise baselines are therefore planned at NOISE_WEIGHT, fixed on train-split rooms by
`noise_sweep` (see NOISE_WEIGHT), and rows at the mapper's own weight are reported as well.

Diversity: each path is resampled by arc length; at fractions 1/6 .. 5/6 the distance to the
standard path at the same fraction; the STD of that distance over a pair's samples, averaged over
pairs. Naturalness, in place of the paper's user study, averaged over every path:
* length ratio to the shortest (string-pulled geometric shortest route between the same cells);
* turning energy: radians of heading change per metre;
* clearance: mean distance (m) from the walking line to the scene's non-floor geometry over the
  body cylinder's height band (core.data.paths.cylinder_clearance);
* human path distance: mean gap (m, matched arc-length fractions) to the nearest of the pair's
  held-out human-like routes.
Collisions counts paths whose body cylinder touches the scene anywhere (clearance below the radius,
less the grid tolerance), so every number is computed on collision-free paths or says it is not.
The held-out human-like routes themselves get a row for reference.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch

from core.data.paths import (
    CYLINDER_TOLERANCE,
    at_fractions,
    cylinder_clearance,
    dataset_routes,
    polyline_length,
    route_separation,
    turning,
)
from core.metrics.table import Table
from core.planning.mapper import MapperScene, NeuralMapper, cached_path_dataset, load_mapper, room_of, sample_maps
from core.planning.noise import random_noise, shared_noise
from core.planning.planner import PlanningScene, plan_paths

FRACTIONS = np.array([1, 2, 3, 4, 5]) / 6
FRACTION_NAMES = ("1/6", "1/3", "1/2", "2/3", "5/6")
COLUMNS = [f"STD {f}" for f in FRACTION_NAMES] + ["length ratio", "turning (rad/m)", "clearance (m)",
                                                   "human dist (m)", "collisions"]
NOISE_MAPS = {"random_noise": random_noise, "shared_noise": shared_noise}
# The noise baselines' A* weight: strong noise, i.e. the noise rather than the walking length decides the
# path. i.i.d. noise's diversity grows with w and saturates (first-passage paths through random costs
# wander only so far); this is the smallest weight of the doubling sweep 2..1024 at which Random
# Noise's mean STD reaches 95 % of its value at w = 1024, measured by `noise_sweep()` on 10 train-split
# rooms (path dataset seed 1, 20 samples): mean STD 0.129 at w = 2, 0.160 at 8, 0.172 at 16, 0.190 at
# 32, 0.186-0.196 from 64 to 1024 (the Neural Mapper at its w = 2: 0.185). Heavier weights add no
# diversity, only turning, so the smallest saturating one is the fairest to the baseline.
NOISE_WEIGHT = 32.0
HUMAN = "Human-like (held-out)"


def path_figures(points: np.ndarray, standard: np.ndarray, shortest: float, humans: list[np.ndarray],
                 ps: PlanningScene) -> dict[str, np.ndarray | float | bool]:
    """One path's figures: distance to `standard` at FRACTIONS, length ratio, turning, clearance,
    distance to the nearest human-like route, and whether the body cylinder collides."""
    clear = cylinder_clearance(ps.queries, ps.floorless, points, ps.body)
    return {"dist": np.linalg.norm(at_fractions(points, FRACTIONS) - at_fractions(standard, FRACTIONS), axis=1),
            "length_ratio": polyline_length(points) / max(shortest, 1e-9), "turning": turning(points),
            "clearance": float(clear.mean()),
            "human": min(route_separation(points, h) for h in humans) if humans else float("nan"),
            "collides": bool(clear.min() < ps.body.radius - CYLINDER_TOLERANCE)}


def _row(per_pair: list[list[dict]]) -> list[float]:
    """Table row from each pair's list of path figures."""
    std = np.mean([np.std([f["dist"] for f in paths], axis=0) for paths in per_pair], axis=0)
    flat = [f for paths in per_pair for f in paths]

    def mean(key: str) -> float:
        values = np.array([f[key] for f in flat], np.float64)
        return float(np.nanmean(values)) if np.isfinite(values).any() else float("nan")

    return [*map(float, std), mean("length_ratio"), mean("turning"), mean("clearance"), mean("human"),
            float(sum(f["collides"] for f in flat))]


@dataclass(frozen=True)
class Method:
    """A sampled row of the table: where its feasibility maps come from and the A* weight it plans with."""

    maps: str  # "neural_mapper" or a key of NOISE_MAPS
    weight: float


def _evaluate(arrays: dict[str, np.ndarray], methods: dict[str, Method], samples: int, seed: int,
              mapper: NeuralMapper, progress: Callable[[str], None] | None) -> tuple[dict[str, list[list[dict]]], int]:
    """Every pair of a path dataset planned by Standard A* and by each method, `samples` paths each:
    ({row name: per-pair path figures}, pairs). Rows "Standard" and "Human-like (held-out)" come first and last."""
    from core.scene.procedural import generate_room

    rng = np.random.default_rng([seed, 2])
    gen = torch.Generator().manual_seed(seed)
    results: dict[str, list[list[dict]]] = {name: [] for name in ["Standard", *methods, HUMAN]}
    pairs_done = 0
    for room, room_seed in enumerate(arrays["room_seed"]):
        grid, mask = room_of(arrays, room)
        ps = PlanningScene.build(generate_room(int(room_seed)), grid.cell)
        if ps.grid.shape != grid.shape or not np.array_equal(ps.walkable, mask):
            raise RuntimeError(f"room {room_seed}: the planner's walkable grid differs from the dataset's")
        ms = MapperScene.build(ps.walkable, ps.grid)
        for pair in np.flatnonzero(arrays["pair_room"] == room):
            if progress:
                progress(f"table 2: room {room + 1}/{len(arrays['room_seed'])}, pair {pairs_done + 1}")
            s_ij, g_ij = arrays["start_ij"][pair], arrays["goal_ij"][pair]
            s_xy, g_xy = ps.grid.center_of(s_ij), ps.grid.center_of(g_ij)
            humans = [h.astype(np.float64) for h in dataset_routes(arrays, pair)]
            shortest = float(arrays["route_shortest"][arrays["route_pair"] == pair][0])
            standard = plan_paths(ps, s_xy, g_xy, [None])[0].points
            paths = {"Standard": [standard], HUMAN: humans}
            for name, m in methods.items():
                maps = (sample_maps(mapper, ms, s_ij, g_ij, samples, gen) if m.maps == "neural_mapper"
                        else NOISE_MAPS[m.maps](ps.grid.shape, samples, rng))
                paths[name] = [p.points for p in plan_paths(ps, s_xy, g_xy, list(maps), m.weight)]
            for name, pts in paths.items():
                results[name].append([path_figures(p, standard, shortest, humans if name != HUMAN else [], ps)
                                      for p in pts])
            pairs_done += 1
    return results, pairs_done


def table2(scenes: int = 10, samples: int = 50, seed: int = 0, progress: Callable[[str], None] | None = None,
           mapper: NeuralMapper | None = None, weight: float | None = None,
           noise_weight: float = NOISE_WEIGHT) -> Table:
    """Table 2 on the first `scenes` test rooms, `samples` paths per method and start/goal pair.

    `mapper` defaults to the shipped checkpoint, `weight` (the mapper's A* weight) to the one it was
    trained for; the noise baselines plan at `noise_weight`, and again at `weight` in extra rows.
    """
    from core.paths import CACHE

    mapper = mapper or load_mapper()
    weight = mapper.config.weight if weight is None else weight
    arrays, card = cached_path_dataset(seed, scenes, "test", CACHE)
    methods = {"Random Noise": Method("random_noise", noise_weight),
               "Shared Noise": Method("shared_noise", noise_weight), "Neural Mapper": Method("neural_mapper", weight),
               f"Random Noise (w = {weight:g})": Method("random_noise", weight),
               f"Shared Noise (w = {weight:g})": Method("shared_noise", weight)}
    results, pairs_done = _evaluate(arrays, methods, samples, seed, mapper, progress)
    rows = {name: _row(r) for name, r in results.items()}
    notes = [f"{pairs_done} start/goal pairs of the held-out human-like path dataset on {len(arrays['room_seed'])} "
             f"unseen test rooms (seeds {int(arrays['room_seed'][0])}..{int(arrays['room_seed'][-1])}); {samples} "
             "paths per pair for each sampled method (Standard A* is deterministic: one).",
             "STD: standard deviation over a pair's samples of the distance (m) to the standard A* path at each arc-"
             "length fraction, averaged over pairs. Naturalness: means over all paths.",
             f"Every sampled method plans with the A* cost step + w (1 - m): the Neural Mapper at w = {weight:g} (its "
             f"training weight), Random and Shared Noise at w = {noise_weight:g} (strong noise: the weight at which "
             "Random Noise's diversity saturates on train-split rooms, core.planning.evaluate.NOISE_WEIGHT) and, in "
             f"the rows marked so, at the mapper's w = {weight:g}.",
             "Human-like (held-out): the generator's routes for the same pairs, for reference (human dist: n/a).",
             "Collisions: paths (of all sampled) whose body cylinder touches the scene."]
    setup = {"scenes": len(arrays["room_seed"]), "room_seeds": [int(s) for s in arrays["room_seed"]],
             "pairs": pairs_done, "samples": samples, "seed": seed, "weight": weight, "noise_weight": noise_weight,
             "held_out": {k: card[k] for k in ("kind", "seed", "split", "count", "generator_version")},
             "methods": {name: {"maps": m.maps, "weight": m.weight} for name, m in methods.items()}}
    return Table("Table 2: path diversity and naturalness on unseen rooms", COLUMNS, rows, notes, setup)


def noise_sweep(weights: tuple[float, ...] = tuple(2.0 ** np.arange(1, 11)), rooms: int = 10, samples: int = 20,
                seed: int = 1, mapper: NeuralMapper | None = None,
                progress: Callable[[str], None] | None = None) -> Table:
    """Table 2's figures for Random Noise at each A* weight in `weights`, and the Neural Mapper at
    its own, on `rooms` train-split rooms (path dataset `seed`): how NOISE_WEIGHT was chosen, never
    on the test rooms Table 2 reports."""
    from core.paths import CACHE

    mapper = mapper or load_mapper()
    arrays, _ = cached_path_dataset(seed, rooms, "train", CACHE)
    methods = {f"Random Noise (w = {w:g})": Method("random_noise", float(w)) for w in weights}
    methods["Neural Mapper"] = Method("neural_mapper", mapper.config.weight)
    results, pairs_done = _evaluate(arrays, methods, samples, seed, mapper, progress)
    notes = [f"{pairs_done} start/goal pairs on {rooms} train-split rooms (path dataset seed {seed}), {samples} "
             f"paths per pair; the Neural Mapper at w = {mapper.config.weight:g}."]
    return Table("Random Noise strength sweep (train rooms)", COLUMNS, {n: _row(r) for n, r in results.items()},
                 notes, {"rooms": rooms, "samples": samples, "seed": seed, "weights": [float(w) for w in weights]})
