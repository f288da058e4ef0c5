"""The paper's Table 2 (DESIGN.md §7 "Path diversity") on unseen procedural rooms.

For each held-out start/goal pair of the human-like path dataset on test rooms (TEST_SEEDS, never
trained on), every method plans `samples` paths through the same planner (snap, A*, smoothing):
Standard A* (m = 1, one path: it is deterministic), Random Noise, Shared Noise (core.planning.noise)
and the Neural Mapper, the last three with the same A* weight (the mapper's), so only m differs.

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

import numpy as np
import torch

from core.data.paths import (
    CYLINDER_TOLERANCE,
    at_fractions,
    cylinder_clearance,
    dataset_routes,
    floorless_queries,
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
METHODS = {"standard": "Standard", "random_noise": "Random Noise", "shared_noise": "Shared Noise",
           "neural_mapper": "Neural Mapper", "human": "Human-like (held-out)"}


def path_figures(points: np.ndarray, standard: np.ndarray, shortest: float, humans: list[np.ndarray],
                 ps: PlanningScene, floorless) -> dict[str, np.ndarray | float | bool]:
    """One path's figures: distance to `standard` at FRACTIONS, length ratio, turning, clearance,
    distance to the nearest human-like route, and whether the body cylinder collides."""
    clear = cylinder_clearance(ps.queries, floorless, points, ps.body)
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


def table2(scenes: int = 10, samples: int = 50, seed: int = 0, progress: Callable[[str], None] | None = None,
           mapper: NeuralMapper | None = None, weight: float | None = None) -> Table:
    """Table 2 on the first `scenes` test rooms, `samples` paths per method and start/goal pair.

    `mapper` defaults to the shipped checkpoint, `weight` to the A* weight it was trained for.
    """
    from core.paths import CACHE
    from core.scene.procedural import generate_room

    mapper = mapper or load_mapper()
    weight = mapper.config.weight if weight is None else weight
    arrays, card = cached_path_dataset(seed, scenes, "test", CACHE)
    rng = np.random.default_rng([seed, 2])
    gen = torch.Generator().manual_seed(seed)
    results: dict[str, list[list[dict]]] = {m: [] for m in METHODS}
    pairs_done = 0
    for room, room_seed in enumerate(arrays["room_seed"]):
        grid, mask = room_of(arrays, room)
        ps = PlanningScene.build(generate_room(int(room_seed)), grid.cell)
        if ps.grid.shape != grid.shape or not np.array_equal(ps.walkable, mask):
            raise RuntimeError(f"room {room_seed}: the planner's walkable grid differs from the dataset's")
        floorless = floorless_queries(ps.scene)
        ms = MapperScene.build(ps.walkable, ps.grid)
        for pair in np.flatnonzero(arrays["pair_room"] == room):
            if progress:
                progress(f"table 2: room {room + 1}/{len(arrays['room_seed'])}, pair {pairs_done + 1}")
            s_ij, g_ij = arrays["start_ij"][pair], arrays["goal_ij"][pair]
            s_xy, g_xy = ps.grid.center_of(s_ij), ps.grid.center_of(g_ij)
            humans = [h.astype(np.float64) for h in dataset_routes(arrays, pair)]
            shortest = float(arrays["route_shortest"][arrays["route_pair"] == pair][0])
            standard = plan_paths(ps, s_xy, g_xy, [None])[0].points
            maps = {"random_noise": random_noise(ps.grid.shape, samples, rng),
                    "shared_noise": shared_noise(ps.grid.shape, samples, rng),
                    "neural_mapper": sample_maps(mapper, ms, s_ij, g_ij, samples, gen)}
            paths = {"standard": [standard], "human": humans,
                     **{m: [p.points for p in plan_paths(ps, s_xy, g_xy, list(f), weight)] for m, f in maps.items()}}
            for m, pts in paths.items():
                results[m].append([path_figures(p, standard, shortest, humans if m != "human" else [], ps, floorless)
                                   for p in pts])
            pairs_done += 1
    rows = {METHODS[m]: _row(r) for m, r in results.items()}
    notes = [f"{pairs_done} start/goal pairs of the held-out human-like path dataset on {len(arrays['room_seed'])} "
             f"unseen test rooms (seeds {int(arrays['room_seed'][0])}..{int(arrays['room_seed'][-1])}); {samples} "
             "paths per pair for each sampled method (Standard A* is deterministic: one).",
             "STD: standard deviation over a pair's samples of the distance (m) to the standard A* path at each arc-"
             "length fraction, averaged over pairs. Naturalness: means over all paths.",
             "Random Noise, Shared Noise and Neural Mapper plan with the same A* cost step + w (1 - m), "
             f"w = {weight:g}.",
             "Human-like (held-out): the generator's routes for the same pairs, for reference (human dist: n/a).",
             "Collisions: paths (of all sampled) whose body cylinder touches the scene."]
    setup = {"scenes": len(arrays["room_seed"]), "room_seeds": [int(s) for s in arrays["room_seed"]],
             "pairs": pairs_done, "samples": samples, "seed": seed, "weight": weight,
             "held_out": {k: card[k] for k in ("kind", "seed", "split", "count", "generator_version")},
             "methods": {v: k for k, v in METHODS.items()}}
    return Table("Table 2: path diversity and naturalness on unseen rooms", COLUMNS, rows, notes, setup)
