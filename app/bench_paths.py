"""Stage-2 benchmarks for `scenemotion bench` (issue 5): our A* against pyastar2d (C++) and networkx.

The costs are node-based (m(p, q) depends only on q, noise in [0, 1]) because that is all pyastar2d
can express: it charges weights[q] for entering q. Its model still differs a little from ours (a
diagonal move costs the same as a straight one and may cut corners), so the paths differ slightly;
the grid, the cost field and the queries are the same. networkx searches exactly our graph and costs.
"""

from __future__ import annotations

import numpy as np

from app.bench import BenchResult, _ms

SCENE = "apartment"  # the largest built-in room
PAIRS = 20  # timed together: one query takes ~0.15 ms, below the report's 0.1 ms resolution
WEIGHT = 1.0


def node_feasibility(m: np.ndarray) -> np.ndarray:
    """(R, C, 8) feasibility of each move = m of the cell it enters (0 off the grid)."""
    from core.planning.astar import NEIGHBOURS

    rows, cols = m.shape
    pad = np.pad(m, 1)
    return np.stack([pad[1 + di:1 + di + rows, 1 + dj:1 + dj + cols] for di, dj in NEIGHBOURS], axis=-1)


def networkx_graph(walk: np.ndarray, feas: np.ndarray | None = None, weight: float = 1.0):
    """Our search graph as a networkx DiGraph: no corner cutting, cost = length + weight * (1 - m)
    (m = 1 where `feas` is None). Nodes are (i, j) tuples."""
    import networkx as nx

    from core.planning.astar import NEIGHBOURS

    g = nx.DiGraph()
    g.add_nodes_from((int(i), int(j)) for i, j in np.argwhere(walk))
    rows, cols = walk.shape
    for i, j in np.argwhere(walk):
        for d, (di, dj) in enumerate(NEIGHBOURS):
            ni, nj = i + di, j + dj
            if not (0 <= ni < rows and 0 <= nj < cols and walk[ni, nj]):
                continue
            if di and dj and not (walk[ni, j] and walk[i, nj]):
                continue
            m = 1.0 if feas is None else float(feas[i, j, d])
            g.add_edge((int(i), int(j)), (int(ni), int(nj)), weight=float(np.hypot(di, dj)) + weight * (1.0 - m))
    return g


def octile(a, b) -> float:
    """Our heuristic, for networkx: octile distance between (i, j) cells."""
    di, dj = abs(a[0] - b[0]), abs(a[1] - b[1])
    return max(di, dj) + (np.sqrt(2.0) - 1.0) * min(di, dj)


def bench_astar(repeat: int) -> BenchResult:
    import networkx as nx
    import pyastar2d

    from core.data.paths import main_component
    from core.planning.astar import astar
    from core.scene.builtin import resolve_scene
    from core.scene.grid import FloorGrid, walkable
    from core.scene.queries import SceneQueries

    scene = resolve_scene(SCENE)
    grid = FloorGrid.for_scene(scene, 0.1)
    walk = walkable(SceneQueries(scene), grid)
    rng = np.random.default_rng(0)
    free = np.argwhere(main_component(walk))
    pairs = []
    while len(pairs) < PAIRS:  # walks of at least 3 m across the room
        a, b = free[rng.integers(len(free), size=2)]
        if np.linalg.norm(a - b) * grid.cell >= 3.0:
            pairs.append((tuple(int(v) for v in a), tuple(int(v) for v in b)))
    m = rng.random(walk.shape).astype(np.float32)
    feas = node_feasibility(m)
    weights = np.where(walk, 1.0 + WEIGHT * (1.0 - m), np.inf).astype(np.float32)
    graph = networkx_graph(walk, feas, WEIGHT)

    def ours():
        for a, b in pairs:
            astar(walk, a, b, feas, WEIGHT)

    def cpp():
        for a, b in pairs:
            pyastar2d.astar_path(weights, a, b, allow_diagonal=True)

    def networkx():
        for a, b in pairs:
            nx.astar_path(graph, a, b, heuristic=octile, weight="weight")

    cpp_ms = _ms(cpp, repeat)
    # Budget (issue 5): at most 2x the C++ A*'s time, measured in the same run.
    return BenchResult(f"astar_{SCENE}_0.1m_{PAIRS}_paths", _ms(ours, repeat), 2.0 * cpp_ms, {
        "pyastar2d_cpp": cpp_ms,
        "networkx_astar_path": _ms(networkx, max(1, repeat // 2)),
    })


BENCHMARKS = (bench_astar,)
