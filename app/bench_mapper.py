"""Stage-2 Neural Mapper benchmarks for `scenemotion bench` (issue 5 "Performance").

One mapper path on a built-in room at 0.1 m cells: the pair's context, the mapper's forward pass,
A* on its map and smoothing (budget 30 ms); 50 diverse paths for one start/goal pair, the maps in
one batched pass (budget 1 s). The baseline, measured in the same run on the same pair, is a
standard A* path with the same smoothing (no mapper), so the ratio is what the mapper adds.
"""

from __future__ import annotations

import functools

import numpy as np
import torch

from app.bench import BenchResult, _ms

SCENE = "studio"  # the default scene, the one `render --show paths` draws
MANY = 50


@functools.cache
def _setup():
    from core.data.paths import anchor_cells
    from core.planning.mapper import MapperScene, load_mapper
    from core.planning.planner import PlanningScene
    from core.scene.builtin import resolve_scene

    scene = resolve_scene(SCENE)
    ps = PlanningScene.build(scene, 0.1)
    spots = anchor_cells(scene, ps.grid, ps.walkable)
    d = np.linalg.norm(spots[:, None] - spots[None], axis=-1)
    a, b = np.unravel_index(int(d.argmax()), d.shape)  # the walk `render --show paths` draws
    return ps, MapperScene.build(ps.walkable, ps.grid), load_mapper(), spots[a], spots[b]


def _paths(k: int):
    """A function that samples k mapper maps for the pair in one pass and plans a path on each."""
    from core.planning.mapper import sample_maps
    from core.planning.planner import plan_paths

    ps, ms, mapper, s_ij, g_ij = _setup()
    s_xy, g_xy = ps.grid.center_of(s_ij), ps.grid.center_of(g_ij)

    def run():
        maps = sample_maps(mapper, ms, s_ij, g_ij, k, torch.Generator().manual_seed(0))
        return plan_paths(ps, s_xy, g_xy, list(maps), mapper.config.weight)
    return run


def _standard_ms(repeat: int) -> float:
    from core.planning.planner import plan_paths

    ps, _, _, s_ij, g_ij = _setup()
    return _ms(lambda: plan_paths(ps, ps.grid.center_of(s_ij), ps.grid.center_of(g_ij), [None]), repeat)


def bench_mapper_path(repeat: int) -> BenchResult:
    return BenchResult("mapper_path_studio_0.1m", _ms(_paths(1), repeat), 30.0,
                       {"standard_astar_path": _standard_ms(repeat)})


def bench_mapper_many_paths(repeat: int) -> BenchResult:
    return BenchResult(f"mapper_{MANY}_paths_studio_0.1m", _ms(_paths(MANY), max(1, repeat // 2)), 1000.0,
                       {f"standard_astar_path_x{MANY}": _standard_ms(repeat) * MANY})


BENCHMARKS = (bench_mapper_path, bench_mapper_many_paths)
