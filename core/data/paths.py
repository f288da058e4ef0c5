"""Human-like paths in procedural rooms: the Neural Mapper's training data and the held-out paths
stage 2 is judged against.

A person walking from A to B does not take *the* shortest grid path: they keep some distance from
furniture when there is room, turn smoothly, sometimes swing wide through open floor, and on
another day pass the table on its other side. `sample_routes` draws such routes for one start/goal
pair of floor-grid cells. Every candidate is an 8-connected Dijkstra path
(scipy.sparse.csgraph, no corner cutting) on its own random cost field:

* a clearance preference: cells with less than c* margin (drawn per route) cost more;
* a guide: the shortest route bowed sideways by a smooth bump of random size, sign and peak
  position (its size drawn far from the bows of the routes already kept), which the path is drawn
  towards, so routes take different lanes through open floor;
* faint low-frequency noise;
* where free-standing obstacles exist (a table with its chairs in mid-room), sometimes the guide
  is instead the taut way round the *other* side of one: through a via cell chosen (by winding
  number) among those that put the obstacle on the other hand, far from the kept routes.

The grid path is made natural by string-pulling (line of sight over the walkable mask that never
drops below the margin the path chose, and stays within 8-20 cm of its course) and a
smoothing spline (scipy.interpolate) resampled every `spacing` metres by arc length, checked to
stay on walkable cells; where every spline cuts a corner the pulled polyline is used instead.

A candidate is rejected when it is longer than `max_ratio` x the shortest route, a detour (longer
than `max_excess` x the taut route on its own side of everything), a wiggle (turns much more than
that taut route), turns too sharply, backtracks, or (given the scene) lets the body cylinder touch
the scene; and when it is not distinct from a kept route (`routes_distinct`: a mean gap at
matched arc-length fractions above `separation_threshold` -- 0.3 m, or 0.1 x the walk's length
for short walks -- or passing a free-standing obstacle on the other side). Fewer than k routes come
back where a room offers fewer distinct natural ways.

Clearance ("margin") is `distance_field`'s: metres from a point to the nearest non-walkable cell
centre. The walkable mask already keeps the person's cylinder off everything, so the margin is
roughly the gap between the body's side and the furniture (within a cell); add the cylinder's
radius for the distance from the body's centre line.

Grid conventions are `core.scene.grid`'s: cells (i, j) = (row along +y, col along +x), points are
world (x, y) metres. Every random choice comes from an explicit `numpy.random.Generator`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit
from scipy import ndimage
from scipy.interpolate import splev, splprep
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components, dijkstra

from core.parallel import ordered_map
from core.scene.grid import FloorGrid, HumanCylinder

# The 8 neighbour steps (di, dj).
_STEPS = np.array([(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)])


# ------------------------------------------------------------------------------------------------
# Grid fields and graph search


def distance_field(walk_mask: np.ndarray, grid: FloorGrid) -> np.ndarray:
    """(rows, cols) metres from each walkable cell centre to the nearest non-walkable cell centre
    (cells outside the grid count as non-walkable); 0 on non-walkable cells. Exact on the grid."""
    mask = np.asarray(walk_mask, bool)
    padded = np.pad(mask, 1, constant_values=False)
    return (ndimage.distance_transform_edt(padded)[1:-1, 1:-1] * grid.cell).astype(np.float64)


def clearance_at(field_: np.ndarray, grid: FloorGrid, xy: np.ndarray) -> np.ndarray:
    """Bilinear interpolation of a per-cell field (e.g. `distance_field`) at (..., 2) world points;
    0 outside the grid."""
    xy = np.asarray(xy, np.float64)
    rc = (xy[..., ::-1] - grid.origin[::-1]) / grid.cell - 0.5
    flat = rc.reshape(-1, 2).T
    vals = ndimage.map_coordinates(field_, flat, order=1, mode="constant", cval=0.0)
    return vals.reshape(xy.shape[:-1])


def in_walkable(walk_mask: np.ndarray, grid: FloorGrid, xy: np.ndarray) -> np.ndarray:
    """(...) bool: each world point lies inside the grid, in a walkable cell."""
    xy = np.asarray(xy, np.float64)
    ij = np.floor((xy[..., ::-1] - grid.origin[::-1]) / grid.cell).astype(np.int64)
    inside = np.all((ij >= 0) & (ij < np.array(walk_mask.shape)), axis=-1)
    ij = np.clip(ij, 0, np.array(walk_mask.shape) - 1)
    return inside & walk_mask[ij[..., 0], ij[..., 1]]


class GridGraph:
    """The 8-connected, no-corner-cutting graph of a walkable mask, built once and searched with
    many cost fields. Node ids number the walkable cells in row-major order."""

    def __init__(self, walk_mask: np.ndarray) -> None:
        mask = np.asarray(walk_mask, bool)
        if mask.ndim != 2:
            raise ValueError(f"the walkable mask must be 2-D, got shape {mask.shape}")
        self.mask = mask
        self.shape = mask.shape
        self.cells = np.argwhere(mask)  # (n, 2) row-major
        self.n = len(self.cells)
        self.node = np.full(mask.shape, -1, np.int64)
        self.node[mask] = np.arange(self.n)
        pad = np.pad(mask, 1, constant_values=False)
        rows, cols = mask.shape
        src, dst, step = [], [], []
        for di, dj in _STEPS:
            # walkable(i, j) & walkable(i+di, j+dj) [& both side cells for a diagonal]
            ok = mask & pad[1 + di:1 + di + rows, 1 + dj:1 + dj + cols]
            if di and dj:
                ok &= pad[1 + di:1 + di + rows, 1:1 + cols] & pad[1:1 + rows, 1 + dj:1 + dj + cols]
            i, j = np.nonzero(ok)
            src.append(self.node[i, j])
            dst.append(self.node[i + di, j + dj])
            step.append(np.full(len(i), np.hypot(di, dj)))
        src, dst, step = np.concatenate(src), np.concatenate(dst), np.concatenate(step)
        order = np.lexsort((dst, src))  # CSR order (by row, then column), so matrices need no conversion
        self.src, self.dst, self.step = src[order], dst[order], step[order]
        self._indptr = np.searchsorted(self.src, np.arange(self.n + 1))

    def weights(self, cost: np.ndarray | None) -> np.ndarray:
        """Edge weights: step length x the mean of the two cells' cost factors."""
        if cost is None:
            return self.step
        c = np.asarray(cost, np.float64)
        if c.shape != self.shape:
            raise ValueError(f"cost has shape {c.shape}, the walkable mask {self.shape}")
        cw = c[self.mask]
        if not np.all(np.isfinite(cw)) or np.any(cw <= 0):
            raise ValueError("cost must be finite and > 0 on every walkable cell")
        return self.step * 0.5 * (cw[self.src] + cw[self.dst])

    def matrix(self, cost: np.ndarray | None = None) -> csr_matrix:
        return csr_matrix((self.weights(cost), self.dst, self._indptr), shape=(self.n, self.n))

    def components(self) -> tuple[int, np.ndarray]:
        """(count, label per node) of the graph's connected components."""
        return connected_components(self.matrix(), directed=False)

    def search(self, sources, cost: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Dijkstra from each source node: (distances, predecessors), each (len(sources), n)."""
        d, pred = dijkstra(self.matrix(cost), directed=True, indices=np.atleast_1d(sources),
                           return_predecessors=True)
        return np.atleast_2d(d), np.atleast_2d(pred)

    def node_of(self, ij) -> int:
        i, j = (int(v) for v in ij)
        if not (0 <= i < self.shape[0] and 0 <= j < self.shape[1]) or self.node[i, j] < 0:
            raise ValueError(f"cell {(i, j)} is not a walkable cell of the grid")
        return int(self.node[i, j])

    @staticmethod
    def trace(pred: np.ndarray, source: int, target: int) -> np.ndarray:
        """Node ids from `source` to `target` along a predecessor row; empty when unreachable."""
        out = [target]
        while out[-1] != source:
            p = pred[out[-1]]
            if p < 0:
                return np.zeros(0, np.int64)
            out.append(int(p))
        return np.array(out[::-1], np.int64)


def path_length(ij: np.ndarray) -> float:
    """Geometric length (cell units) of a cell path."""
    ij = np.asarray(ij, np.float64)
    return float(np.linalg.norm(np.diff(ij, axis=0), axis=1).sum()) if len(ij) > 1 else 0.0


def shortest_path(walkable: np.ndarray, start_ij, goal_ij, cost: np.ndarray | None = None,
                  cell: float = 1.0) -> tuple[np.ndarray, float]:
    """Least-cost 8-connected path between two walkable cells (no corner cutting).

    Each step costs its length (1 or sqrt 2) times the mean `cost` factor of its two cells
    (default 1 everywhere: the geometric shortest path). Returns the (M, 2) cell indices from
    start to goal and the path's geometric length in `cell` units (cells by default; pass
    `grid.cell` for metres). Raises ValueError when the goal cannot be reached.
    """
    g = GridGraph(walkable)
    s, t = g.node_of(start_ij), g.node_of(goal_ij)
    _, pred = g.search([s], cost)
    nodes = GridGraph.trace(pred[0], s, t)
    if not len(nodes):
        raise ValueError(f"cell {tuple(goal_ij)} cannot be reached from {tuple(start_ij)} on walkable floor")
    ij = g.cells[nodes]
    return ij, path_length(ij) * cell


# ------------------------------------------------------------------------------------------------
# Polylines


def polyline_length(points: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum()) if len(points) > 1 else 0.0


def resample(points: np.ndarray, spacing: float) -> np.ndarray:
    """Points evenly spaced by arc length, no farther apart than `spacing`, ends kept."""
    points = np.asarray(points, np.float64)
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    keep = np.concatenate([[True], seg > 1e-12])
    points, seg = points[keep], seg[seg > 1e-12]
    if len(points) < 2:
        return points.copy()
    s = np.concatenate([[0.0], np.cumsum(seg)])
    n = max(int(np.ceil(s[-1] / spacing)), 1) + 1
    t = np.linspace(0.0, s[-1], n)
    return np.column_stack([np.interp(t, s, points[:, 0]), np.interp(t, s, points[:, 1])])


def at_fractions(points: np.ndarray, fractions: np.ndarray) -> np.ndarray:
    """Points at the given arc-length fractions (0 = start, 1 = end) of a polyline."""
    points = np.asarray(points, np.float64)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    if s[-1] <= 0:
        return np.repeat(points[:1], len(fractions), axis=0)
    t = np.asarray(fractions) * s[-1]
    return np.column_stack([np.interp(t, s, points[:, 0]), np.interp(t, s, points[:, 1])])


def turning(points: np.ndarray) -> float:
    """Sum of |heading change| (radians) per metre of a polyline."""
    d = np.diff(np.asarray(points, np.float64), axis=0)
    d = d[np.linalg.norm(d, axis=1) > 1e-9]
    length = polyline_length(points)
    if len(d) < 2 or length <= 0:
        return 0.0
    h = np.arctan2(d[:, 1], d[:, 0])
    dh = np.angle(np.exp(1j * np.diff(h)))
    return float(np.abs(dh).sum() / length)


def sharpest_turn(points: np.ndarray, chord: float = 0.25) -> float:
    """Largest heading change (radians) between consecutive `chord`-metre steps along a polyline."""
    pts = resample(points, chord)
    d = np.diff(pts, axis=0)
    if len(d) < 2:
        return 0.0
    h = np.arctan2(d[:, 1], d[:, 0])
    return float(np.abs(np.angle(np.exp(1j * np.diff(h)))).max())


def regress(points: np.ndarray, reference: np.ndarray) -> float:
    """Share of a route's walking that loses ground along `reference` (a polyline between the same
    ends, e.g. the route's own taut version): each point is projected onto its nearest reference
    point, and the metres by which that projection moves backwards are summed, over the route's
    length. Routes that make steady progress score ~0; hooks, loops and overshoots score high."""
    length = polyline_length(points)
    if length <= 0:
        return 0.0
    ref = resample(reference, 0.025)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(ref, axis=0), axis=1))])
    nearest = np.linalg.norm(points[:, None, :] - ref[None, :, :], axis=-1).argmin(axis=1)
    return float(np.maximum(-np.diff(arc[nearest]), 0.0).sum() / length)


SEPARATION_FRACTIONS = np.linspace(0.0, 1.0, 21)[1:-1]


def route_separation(a: np.ndarray, b: np.ndarray) -> float:
    """Mean distance (metres) between two polylines at matched arc-length fractions 0.05..0.95."""
    return float(np.linalg.norm(at_fractions(a, SEPARATION_FRACTIONS) - at_fractions(b, SEPARATION_FRACTIONS),
                                axis=1).mean())


def obstacle_islands(walk_mask: np.ndarray, grid: FloorGrid) -> np.ndarray:
    """(K, 2) one world point deep inside each non-walkable island that does not touch the grid's
    border (free-standing furniture a route can pass on either side)."""
    blocked = ~np.asarray(walk_mask, bool)
    lab, n = ndimage.label(blocked, structure=np.ones((3, 3), bool))
    border = np.unique(np.concatenate([lab[0], lab[-1], lab[:, 0], lab[:, -1]]))
    ids = np.setdiff1d(np.arange(1, n + 1), border)
    if not len(ids):
        return np.zeros((0, 2))
    deepest = ndimage.maximum_position(ndimage.distance_transform_edt(blocked), lab, ids)
    return grid.center_of(np.array(deepest, np.int64).reshape(-1, 2))


def winding_numbers(loop: np.ndarray, probes: np.ndarray) -> np.ndarray:
    """(K,) winding number of a closed polyline (first point = last point implied) about each probe."""
    if not len(probes):
        return np.zeros(0)
    v = loop[None, :, :] - probes[:, None, :]
    ang = np.arctan2(v[..., 1], v[..., 0])
    d = np.diff(np.concatenate([ang, ang[:, :1]], axis=1), axis=1)
    d = (d + np.pi) % (2 * np.pi) - np.pi
    return d.sum(axis=1) / (2 * np.pi)


def different_sides(a: np.ndarray, b: np.ndarray, islands: np.ndarray) -> bool:
    """True when routes a and b (same ends) enclose an obstacle island between them: they pass it
    on different sides (different homotopy classes)."""
    loop = np.concatenate([np.asarray(a, np.float64), np.asarray(b, np.float64)[::-1]])
    return bool(np.any(np.abs(winding_numbers(loop, islands)) > 0.5))


def separation_threshold(shortest: float, config: "RouteConfig | None" = None) -> float:
    """The separation (metres) two routes of one pair need to count as distinct."""
    cfg = config or RouteConfig()
    return min(cfg.min_separation, cfg.separation_share * shortest)


def routes_distinct(a: np.ndarray, b: np.ndarray, islands: np.ndarray, min_separation: float = 0.3) -> bool:
    """The diversity rule: distinct when the mean gap at matched arc-length fractions exceeds
    `min_separation` metres, or when they pass an obstacle island on different sides."""
    return route_separation(a, b) > min_separation or different_sides(a, b, islands)


# ------------------------------------------------------------------------------------------------
# Checking a route against the scene itself


def floorless_queries(scene):
    """SceneQueries of `scene` without its floor-labelled triangles (distances to what a walking
    person must keep clear of; the floor under the feet is no obstacle)."""
    from core.scene import labels as L
    from core.scene.queries import SceneQueries
    from core.scene.scene import Scene

    keep = scene.face_labels != L.FLOOR
    return SceneQueries(Scene(f"{scene.name}_floorless", scene.vertices, scene.faces[keep], scene.labels))


def cylinder_clearance(queries, floorless, points: np.ndarray, body: HumanCylinder = HumanCylinder(),
                       heights: int = 8) -> np.ndarray:
    """(N,) metres from each floor point's vertical axis to the scene between the body cylinder's
    bottom and top, floor excluded: the smallest distance to non-floor geometry over `heights`
    levels, negative where the axis is inside geometry. A route is collision-free for the body
    when this is >= body.radius (less CYLINDER_TOLERANCE) at every point."""
    points = np.asarray(points, np.float64)
    z = np.linspace(body.z_bottom, body.z_top, heights)
    p = np.stack([np.column_stack([points, np.full(len(points), zz)]) for zz in z], axis=1)  # (N, H, 3)
    d = floorless.distance(p)
    return np.where(queries.occupancy(p), -d, d).min(axis=1)


# The walkable test leaves at least radius + 0.028 m at cell centres; a route point anywhere in a
# walkable cell may sit up to half a cell diagonal (0.07 m) closer. Routes keep a margin above the
# walkable edge, so in practice they stay within this of the radius (measured; see the tests).
CYLINDER_TOLERANCE = 0.02


# ------------------------------------------------------------------------------------------------
# Routes


@dataclass(frozen=True)
class Route:
    """One human-like route between two cells."""

    points: np.ndarray  # (N, 2) world x, y metres from start to goal cell centre, <= spacing apart
    cells: np.ndarray  # (M, 2) int32 (i, j) of the raw grid path the route was smoothed from
    length: float  # metres along `points`
    shortest_length: float  # metres: the string-pulled shortest route between the same cells
    clearance_mean: float  # metres: mean walkable-edge margin along `points` (see module doc)
    turning: float  # radians of |heading change| per metre
    smoothing: str = "spline"  # "spline", or "string_pulled" where every spline cut a corner

    @property
    def ratio(self) -> float:
        return self.length / self.shortest_length if self.shortest_length > 0 else 1.0


@dataclass(frozen=True)
class RouteConfig:
    """Per-route random choices (uniform ranges) and the acceptance rules of `sample_routes`."""

    # The cost field each candidate is planned on.
    clear_pref: tuple[float, float] = (0.25, 0.55)  # preferred walkable-edge margin c*, metres
    clear_weight: tuple[float, float] = (1.0, 4.0)  # extra cost factor at zero margin
    bow_share: float = 0.35  # the guide bows sideways by up to this x the shortest length...
    bow_max: float = 1.2  # ...and never more than this, metres
    bow_draws: int = 6  # bows drawn per candidate; the one farthest from the kept routes' bows is used
    bow_peak: tuple[float, float] = (0.3, 0.7)  # where along the route the bow peaks (arc fraction)
    guide_weight: tuple[float, float] = (2.0, 6.0)  # extra cost factor at `guide_reach` off the guide
    guide_reach: float = 0.4  # metres; the guide's pull saturates beyond this
    side_prob: float = 0.35  # with free-standing obstacles: chance a candidate tries another side of one
    noise_amp: tuple[float, float] = (0.0, 0.5)  # strength of a smooth random cost field...
    noise_scale: tuple[float, float] = (0.5, 1.5)  # ...and its correlation length (Gaussian sigma), metres
    # Making the grid path natural.
    pull_deviation: tuple[float, float] = (0.08, 0.2)  # metres a string-pulled shortcut may leave the raw path
    smooth_sigma: tuple[float, ...] = (0.2, 0.12, 0.06, 0.03)  # spline smoothing tried in turn, metres rms
    clear_tolerance: float = 0.06  # metres a spline may cut below the raw path's margin
    corner_room: tuple[float, ...] = (0.0, 0.06, 0.12)  # extra margin the pull keeps for the spline, tried in turn
    spacing: float = 0.05  # metres between resampled points
    # Acceptance.
    max_ratio: float = 1.6  # longer than this x the shortest: rejected
    max_excess: float = 1.2  # longer than this x the taut route on the same side of things: a detour
    max_extra_turning: tuple[float, float] = (1.2, 0.25)  # radians (+ per metre) of turning beyond
    # that taut route's: a wiggle
    max_turn: float = 1.0  # radians of heading change between 0.25 m steps: too sharp
    max_regress: float = 0.015  # share of the walk that loses ground (see `regress`): backtracking
    min_separation: float = 0.3  # metres, see `separation_threshold`...
    separation_share: float = 0.1  # ...this x the shortest length when that is less (short walks)
    prescreen: float = 0.6  # a raw path this x the separation from a kept route is a duplicate already
    attempts_per_route: int = 8  # at most this x k candidates per pair...
    patience: int = 16  # ...and give up after this many rejected in a row


@dataclass
class RouteContext:
    """Everything about one (mask, grid) that every candidate shares."""

    grid: FloorGrid
    mask: np.ndarray
    graph: GridGraph
    clear: np.ndarray
    islands: np.ndarray
    config: RouteConfig
    queries: object | None = None  # SceneQueries of the whole scene
    floorless: object | None = None  # SceneQueries of the scene without its floor
    body: HumanCylinder = field(default_factory=HumanCylinder)

    @classmethod
    def build(cls, walk_mask, grid: FloorGrid, config: RouteConfig | None = None, queries=None,
              body: HumanCylinder | None = None) -> "RouteContext":
        mask = np.asarray(walk_mask, bool)
        if mask.shape != tuple(grid.shape):
            raise ValueError(f"walkable mask {mask.shape} does not match the grid {tuple(grid.shape)}")
        floorless = floorless_queries(queries.scene) if queries is not None else None
        return cls(grid, mask, GridGraph(mask), distance_field(mask, grid), obstacle_islands(mask, grid),
                   config or RouteConfig(), queries, floorless, body or HumanCylinder())


@njit(cache=True, inline="always")
def _margin(mask: np.ndarray, clear: np.ndarray, origin: np.ndarray, cell: float, x: float, y: float) -> float:
    """`clearance_at` of one point, or -inf where `in_walkable` says it is off the walkable cells
    (the same arithmetic, so a compiled pull makes the same choices as the array code)."""
    rows, cols = mask.shape
    fr, fc = (y - origin[1]) / cell, (x - origin[0]) / cell
    i, j = int(np.floor(fr)), int(np.floor(fc))
    if i < 0 or i >= rows or j < 0 or j >= cols or not mask[i, j]:
        return -np.inf
    r, c = fr - 0.5, fc - 0.5
    if r < 0.0 or r > rows - 1 or c < 0.0 or c > cols - 1:  # map_coordinates' mode="constant": 0 off the centres
        return 0.0
    i0, j0 = int(np.floor(r)), int(np.floor(c))
    i1, j1 = min(i0 + 1, rows - 1), min(j0 + 1, cols - 1)
    tr, tc = r - i0, c - j0
    # scipy's order of operations, bit for bit: the margin is compared with floors that are often
    # exactly a cell's own margin, so a different rounding would flip ties
    return (0.0 + clear[i0, j0] * (1.0 - tr) * (1.0 - tc) + clear[i0, j1] * (1.0 - tr) * tc
            + clear[i1, j0] * tr * (1.0 - tc) + clear[i1, j1] * tr * tc)


@njit(cache=True, inline="always")
def _sight(mask: np.ndarray, clear: np.ndarray, origin: np.ndarray, cell: float, p: np.ndarray, q: np.ndarray,
           floor: float) -> bool:
    """The segment p -> q, sampled every 1/8 cell (ends included), stays on walkable cells with an
    interpolated margin >= floor."""
    dx, dy = q[0] - p[0], q[1] - p[1]
    n = max(int(np.ceil(np.sqrt(dx * dx + dy * dy) / (cell / 8))), 1) + 1
    for k in range(n):
        u = k / (n - 1)
        if not _margin(mask, clear, origin, cell, p[0] + dx * u, p[1] + dy * u) >= floor:
            return False
    return True


@njit(cache=True, inline="always")
def _within(pts: np.ndarray, i: int, j: int, limit: float) -> bool:
    """Every point strictly between i and j lies within `limit` of the segment i -> j."""
    ax, ay = pts[i, 0], pts[i, 1]
    abx, aby = pts[j, 0] - ax, pts[j, 1] - ay
    den = max(abx * abx + aby * aby, 1e-12)
    for k in range(i + 1, j):
        t = min(max(((pts[k, 0] - ax) * abx + (pts[k, 1] - ay) * aby) / den, 0.0), 1.0)
        ex, ey = ax + t * abx - pts[k, 0], ay + t * aby - pts[k, 1]
        if np.sqrt(ex * ex + ey * ey) > limit:
            return False
    return True


@njit(cache=True)
def _pull_indices(pts: np.ndarray, raw_clear: np.ndarray, clear_cap: float, tolerance: float, max_deviation: float,
                  mask: np.ndarray, clear: np.ndarray, origin: np.ndarray, cell: float) -> np.ndarray:
    """Indices of `_pull`'s corners: from each corner i, the farthest j > i + 1 whose shortcut passes
    `_within` max_deviation and `_sight` at floor min(clear_cap, raw_clear[i..j]) - tolerance, else i + 1.
    Scanning j downwards from the end stops at the first success, so a corner costs as many checks as
    there are rejected farther ends, each stopping at its first bad sample."""
    n = len(pts)
    out = np.empty(n, np.int64)
    out[0], count, i = 0, 1, 0
    floors = np.empty(n)
    check_deviation = np.isfinite(max_deviation)
    while i < n - 1:
        low = min(clear_cap, raw_clear[i])
        for j in range(i + 1, n):
            low = min(low, raw_clear[j])
            floors[j] = low - tolerance
        nxt = i + 1
        for j in range(n - 1, i + 1, -1):
            if (not check_deviation or _within(pts, i, j, max_deviation)) and \
                    _sight(mask, clear, origin, cell, pts[i], pts[j], floors[j]):
                nxt = j
                break
        out[count] = nxt
        count += 1
        i = nxt
    return out[:count]


def string_pull(ctx: RouteContext, cells: np.ndarray, clear_cap: float = 0.0, tolerance: float = 0.0,
                max_deviation: float = np.inf) -> np.ndarray:
    """Corner points of a raw cell path after greedy line-of-sight shortcuts.

    A shortcut from vertex i to j must stay on walkable cells, keep a margin of at least
    min(clear_cap, the raw path's smallest margin from i to j) - tolerance (so pulling the string
    never drags a route closer to furniture than it chose to go; clear_cap=0 asks only for
    walkable cells), and pass within `max_deviation` metres of every raw cell it skips (so a
    route keeps its own course instead of collapsing onto the taut path of its homotopy class).
    """
    pts = ctx.grid.center_of(cells)
    return _pull(ctx, pts, ctx.clear[cells[:, 0], cells[:, 1]], clear_cap, tolerance, max_deviation)


def taut_polyline(ctx: RouteContext, points: np.ndarray, passes: int = 3) -> np.ndarray:
    """The shortest polyline on walkable cells on the same side of everything as `points`
    (approximately: greedy pulls repeated on the resampled result until they stop shortening)."""
    pts = np.asarray(points, np.float64)
    for _ in range(passes):
        dense = resample(pts, ctx.grid.cell)
        pulled = _pull(ctx, dense, clearance_at(ctx.clear, ctx.grid, dense), 0.0, 0.0, np.inf)
        done = polyline_length(pulled) >= polyline_length(pts) - 1e-6
        pts = pulled
        if done:
            break
    return pts


def _pull(ctx: RouteContext, pts: np.ndarray, raw_clear: np.ndarray, clear_cap: float, tolerance: float,
          max_deviation: float) -> np.ndarray:
    idx = _pull_indices(np.ascontiguousarray(pts, np.float64), np.ascontiguousarray(raw_clear, np.float64),
                        float(clear_cap), float(tolerance), float(max_deviation), ctx.mask, ctx.clear,
                        np.asarray(ctx.grid.origin, np.float64), float(ctx.grid.cell))
    return pts[idx]


def _valid(ctx: RouteContext, points: np.ndarray, floor: float) -> bool:
    return bool(in_walkable(ctx.mask, ctx.grid, points).all()
                and (clearance_at(ctx.clear, ctx.grid, points) >= floor).all())


def _spline(ctx: RouteContext, corners: np.ndarray, floor: float) -> np.ndarray | None:
    """A smoothing spline through the corner polyline, ends pinned, resampled by arc length: the
    smoothest of `config.smooth_sigma` whose every point lies on a walkable cell with a margin
    >= `floor`; None when each one cuts a corner."""
    cfg = ctx.config
    dense = resample(corners, ctx.grid.cell)
    if len(corners) < 3 or len(dense) < 4:
        return None
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))])
    # Pinned ends, and a spline that hugs the pulled polyline within ~0.2 m of them (ends often sit
    # in tight spots: in front of a seat, in a doorway).
    w = 1.0 + 99.0 * np.exp(-np.minimum(s, s[-1] - s) / 0.1)
    fine = np.linspace(0.0, 1.0, 8 * len(dense))
    for sigma in cfg.smooth_sigma:
        try:
            tck, _ = splprep([dense[:, 0], dense[:, 1]], u=s / s[-1], w=w, k=3, s=len(dense) * sigma ** 2, quiet=2)
        except (ValueError, TypeError):
            continue
        curve = np.column_stack(splev(fine, tck))
        curve[0], curve[-1] = corners[0], corners[-1]
        pts = resample(curve, cfg.spacing)
        pts[0], pts[-1] = corners[0], corners[-1]
        if _valid(ctx, pts, floor):
            return pts
    return None


def natural_polyline(ctx: RouteContext, cells: np.ndarray, clear_cap: float,
                     deviation: float) -> tuple[np.ndarray, str]:
    """The raw cell path made natural: string-pulled, then spline-smoothed. A spline rounds a
    corner towards the obstacle inside the turn, so when every smoothing in `smooth_sigma` cuts
    too deep, the pull is redone keeping `corner_room` more margin; if that fails too, the
    pulled polyline itself (smoothing "string_pulled")."""
    cfg = ctx.config
    raw_clear = ctx.clear[cells[:, 0], cells[:, 1]]
    floor = min(clear_cap, float(raw_clear.min())) - cfg.clear_tolerance
    for extra in cfg.corner_room:
        corners = string_pull(ctx, cells, clear_cap, -extra, deviation)
        pts = _spline(ctx, corners, floor)
        if pts is not None:
            return pts, "spline"
    return resample(corners, cfg.spacing), "string_pulled"


def _route(ctx: RouteContext, cells: np.ndarray, points: np.ndarray, shortest: float, how: str) -> Route:
    return Route(points, cells.astype(np.int32), polyline_length(points), shortest,
                 float(clearance_at(ctx.clear, ctx.grid, points).mean()), turning(points), how)


def _smooth_noise(shape, sigma_cells: float, rng: np.random.Generator) -> np.ndarray:
    """Low-frequency noise in [0, 1] over the grid."""
    f = ndimage.gaussian_filter(rng.standard_normal(shape), sigma_cells, mode="reflect")
    lo, hi = f.min(), f.max()
    return (f - lo) / (hi - lo) if hi > lo else np.zeros(shape)


def _normals(points: np.ndarray, sigma: float) -> np.ndarray:
    """Unit left normals of a polyline, from headings smoothed over `sigma` samples."""
    sm = ndimage.gaussian_filter1d(points, max(sigma, 1e-3), axis=0, mode="nearest")
    tan = np.gradient(sm, axis=0)
    tan /= np.maximum(np.linalg.norm(tan, axis=1, keepdims=True), 1e-12)
    return np.column_stack([-tan[:, 1], tan[:, 0]])


def shortest_route(walk_mask: np.ndarray, grid: FloorGrid, start_ij, goal_ij, *, spacing: float = 0.05,
                   _ctx: RouteContext | None = None) -> Route:
    """The geometric shortest route: the shortest grid path, string-pulled over the walkable
    mask (any angle), resampled by arc length. Its length is the reference for `max_ratio`."""
    ctx = _ctx or RouteContext.build(walk_mask, grid, RouteConfig(spacing=spacing))
    s, t = ctx.graph.node_of(start_ij), ctx.graph.node_of(goal_ij)
    _, pred = ctx.graph.search([s])
    nodes = GridGraph.trace(pred[0], s, t)
    if not len(nodes):
        raise ValueError(f"cell {tuple(goal_ij)} cannot be reached from {tuple(start_ij)} on walkable floor")
    cells = ctx.graph.cells[nodes]
    pts = resample(string_pull(ctx, cells), ctx.config.spacing)
    return _route(ctx, cells, pts, polyline_length(pts), "string_pulled")


def _rejection(ctx: RouteContext, route: Route, shortest: Route) -> str | None:
    """Why a candidate is not a natural route, or None."""
    cfg = ctx.config
    if route.length > cfg.max_ratio * shortest.length + 1e-9:
        return "too_long"
    # The shortest way on the same side of everything: the shortest route itself, unless the
    # candidate passes some free-standing obstacle on its other side.
    taut = (taut_polyline(ctx, route.points) if different_sides(route.points, shortest.points, ctx.islands)
            else shortest.points)
    if route.length > cfg.max_excess * polyline_length(taut) + 1e-9:
        return "detour"
    allowed = cfg.max_extra_turning[0] + cfg.max_extra_turning[1] * route.length
    if turning(route.points) * route.length > turning(taut) * polyline_length(taut) + allowed:
        return "wiggle"
    if sharpest_turn(route.points) > cfg.max_turn:
        return "sharp_turn"
    if regress(route.points, taut) > cfg.max_regress:
        return "backtracks"
    if ctx.queries is not None:
        clear = cylinder_clearance(ctx.queries, ctx.floorless, route.points, ctx.body)
        if clear.min() < ctx.body.radius - CYLINDER_TOLERANCE:
            return "collides"
    return None


def sample_routes(grid: FloorGrid, walk_mask: np.ndarray, start_ij, goal_ij, rng: np.random.Generator,
                  k: int = 5, config: RouteConfig | None = None, queries=None,
                  body: HumanCylinder | None = None, stats: dict | None = None,
                  _ctx: RouteContext | None = None) -> list[Route]:
    """Up to `k` distinct, natural routes from `start_ij` to `goal_ij` (walkable cells), in the
    order found. Fewer come back where the floor offers fewer distinct natural ways (a short walk
    down a corridor has one).

    Each candidate plans an 8-connected Dijkstra path on its own random cost field: a preferred
    clearance c*, a guide (the shortest route, or the taut way round the other side of a
    free-standing obstacle, bowed sideways by a smooth bump of random size, sign and peak, its size
    drawn far from the bows already kept) the path is drawn towards, and faint smooth noise. The
    path is string-pulled and spline-smoothed (`natural_polyline`), then judged
    (`_rejection`: too long, a detour, a wiggle, too sharp a turn, backtracking, or, with
    `queries`, a collision of the body cylinder with the scene) and kept if `routes_distinct`
    from every route kept so far. `stats`, if given, counts the verdicts. If every candidate is
    rejected, the least winding one still comes back (a reachable goal always gets a route).
    """
    if k < 1:
        raise ValueError(f"k must be at least 1, got {k}")
    ctx = _ctx or RouteContext.build(walk_mask, grid, config, queries, body)
    cfg, g = ctx.config, ctx.graph
    s, t = g.node_of(start_ij), g.node_of(goal_ij)
    if s == t:
        raise ValueError("start and goal are the same cell")
    d0, _ = g.search([s, t])  # grid distances from start and goal
    if not np.isfinite(d0[0, t]):
        raise ValueError(f"cell {tuple(goal_ij)} cannot be reached from {tuple(start_ij)} on walkable floor")
    shortest = shortest_route(walk_mask, grid, start_ij, goal_ij, _ctx=ctx)
    min_sep = separation_threshold(shortest.length, cfg)
    u = np.linspace(0.0, 1.0, max(int(np.ceil(shortest.length / (grid.cell / 3))), 2))
    taut = at_fractions(shortest.points, u)
    normal = _normals(taut, 0.4 / max(shortest.length / (len(u) - 1), 1e-9))
    routes: list[Route] = []
    kept_bows: list[float] = []
    spare, spare_routes = (np.inf, -1), []
    misses = 0
    for _ in range(cfg.attempts_per_route * k):
        if len(routes) >= k or misses >= cfg.patience:
            break
        c_pref = rng.uniform(*cfg.clear_pref)
        w_clear = rng.uniform(*cfg.clear_weight)
        draws = rng.uniform(-1.0, 1.0, cfg.bow_draws)
        bow = float(draws[np.argmax(np.abs(draws[:, None] - np.array(kept_bows)[None, :]).min(axis=1))]
                    if kept_bows else draws[0])
        peak = rng.uniform(*cfg.bow_peak)
        w_guide = rng.uniform(*cfg.guide_weight)
        amp = rng.uniform(*cfg.noise_amp)
        noise = _smooth_noise(grid.shape, rng.uniform(*cfg.noise_scale) / grid.cell, rng)
        deviation = rng.uniform(*cfg.pull_deviation)
        pick = rng.random()
        lack = np.clip((c_pref - ctx.clear) / c_pref, 0.0, 1.0)
        base = 1.0 + w_clear * lack ** 2 + amp * noise
        spine, spine_u, spine_normal, spine_len = taut, u, normal, shortest.length
        if len(ctx.islands) and rng.random() < cfg.side_prob:
            # Another side of things: the taut way through a via cell far from the kept routes,
            # when that passes some free-standing obstacle on its other side, becomes the spine.
            cells = _via_path(ctx, s, t, base, d0, pick, routes, min_sep)
            if cells is not None:
                side = taut_polyline(ctx, grid.center_of(cells))
                if different_sides(side, shortest.points, ctx.islands):
                    # Follow it closely (a mild bow, a firm pull) and pull the result taut.
                    bow, w_guide, deviation = 0.2 * bow, 2.0 * w_guide, np.inf
                    spine_len = polyline_length(side)
                    spine_u = np.linspace(0.0, 1.0, max(int(np.ceil(spine_len / (grid.cell / 3))), 2))
                    spine = at_fractions(side, spine_u)
                    spine_normal = _normals(spine, 0.4 / max(spine_len / (len(spine_u) - 1), 1e-9))
        # The guide: the spine pushed sideways (along its own smoothed normal) by a bump.
        bump = np.sin(np.pi * spine_u ** (np.log(0.5) / np.log(peak)))
        guide = spine + (bow * min(cfg.bow_share * spine_len, cfg.bow_max) * bump)[:, None] * spine_normal
        on_guide = np.zeros(grid.shape, bool)
        gij = np.floor((guide[:, ::-1] - grid.origin[::-1]) / grid.cell).astype(np.int64)
        gij = gij[np.all((gij >= 0) & (gij < np.array(grid.shape)), axis=1)]
        on_guide[gij[:, 0], gij[:, 1]] = True
        off_guide = ndimage.distance_transform_edt(~on_guide) * grid.cell
        cost = base + w_guide * (np.minimum(off_guide, cfg.guide_reach) / cfg.guide_reach) ** 2
        _, pred = g.search([s], cost)
        cells = g.cells[GridGraph.trace(pred[0], s, t)]
        raw = grid.center_of(cells)
        if any(not routes_distinct(raw, r.points, ctx.islands, cfg.prescreen * min_sep) for r in routes):
            # Smoothing only pulls a route closer to the ones it resembles: skip the work.
            misses += 1
            if stats is not None:
                stats["duplicate"] = stats.get("duplicate", 0) + 1
            continue
        pts, how = natural_polyline(ctx, cells, c_pref, deviation)
        route = _route(ctx, cells, pts, shortest.length, how)
        why = _verdict(ctx, route, shortest, routes, min_sep, stats)
        if why is None:
            routes.append(route)
            kept_bows.append(bow)
        elif why in ("wiggle", "sharp_turn", "backtracks", "detour"):
            spare = min(spare, (route.turning * route.length, len(spare_routes)))
            spare_routes.append(route)
        misses = 0 if why is None else misses + 1
    if not routes and spare_routes:  # never nothing for a reachable goal: the least winding candidate
        routes.append(spare_routes[spare[1]])
        if stats is not None:
            stats["fallback"] = 1
    return routes


def _verdict(ctx, route, shortest, routes, min_sep, stats) -> str | None:
    """`_rejection`, or "duplicate" when the route is not distinct from a kept one; counted in stats."""
    why = _rejection(ctx, route, shortest)
    if why is None and not all(routes_distinct(route.points, r.points, ctx.islands, min_sep) for r in routes):
        why = "duplicate"
    if stats is not None:
        stats[why or "kept"] = stats.get(why or "kept", 0) + 1
    return why


def _remove_loops(nodes: np.ndarray) -> np.ndarray:
    """Cut every stretch of a node path that comes back to a node it already visited."""
    out: list[int] = []
    seen: dict[int, int] = {}
    for v in nodes.tolist():
        if v in seen:
            for u in out[seen[v] + 1:]:
                del seen[u]
            del out[seen[v] + 1:]
        else:
            seen[v] = len(out)
            out.append(v)
    return np.array(out, np.int64)


def _sweeps(pred: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """(K, n) total angle swept about each of K probes along the tree path from the root to each
    node, by pointer jumping over a predecessor row; `angle` (K, n) is each node's angle about
    each probe. Roots and unreached nodes sweep 0."""
    parent = np.where(pred >= 0, pred, np.arange(len(pred)))
    acc = np.angle(np.exp(1j * (angle - angle[:, parent])))  # each node's own step; 0 at roots
    hop = parent
    while True:  # acc[v] covers v and its ancestors up to (excluding) hop[v]
        acc = acc + acc[:, hop]
        nxt = hop[hop]
        if np.array_equal(nxt, hop):
            return acc
        hop = nxt


def _via_path(ctx: RouteContext, s: int, t: int, cost: np.ndarray, length: np.ndarray, pick: float,
              routes: list[Route], min_sep: float) -> np.ndarray | None:
    """Cells of the least-cost path start -> v -> goal through a via cell v drawn among those where
    that path passes some free-standing obstacle on the other side than the least-cost path does,
    the detour stays within `max_ratio` (`length`: (2, n) grid distances from start and goal), and
    v lies away from the kept routes (the farther the likelier); None when there is no such cell."""
    g, cfg = ctx.graph, ctx.config
    d, pred = g.search([s, t], cost)
    xy = ctx.grid.center_of(g.cells)
    rel = xy[None, :, :] - ctx.islands[:, None, :]
    angle = np.arctan2(rel[..., 1], rel[..., 0])  # (K, n)
    from_s, from_t = _sweeps(pred[0], angle), _sweeps(pred[1], angle)
    # Winding of the loop start -> v -> goal -> (least-cost path back) -> start about each island.
    winding = (from_s - from_t - from_s[:, [t]]) / (2 * np.pi)
    ok = (np.abs(winding) > 0.5).any(axis=0) & (length[0] + length[1] <= cfg.max_ratio * length[0, t])
    weight = np.ones(g.n)
    if routes:
        on = np.zeros(g.shape, bool)
        for r in routes:
            ij = ctx.grid.cell_of(r.points)
            on[ij[:, 0], ij[:, 1]] = True
        far = (ndimage.distance_transform_edt(~on) * ctx.grid.cell)[g.cells[:, 0], g.cells[:, 1]]
        ok &= far > min_sep
        weight = np.minimum(far, 1.5)
    if not ok.any():
        return None
    cdf = np.cumsum(np.where(ok, weight, 0.0))
    v = min(int(np.searchsorted(cdf, pick * cdf[-1], side="right")), g.n - 1)
    there, back = GridGraph.trace(pred[0], s, v), GridGraph.trace(pred[1], t, v)[::-1]
    return g.cells[_remove_loops(np.concatenate([there, back[1:]]))]


# ------------------------------------------------------------------------------------------------
# Start/goal pairs and the dataset


def main_component(walk_mask: np.ndarray, graph: GridGraph | None = None) -> np.ndarray:
    """(rows, cols) bool: the largest connected piece of walkable floor (the graph's connectivity)."""
    g = graph or GridGraph(walk_mask)
    out = np.zeros(g.shape, bool)
    if g.n == 0:
        return out
    _, lab = g.components()
    main = np.bincount(lab).argmax()
    sel = g.cells[lab == main]
    out[sel[:, 0], sel[:, 1]] = True
    return out


def anchor_cells(scene, grid: FloorGrid, walk_mask: np.ndarray, reach: float = 0.5) -> np.ndarray:
    """(K, 2) walkable cells where people start and end walks: in front of each seat, just inside
    each doorway (snapped to the main walkable component within `reach` metres)."""
    main = main_component(walk_mask)
    free = np.argwhere(main)
    if not len(free):
        return np.zeros((0, 2), np.int64)
    free_xy = grid.center_of(free)
    targets = []
    for o in scene.seats():
        f = np.array([np.cos(o.yaw), np.sin(o.yaw)])
        half = np.abs(f) @ (np.diff(o.footprint, axis=0)[0] / 2)
        targets.append(o.footprint.mean(axis=0) + f * (half + 0.35))
    for door in scene.doors:
        targets.append(np.asarray(door.center) + np.asarray(door.normal) * 0.5)
    out = []
    for p in targets:
        d = np.linalg.norm(free_xy - p, axis=1)
        if d.min() <= reach:
            out.append(free[d.argmin()])
    return np.unique(np.array(out, np.int64).reshape(-1, 2), axis=0)


def sample_start_goal(walk_mask: np.ndarray, grid: FloorGrid, rng: np.random.Generator, min_dist: float = 2.0,
                      anchors: np.ndarray | None = None, anchor_share: float = 0.0,
                      _main: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """A (start_ij, goal_ij) pair of cells in the main walkable component at least `min_dist`
    metres apart (straight line). With `anchors`, each end is drawn from them with probability
    `anchor_share`, else uniformly over the component. Raises ValueError when no pair fits."""
    main = main_component(walk_mask) if _main is None else _main
    free = np.argwhere(main)
    if len(free) < 2:
        raise ValueError("the walkable floor has fewer than two connected cells")
    pool_anchor = np.zeros((0, 2), np.int64)
    if anchors is not None and len(anchors):
        anchors = np.asarray(anchors, np.int64).reshape(-1, 2)
        pool_anchor = anchors[main[anchors[:, 0], anchors[:, 1]]]
    for _ in range(64):
        ends = []
        for _end in range(2):
            use_anchor = len(pool_anchor) and rng.random() < anchor_share
            pool = pool_anchor if use_anchor else free
            if ends:
                far = np.linalg.norm(pool - ends[0], axis=1) * grid.cell >= min_dist
                if not far.any():
                    pool = free
                    far = np.linalg.norm(pool - ends[0], axis=1) * grid.cell >= min_dist
                    if not far.any():
                        break
                pool = pool[far]
            ends.append(pool[rng.integers(len(pool))])
        if len(ends) == 2:
            return ends[0].copy(), ends[1].copy()
    raise ValueError(f"no two connected walkable cells are {min_dist} m apart")


def split_seeds(split: str, count: int) -> list[int]:
    """The first `count` room seeds of a split: 'train' (TRAIN_SEEDS) or 'test' (held out)."""
    from core.scene.procedural import TEST_SEEDS, TRAIN_SEEDS

    seeds = {"train": TRAIN_SEEDS, "test": TEST_SEEDS}.get(split)
    if seeds is None:
        raise ValueError(f"split must be 'train' or 'test', got {split!r}")
    if not 0 < count <= len(seeds):
        raise ValueError(f"count must be between 1 and {len(seeds)}, got {count}")
    return list(seeds[:count])


def room_paths(scene, pairs: int, routes_per_pair: int, rng: np.random.Generator, cell: float = 0.1,
               body: HumanCylinder = HumanCylinder(), config: RouteConfig = RouteConfig(),
               min_dist: float = 2.0, anchor_share: float = 0.5, check_geometry: bool = True):
    """Routes for `pairs` start/goal pairs in one scene: (grid, walk_mask, [(start, goal, [Route])])."""
    from core.scene.grid import walkable
    from core.scene.queries import SceneQueries

    q = SceneQueries(scene)
    grid = FloorGrid.for_scene(scene, cell)
    mask = walkable(q, grid, body)
    ctx = RouteContext.build(mask, grid, config, q if check_geometry else None, body)
    main = main_component(mask, ctx.graph)
    anchors = anchor_cells(scene, grid, mask)
    out = []
    for _ in range(4 * pairs):  # a pair with no natural route at all (rare) is drawn again
        if len(out) == pairs:
            break
        try:
            start, goal = sample_start_goal(mask, grid, rng, min_dist, anchors, anchor_share, _main=main)
        except ValueError:  # a small room: settle for shorter walks
            start, goal = sample_start_goal(mask, grid, rng, min_dist / 2, anchors, anchor_share, _main=main)
        routes = sample_routes(grid, mask, start, goal, rng, routes_per_pair, _ctx=ctx)
        if routes:
            out.append((start, goal, routes))
    return grid, mask, out


def _paths_of_room(job: tuple) -> tuple:
    """room_paths of one procedural room, drawn from its own generator (a job of core.parallel.ordered_map)."""
    from core.scene.procedural import generate_room

    seed, (rng_seed, pairs, routes_per_pair, cell, body, config, min_dist, anchor_share) = job
    rng = np.random.default_rng([rng_seed, seed])
    return room_paths(generate_room(seed), pairs, routes_per_pair, rng, cell, body, config, min_dist, anchor_share)


def make_path_dataset(seeds, pairs_per_room: int = 3, routes_per_pair: int = 5, rng_seed: int = 0, *,
                      cell: float = 0.1, body: HumanCylinder = HumanCylinder(),
                      config: RouteConfig = RouteConfig(), min_dist: float = 2.0,
                      anchor_share: float = 0.5) -> tuple[dict[str, np.ndarray], dict]:
    """Human-like routes in the procedural rooms `seeds`: (arrays, summary). Pure; writes nothing.

    Each room draws from its own generator, seeded by (rng_seed, room seed), so a room's paths do
    not depend on which other rooms are in the list, and rooms are made on every core at once. Ragged
    data are flattened with offsets (item r spans [offsets[r], offsets[r + 1])). Arrays:

      room_seed (S,) int64, grid_origin (S, 2) f64, grid_cell (S,) f64, grid_shape (S, 2) int32,
      walkable (sum rows*cols,) bool + walkable_offsets (S+1,): each room's row-major walkable mask;
      pair_room (P,) int32 index into the rooms, pair_seed (P,) int64, start_ij / goal_ij (P, 2)
      int32, start_xy / goal_xy (P, 2) f32 (cell centres); route_pair (R,) int32,
      route_offsets (R+1,) int64 into points (sum N, 2) f32 world metres, cell_offsets (R+1,) int64
      into cells (sum M, 2) int32, route_length / route_shortest / route_clearance /
      route_turning (R,) f32.
    """
    seeds = [int(s) for s in seeds]
    if pairs_per_room < 1 or routes_per_pair < 1:
        raise ValueError("pairs_per_room and routes_per_pair must be at least 1")
    rooms = {"room_seed": [], "grid_origin": [], "grid_cell": [], "grid_shape": [], "walkable": []}
    pairs = {"pair_room": [], "pair_seed": [], "start_ij": [], "goal_ij": [], "start_xy": [], "goal_xy": []}
    routes: list[Route] = []
    route_pair: list[int] = []
    smoothing: dict[str, int] = {}
    short_pairs = 0
    settings = (int(rng_seed), pairs_per_room, routes_per_pair, cell, body, config, min_dist, anchor_share)
    per_room = ordered_map(_paths_of_room, [(seed, settings) for seed in seeds])
    for r_idx, (seed, (grid, mask, found)) in enumerate(zip(seeds, per_room)):
        rooms["room_seed"].append(seed)
        rooms["grid_origin"].append(grid.origin)
        rooms["grid_cell"].append(grid.cell)
        rooms["grid_shape"].append(grid.shape)
        rooms["walkable"].append(mask.ravel())
        for start, goal, rs in found:
            p = len(pairs["pair_room"])
            pairs["pair_room"].append(r_idx)
            pairs["pair_seed"].append(seed)
            pairs["start_ij"].append(start)
            pairs["goal_ij"].append(goal)
            pairs["start_xy"].append(grid.center_of(start))
            pairs["goal_xy"].append(grid.center_of(goal))
            short_pairs += len(rs) < routes_per_pair
            for r in rs:
                routes.append(r)
                route_pair.append(p)
                smoothing[r.smoothing] = smoothing.get(r.smoothing, 0) + 1

    def offsets(sizes) -> np.ndarray:
        return np.concatenate([[0], np.cumsum(np.asarray(sizes, np.int64))]).astype(np.int64)

    arrays = {
        "room_seed": np.array(rooms["room_seed"], np.int64),
        "grid_origin": np.array(rooms["grid_origin"], np.float64).reshape(-1, 2),
        "grid_cell": np.array(rooms["grid_cell"], np.float64),
        "grid_shape": np.array(rooms["grid_shape"], np.int32).reshape(-1, 2),
        "walkable": np.concatenate(rooms["walkable"]) if seeds else np.zeros(0, bool),
        "walkable_offsets": offsets([len(m) for m in rooms["walkable"]]),
        "pair_room": np.array(pairs["pair_room"], np.int32),
        "pair_seed": np.array(pairs["pair_seed"], np.int64),
        "start_ij": np.array(pairs["start_ij"], np.int32).reshape(-1, 2),
        "goal_ij": np.array(pairs["goal_ij"], np.int32).reshape(-1, 2),
        "start_xy": np.array(pairs["start_xy"], np.float32).reshape(-1, 2),
        "goal_xy": np.array(pairs["goal_xy"], np.float32).reshape(-1, 2),
        "route_pair": np.array(route_pair, np.int32),
        "route_offsets": offsets([len(r.points) for r in routes]),
        "points": (np.concatenate([r.points for r in routes]) if routes else np.zeros((0, 2))).astype(np.float32),
        "cell_offsets": offsets([len(r.cells) for r in routes]),
        "cells": (np.concatenate([r.cells for r in routes]) if routes else np.zeros((0, 2))).astype(np.int32),
        "route_length": np.array([r.length for r in routes], np.float32),
        "route_shortest": np.array([r.shortest_length for r in routes], np.float32),
        "route_clearance": np.array([r.clearance_mean for r in routes], np.float32),
        "route_turning": np.array([r.turning for r in routes], np.float32),
    }
    from core.scene.procedural import TEST_SEEDS, TRAIN_SEEDS

    split = ("train" if seeds and all(s in TRAIN_SEEDS for s in seeds)
             else "test" if seeds and all(s in TEST_SEEDS for s in seeds) else "mixed")
    ratio = arrays["route_length"] / np.maximum(arrays["route_shortest"], 1e-9)
    summary = {
        "rooms": len(seeds), "pairs": len(pairs["pair_room"]), "routes": len(routes), "split": split,
        "rng_seed": int(rng_seed), "pairs_short_of_routes": int(short_pairs), "smoothing": smoothing,
        "mean_length_ratio": float(ratio.mean()) if routes else float("nan"),
        "mean_clearance": float(arrays["route_clearance"].mean()) if routes else float("nan"),
        "mean_turning": float(arrays["route_turning"].mean()) if routes else float("nan"),
    }
    return arrays, summary


def dataset_routes(arrays: dict[str, np.ndarray], pair: int) -> list[np.ndarray]:
    """The (N, 2) point arrays of one pair's routes from `make_path_dataset` arrays."""
    sel = np.flatnonzero(arrays["route_pair"] == pair)
    off = arrays["route_offsets"]
    return [arrays["points"][off[r]:off[r + 1]] for r in sel]
