"""core.planning.astar: optimal against networkx on random grids, valid moves, deterministic, clear errors."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest

from app.bench_paths import networkx_graph, octile
from core.data.paths import _STEPS
from core.errors import UserError
from core.planning.astar import NEIGHBOURS, GridPath, Unreachable, astar


def random_grid(seed: int, shape=(24, 31), free: float = 0.72):
    rng = np.random.default_rng(seed)
    walk = rng.random(shape) < free
    feas = rng.random((*shape, 8)).astype(np.float32)
    return rng, walk, feas


def random_ends(rng, walk):
    cells = np.argwhere(walk)
    a, b = cells[rng.choice(len(cells), 2, replace=False)]
    return (int(a[0]), int(a[1])), (int(b[0]), int(b[1]))


def path_cost(walk, cells, feas, weight) -> float:
    """Recompute a path's cost move by move, checking each move is legal."""
    total = 0.0
    for (i, j), (ni, nj) in zip(cells[:-1], cells[1:]):
        di, dj = ni - i, nj - j
        assert max(abs(di), abs(dj)) == 1, "a move jumps"
        assert walk[ni, nj], "a move enters a non-walkable cell"
        if di and dj:
            assert walk[ni, j] and walk[i, nj], "a diagonal move cuts a corner"
        d = int(np.flatnonzero((NEIGHBOURS == (di, dj)).all(axis=1))[0])
        m = 1.0 if feas is None else float(feas[i, j, d])
        total += np.hypot(di, dj) + weight * (1.0 - m)
    return total


def test_neighbour_order_is_the_route_generators():
    assert np.array_equal(NEIGHBOURS, _STEPS)


@pytest.mark.parametrize("seed", range(8))
def test_cost_matches_networkx(seed):
    rng, walk, feas = random_grid(seed)
    weight = float(rng.choice([0.0, 0.5, 1.0, 3.0]))
    use = None if seed % 4 == 0 else feas
    graph = networkx_graph(walk, use, weight)
    for _ in range(6):
        start, goal = random_ends(rng, walk)
        if not nx.has_path(graph, start, goal):
            with pytest.raises(Unreachable):
                astar(walk, start, goal, use, weight)
            continue
        expected = nx.path_weight(graph, nx.astar_path(graph, start, goal, heuristic=octile), "weight")
        path = astar(walk, start, goal, use, weight)
        assert isinstance(path, GridPath)
        assert path.cost == pytest.approx(expected, rel=1e-9, abs=1e-9)
        assert tuple(path.cells[0]) == start and tuple(path.cells[-1]) == goal
        assert walk[path.cells[:, 0], path.cells[:, 1]].all()
        assert path_cost(walk, path.cells, use, weight) == pytest.approx(path.cost, rel=1e-9)
        assert 0 < path.expanded <= walk.sum()


def test_open_floor_is_the_octile_distance():
    walk = np.ones((20, 30), bool)
    path = astar(walk, (2, 3), (15, 27))
    assert path.cost == pytest.approx(octile((2, 3), (15, 27)))
    assert len(path.cells) == 25  # max(13, 24) + 1 cells
    assert path.expanded == len(path.cells)  # ties go towards the goal: no flood of equal-f cells


def test_deterministic():
    rng, walk, feas = random_grid(3)
    start, goal = random_ends(rng, walk)
    while True:
        try:
            first = astar(walk, start, goal, feas, 1.0)
            break
        except Unreachable:
            start, goal = random_ends(rng, walk)
    again = astar(walk.copy(), start, goal, feas.copy(), 1.0)
    assert np.array_equal(first.cells, again.cells) and first.cost == again.cost
    # Standard A* on open floor has many equal-cost paths; it still picks the same one every time.
    open_floor = np.ones((15, 15), bool)
    runs = {astar(open_floor, (0, 0), (14, 9)).cells.tobytes() for _ in range(5)}
    assert len(runs) == 1


def test_start_is_goal():
    walk = np.ones((5, 5), bool)
    path = astar(walk, (2, 3), (2, 3))
    assert path.cells.tolist() == [[2, 3]] and path.cost == 0.0


def test_unreachable_names_the_cells_and_why():
    walk = np.ones((10, 12), bool)
    walk[:, 6] = False
    with pytest.raises(Unreachable, match=r"goal cell \(4, 10\).*start cell \(1, 1\).*different walkable region"):
        astar(walk, (1, 1), (4, 10))
    with pytest.raises(Unreachable, match="not walkable"):
        astar(walk, (0, 6), (4, 10))
    with pytest.raises(Unreachable, match="outside"):
        astar(walk, (1, 1), (40, 10))
    assert issubclass(Unreachable, UserError)


def test_no_squeezing_through_a_diagonal_gap():
    walk = np.ones((2, 2), bool)
    walk[0, 1] = walk[1, 0] = False
    with pytest.raises(Unreachable):
        astar(walk, (0, 0), (1, 1))


def test_feasibility_steers_and_is_checked():
    walk = np.ones((9, 20), bool)
    feas = np.ones((9, 20, 8), np.float32)
    feas[:, :, :] = 0.0
    feas[1] = 1.0  # only moves out of row 1 are free: with a heavy weight the path walks along it
    path = astar(walk, (4, 0), (4, 19), feas, weight=5.0)
    assert (path.cells[2:-3, 0] == 1).mean() > 0.8
    with pytest.raises(ValueError, match="shape"):
        astar(walk, (4, 0), (4, 19), feas[:, :, :4])
    bad = feas.copy()
    bad[0, 0, 0] = np.nan
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        astar(walk, (4, 0), (4, 19), bad)
    with pytest.raises(ValueError, match="weights"):
        astar(walk, (4, 0), (4, 19), feas, weight=-1.0)


def test_avoid_cells_cost_their_own_weight():
    walk = np.ones((3, 9), bool)
    avoid = np.zeros((3, 9), bool)
    avoid[:, 4] = True  # a band across the whole strip: it must be crossed once
    path = astar(walk, (1, 0), (1, 8), avoid=avoid, avoid_weight=100.0)
    assert path.cost == pytest.approx(8.0 + 100.0)
