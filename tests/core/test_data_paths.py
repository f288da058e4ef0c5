"""Human-like path data for stage 2 (core/data/paths.py): Dijkstra against brute force, and routes in
held-out procedural rooms checked against the scene geometry itself.

Collision threshold. The body is `HumanCylinder()` (radius 0.22 m). The routes are planned on the
walkable grid only (no scene queries are passed, so the module's own geometric filter is off) and
then checked here against the mesh: at every resampled point, the scene's signed distance at
heights 0.25..1.6 m, and the distance to everything but the floor over the cylinder's whole band
0.1..1.7 m, must be >= 0.20 m, the radius less 2 cm of grid tolerance (a point between cell
centres may sit a little closer to an obstacle than the centre the walkable test measured). The
full-scene signed distance starts at 0.25 m, not lower, because the floor slab is itself geometry:
at 0.15 m above it the signed distance can never exceed 0.15 m.
"""

from __future__ import annotations

import heapq
import itertools

import numpy as np
import pytest

from core.data import paths as P
from core.scene import labels as L
from core.scene.grid import FloorGrid, HumanCylinder, walkable
from core.scene.procedural import TEST_SEEDS, generate_room
from core.scene.queries import SceneQueries
from core.scene.scene import Scene

BODY = HumanCylinder()
CLEARANCE = BODY.radius - 0.02  # see the module docstring
ROOM_SEEDS = (TEST_SEEDS[0], TEST_SEEDS[3], TEST_SEEDS[4])  # a bedroom, a living room, a studio
PAIRS, K = 2, 5


# ------------------------------------------------------------------------------------------------
# Graph search on tiny grids


def brute_force(mask: np.ndarray, cost: np.ndarray, start, goal) -> float:
    """Textbook heap Dijkstra with the module's rules: 8 neighbours, a diagonal needs both side
    cells walkable, a step costs its length x the mean cost of its two cells."""
    rows, cols = mask.shape
    best = {tuple(start): 0.0}
    heap = [(0.0, tuple(start))]
    done = set()
    while heap:
        d, (i, j) = heapq.heappop(heap)
        if (i, j) in done:
            continue
        done.add((i, j))
        if (i, j) == tuple(goal):
            return d
        for di, dj in itertools.product((-1, 0, 1), repeat=2):
            a, b = i + di, j + dj
            if (di, dj) == (0, 0) or not (0 <= a < rows and 0 <= b < cols) or not mask[a, b]:
                continue
            if di and dj and not (mask[i + di, j] and mask[i, j + dj]):
                continue
            nd = d + np.hypot(di, dj) * 0.5 * (cost[i, j] + cost[a, b])
            if nd < best.get((a, b), np.inf):
                best[(a, b)] = nd
                heapq.heappush(heap, (nd, (a, b)))
    return np.inf


def path_cost(ij: np.ndarray, mask: np.ndarray, cost: np.ndarray) -> float:
    """Cost of a cell path, asserting every step is a legal move."""
    total = 0.0
    for (i, j), (a, b) in zip(ij[:-1], ij[1:]):
        di, dj = a - i, b - j
        assert max(abs(di), abs(dj)) == 1 and mask[i, j] and mask[a, b]
        if di and dj:
            assert mask[i + di, j] and mask[i, j + dj], "a diagonal step cut a corner"
        total += np.hypot(di, dj) * 0.5 * (cost[i, j] + cost[a, b])
    return total


@pytest.mark.parametrize("seed", range(12))
def test_dijkstra_matches_brute_force(seed):
    rng = np.random.default_rng(seed)
    mask = rng.random((7, 9)) > 0.3
    cost = rng.uniform(0.5, 3.0, mask.shape) if seed % 2 else np.ones(mask.shape)
    free = np.argwhere(mask)
    start, goal = free[rng.choice(len(free), 2, replace=False)]
    expected = brute_force(mask, cost, start, goal)
    if not np.isfinite(expected):
        with pytest.raises(ValueError, match="cannot be reached"):
            P.shortest_path(mask, start, goal, cost)
        return
    ij, length = P.shortest_path(mask, start, goal, cost)
    assert tuple(ij[0]) == tuple(start) and tuple(ij[-1]) == tuple(goal)
    assert path_cost(ij, mask, cost) == pytest.approx(expected, abs=1e-9)
    assert length == pytest.approx(P.path_length(ij))
    if seed % 2 == 0:  # unit cost: the geometric length is the optimum itself
        assert length == pytest.approx(expected, abs=1e-9)


def test_shortest_path_rejects_bad_cells():
    mask = np.ones((4, 4), bool)
    mask[1, 1] = False
    with pytest.raises(ValueError, match="not a walkable cell"):
        P.shortest_path(mask, (1, 1), (3, 3))
    with pytest.raises(ValueError, match="not a walkable cell"):
        P.shortest_path(mask, (0, 0), (9, 9))
    with pytest.raises(ValueError, match="cost must be"):
        P.shortest_path(mask, (0, 0), (3, 3), np.zeros((4, 4)))


def test_no_corner_cutting():
    # Two walkable cells touching only at a corner are not neighbours.
    mask = np.array([[1, 0], [0, 1]], bool)
    with pytest.raises(ValueError, match="cannot be reached"):
        P.shortest_path(mask, (0, 0), (1, 1))


def test_distance_field_is_exact():
    rng = np.random.default_rng(3)
    mask = rng.random((9, 11)) > 0.25
    grid = FloorGrid(np.array([1.0, -2.0]), 0.1, mask.shape)
    field = P.distance_field(mask, grid)
    # Brute force: distance to the nearest blocked cell, with a ring of blocked cells around the grid.
    ii, jj = np.mgrid[-1:10, -1:12]
    inside = (ii >= 0) & (ii < 9) & (jj >= 0) & (jj < 11)
    blocked = ~inside
    blocked[1:-1, 1:-1] |= ~mask
    bi, bj = ii[blocked], jj[blocked]
    for i, j in np.argwhere(mask):
        assert field[i, j] == pytest.approx(0.1 * np.hypot(bi - i, bj - j).min())
    assert (field[~mask] == 0).all()


# ------------------------------------------------------------------------------------------------
# Polyline measures


def test_polyline_measures():
    line = np.column_stack([np.linspace(0, 3, 61), np.zeros(61)])
    assert P.turning(line) == 0.0
    assert P.route_separation(line, line + [0.0, 0.4]) == pytest.approx(0.4)
    arc = np.column_stack([np.cos(t := np.linspace(0, np.pi / 2, 400)), np.sin(t)]) * 2.0
    assert P.turning(arc) == pytest.approx(0.5, rel=1e-2)  # 1 / radius
    assert P.regress(line, line) == 0.0
    hook = np.concatenate([line, line[::-1][1:21]])  # walks 1 m back at the end
    assert P.regress(hook, line) == pytest.approx(1.0 / 4.0, rel=0.05)
    pts = P.resample(arc, 0.05)
    assert np.linalg.norm(np.diff(pts, axis=0), axis=1).max() <= 0.05 + 1e-9
    assert P.polyline_length(pts) == pytest.approx(np.pi, rel=1e-3)


def test_different_sides_of_an_island():
    mask = np.ones((30, 30), bool)
    mask[12:18, 12:18] = False  # a free-standing block
    grid = FloorGrid(np.zeros(2), 0.1, mask.shape)
    islands = P.obstacle_islands(mask, grid)
    assert len(islands) == 1 and np.allclose(islands[0], [1.5, 1.5], atol=0.1)
    a, b = np.array([0.5, 1.5]), np.array([2.5, 1.5])
    above = np.array([a, [1.0, 2.2], [2.0, 2.2], b])
    below = above * [1, -1] + [0, 3.0]
    higher = above + [[0, 0], [0, 0.1], [0, 0.1], [0, 0]]
    assert P.different_sides(above, below, islands)
    assert not P.different_sides(above, higher, islands)
    assert P.routes_distinct(above, below, islands, 5.0)  # however close, other side counts


# ------------------------------------------------------------------------------------------------
# Routes in held-out rooms


@pytest.fixture(scope="module")
def rooms():
    out = []
    for seed in ROOM_SEEDS:
        scene = generate_room(seed)
        q = SceneQueries(scene)
        grid = FloorGrid.for_scene(scene)
        mask = walkable(q, grid, BODY)
        keep = scene.face_labels != L.FLOOR
        floorless = SceneQueries(Scene("floorless", scene.vertices, scene.faces[keep], scene.labels))
        rng = np.random.default_rng(seed)
        pairs = []
        for _ in range(PAIRS):
            start, goal = P.sample_start_goal(mask, grid, rng, min_dist=2.0)
            pairs.append((start, goal, P.sample_routes(grid, mask, start, goal, rng, K)))
        out.append((seed, scene, q, floorless, grid, mask, pairs))
    return out


def all_routes(rooms):
    for seed, scene, q, floorless, grid, mask, pairs in rooms:
        for start, goal, routes in pairs:
            for r in routes:
                yield seed, q, floorless, grid, mask, start, goal, r


def test_every_pair_has_routes(rooms):
    counts = [len(routes) for *_, pairs in rooms for _, _, routes in pairs]
    assert min(counts) >= 1 and max(counts) <= K
    assert sum(counts) >= 2 * len(counts)  # these rooms offer at least two ways on average


def test_routes_stay_on_walkable_cells(rooms):
    for seed, q, floorless, grid, mask, start, goal, r in all_routes(rooms):
        ij = np.floor((r.points[:, ::-1] - grid.origin[::-1]) / grid.cell).astype(int)
        assert ((ij >= 0) & (ij < grid.shape)).all(), seed
        assert mask[ij[:, 0], ij[:, 1]].all(), f"room {seed}: a route point leaves the walkable cells"
        assert np.linalg.norm(np.diff(r.points, axis=0), axis=1).max() <= 0.05 + 1e-9


def test_routes_keep_the_body_clear_of_the_scene(rooms):
    for seed, q, floorless, grid, mask, start, goal, r in all_routes(rooms):
        z = np.linspace(0.25, 1.6, 7)
        p = np.stack([np.column_stack([r.points, np.full(len(r.points), zz)]) for zz in z])
        sdf = q.signed_distance(p)
        assert sdf.min() >= CLEARANCE, f"room {seed}: scene SDF {sdf.min():.3f} m along a route"
        z = np.linspace(BODY.z_bottom, BODY.z_top, 9)
        p = np.stack([np.column_stack([r.points, np.full(len(r.points), zz)]) for zz in z])
        d = np.where(q.occupancy(p), -1.0, floorless.distance(p))
        assert d.min() >= CLEARANCE, f"room {seed}: {d.min():.3f} m from furniture or walls"


def test_route_lengths_and_ends(rooms):
    for seed, q, floorless, grid, mask, start, goal, r in all_routes(rooms):
        assert tuple(grid.cell_of(r.points[0])) == tuple(start)
        assert tuple(grid.cell_of(r.points[-1])) == tuple(goal)
        assert np.allclose(r.points[0], grid.center_of(start)) and np.allclose(r.points[-1], grid.center_of(goal))
        assert tuple(r.cells[0]) == tuple(start) and tuple(r.cells[-1]) == tuple(goal)
        path_cost(r.cells, mask, np.ones(mask.shape))  # a legal grid path
        assert r.length == pytest.approx(P.polyline_length(r.points))
        straight = np.linalg.norm(grid.center_of(goal) - grid.center_of(start))
        assert straight - 1e-6 <= r.shortest_length <= r.length + 1e-6
        assert r.length <= 1.6 * r.shortest_length
        assert r.clearance_mean > 0 and r.turning >= 0


def test_shortest_length_is_the_taut_route(rooms):
    seed, scene, q, floorless, grid, mask, pairs = rooms[0]
    for start, goal, routes in pairs:
        ref = P.shortest_route(mask, grid, start, goal)
        _, grid_len = P.shortest_path(mask, start, goal, cell=grid.cell)
        assert ref.length <= grid_len + 1e-9  # any-angle pulling only shortens the grid path
        assert all(r.shortest_length == pytest.approx(ref.length) for r in routes)


def test_routes_of_a_pair_are_distinct(rooms):
    for seed, scene, q, floorless, grid, mask, pairs in rooms:
        islands = P.obstacle_islands(mask, grid)
        for start, goal, routes in pairs:
            sep = P.separation_threshold(routes[0].shortest_length)
            for a, b in itertools.combinations(routes, 2):
                assert P.routes_distinct(a.points, b.points, islands, sep), f"room {seed}: two routes alike"


def test_routes_are_natural(rooms):
    cfg = P.RouteConfig()
    for seed, scene, q, floorless, grid, mask, pairs in rooms:
        islands = P.obstacle_islands(mask, grid)
        for start, goal, routes in pairs:
            ref = P.shortest_route(mask, grid, start, goal)
            for r in routes:
                assert P.sharpest_turn(r.points) <= cfg.max_turn
                assert r.smoothing in ("spline", "string_pulled")
                if not P.different_sides(r.points, ref.points, islands):  # no needless detour or backtracking
                    assert r.length <= cfg.max_excess * ref.length + 1e-9
                    assert P.regress(r.points, ref.points) <= cfg.max_regress


def test_sample_routes_is_seeded(rooms):
    seed, scene, q, floorless, grid, mask, pairs = rooms[1]
    start, goal, _ = pairs[0]
    a = P.sample_routes(grid, mask, start, goal, np.random.default_rng(5), 3)
    b = P.sample_routes(grid, mask, start, goal, np.random.default_rng(5), 3)
    assert len(a) == len(b) and all(np.array_equal(x.points, y.points) for x, y in zip(a, b))
    with pytest.raises(ValueError, match="same cell"):
        P.sample_routes(grid, mask, start, start, np.random.default_rng(0), 3)


def test_sample_start_goal(rooms):
    seed, scene, q, floorless, grid, mask, pairs = rooms[2]
    main = P.main_component(mask)
    for s in range(20):
        a, b = P.sample_start_goal(mask, grid, np.random.default_rng(s), min_dist=2.0)
        assert main[tuple(a)] and main[tuple(b)]
        assert np.linalg.norm(grid.center_of(a) - grid.center_of(b)) >= 2.0 - 1e-9
    with pytest.raises(ValueError, match="apart"):
        P.sample_start_goal(mask, grid, np.random.default_rng(0), min_dist=50.0)


# ------------------------------------------------------------------------------------------------
# The dataset


def test_dataset_layout_and_regeneration():
    seeds = [TEST_SEEDS[1], TEST_SEEDS[5]]
    arrays, summary = P.make_path_dataset(seeds, pairs_per_room=2, routes_per_pair=3, rng_seed=11)
    again, summary2 = P.make_path_dataset(seeds, pairs_per_room=2, routes_per_pair=3, rng_seed=11)
    assert arrays.keys() == again.keys() and summary == summary2
    for key in arrays:
        assert arrays[key].dtype == again[key].dtype and np.array_equal(arrays[key], again[key]), key
    assert summary["rooms"] == 2 and summary["pairs"] == 4 and summary["split"] == "test"
    r = summary["routes"]
    assert len(arrays["route_pair"]) == r and arrays["route_offsets"][-1] == len(arrays["points"])
    assert arrays["cell_offsets"][-1] == len(arrays["cells"]) and len(arrays["route_offsets"]) == r + 1
    assert np.array_equal(arrays["room_seed"], seeds) and (np.diff(arrays["route_pair"]) >= 0).all()
    assert (arrays["route_length"] <= 1.6 * arrays["route_shortest"] + 1e-5).all()
    for p in range(summary["pairs"]):
        room = arrays["pair_room"][p]
        shape = tuple(arrays["grid_shape"][room])
        walk = arrays["walkable"][arrays["walkable_offsets"][room]:arrays["walkable_offsets"][room + 1]].reshape(shape)
        grid = FloorGrid(arrays["grid_origin"][room], float(arrays["grid_cell"][room]), shape)
        for pts in P.dataset_routes(arrays, p):
            assert np.allclose(pts[0], arrays["start_xy"][p], atol=1e-5)
            assert np.allclose(pts[-1], arrays["goal_xy"][p], atol=1e-5)
            assert P.in_walkable(walk, grid, pts.astype(np.float64)).all()
    # A room's paths depend only on (rng_seed, room seed), not on the other rooms listed.
    alone, _ = P.make_path_dataset(seeds[1:], pairs_per_room=2, routes_per_pair=3, rng_seed=11)
    first = arrays["route_offsets"][np.flatnonzero(arrays["pair_room"][arrays["route_pair"]] == 1)[0]]
    assert np.array_equal(alone["points"], arrays["points"][first:])
    other, _ = P.make_path_dataset(seeds[1:], pairs_per_room=2, routes_per_pair=3, rng_seed=12)
    assert not (np.array_equal(other["start_ij"], alone["start_ij"])
                and np.array_equal(other["points"], alone["points"]))


def test_split_seeds():
    assert P.split_seeds("test", 3) == [TEST_SEEDS[0], TEST_SEEDS[1], TEST_SEEDS[2]]
    assert P.split_seeds("train", 2) == [0, 1]
    with pytest.raises(ValueError):
        P.split_seeds("val", 2)
