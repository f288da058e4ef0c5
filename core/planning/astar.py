"""A* on the 8-connected floor grid with the paper's feasibility costs (its stage 2).

A move from cell p to its neighbour q costs its length (1 or sqrt 2 cells) plus w * (1 - m(p, q)),
where m in [0, 1] is the move's feasibility (the Neural Mapper's output; m = 1 everywhere is
standard A*). The octile distance never overestimates such a cost, so the first time the goal is
popped its cost is optimal, and because it is also consistent a cell's first expansion is final.

The search is compiled with numba (cache=True: the first process compiles for ~3 s, later ones load
the cache on their first call in ~0.5 s, mostly numba's own start-up), because its budget is set
against a C++ A* (app/bench_paths.py: ~1.5x its time); networkx's A* on the same graph takes ~30-45x
ours.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from core.errors import UserError

# (di, dj) of the 8 moves, in the order of feasibility's last axis (core.data.paths._STEPS's order).
NEIGHBOURS = np.array([(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)], np.int64)
_LENGTH = np.hypot(NEIGHBOURS[:, 0], NEIGHBOURS[:, 1])
_SQRT2 = float(np.sqrt(2.0))
# Stand-ins for absent optional arrays, so the compiled function has one signature.
_NO_FEASIBILITY = np.ones((1, 1, 8), np.float32)
_NO_AVOID = np.zeros((1, 1), np.bool_)


@dataclass(frozen=True)
class GridPath:
    cells: np.ndarray  # (N, 2) int (i, j), start first, goal last
    cost: float  # g(goal) in cell units: sum of step lengths + weight * (1 - m) over the moves
    expanded: int  # cells expanded by the search


class Unreachable(UserError):
    """No path: the start or goal is not walkable, or they lie in different walkable regions."""


def astar(walkable: np.ndarray, start: tuple[int, int], goal: tuple[int, int],
          feasibility: np.ndarray | None = None, weight: float = 1.0, *,
          avoid: np.ndarray | None = None, avoid_weight: float = 0.0) -> GridPath:
    """Least-cost 8-connected path over `walkable` (R, C) cells from `start` to `goal` (i, j).

    `feasibility` (R, C, 8) in [0, 1] is m for the move from each cell in each direction of
    NEIGHBOURS (None: m = 1, standard A*). A diagonal move needs both cells beside it walkable (no
    cutting corners of furniture). Moves into `avoid` cells (R, C) bool, or diagonal moves squeezing
    between two of them, count as m = 0 with `avoid_weight` in place of `weight` (see
    core.planning.constraints). Among queued cells of equal f the one nearer the goal is expanded
    first; the search has no other freedom, so equal inputs give identical paths. Raises
    Unreachable when there is no path.
    """
    walk = np.ascontiguousarray(walkable, np.bool_)
    if walk.ndim != 2:
        raise ValueError(f"walkable must be a 2-D mask, got shape {walk.shape}")
    (si, sj), (gi, gj) = _cell(walk, start, "start"), _cell(walk, goal, "goal")
    if not weight >= 0 or not avoid_weight >= 0:
        raise ValueError(f"weights must be >= 0 for the heuristic to stay admissible, got {weight}, {avoid_weight}")
    feas = _NO_FEASIBILITY if feasibility is None else _feasibility(feasibility, walk.shape)
    av = _NO_AVOID if avoid is None else np.ascontiguousarray(avoid, np.bool_)
    if avoid is not None and av.shape != walk.shape:
        raise ValueError(f"avoid has shape {av.shape}, walkable {walk.shape}")
    cells, cost, expanded = _search(walk, feas, feasibility is not None, float(weight), av, avoid is not None,
                                    float(avoid_weight), si, sj, gi, gj, NEIGHBOURS, _LENGTH)
    if not len(cells):
        raise Unreachable(f"goal cell {(gi, gj)} cannot be reached from start cell {(si, sj)}: it lies in a "
                          f"different walkable region (the start's region has {expanded} cells).")
    return GridPath(cells, float(cost), int(expanded))


def _cell(walk: np.ndarray, ij, what: str) -> tuple[int, int]:
    i, j = (int(v) for v in ij)
    if not (0 <= i < walk.shape[0] and 0 <= j < walk.shape[1]):
        raise Unreachable(f"{what} cell {(i, j)} lies outside the {walk.shape[0]} x {walk.shape[1]} grid.")
    if not walk[i, j]:
        raise Unreachable(f"{what} cell {(i, j)} is not walkable.")
    return i, j


def _feasibility(feasibility: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    feas = np.ascontiguousarray(feasibility, np.float32)
    if feas.shape != (*shape, 8):
        raise ValueError(f"feasibility must have shape {(*shape, 8)}, got {feas.shape}")
    lo, hi = feas.min(), feas.max()
    if not (lo >= 0.0 and hi <= 1.0):  # also catches NaN
        raise ValueError(f"feasibility must lie in [0, 1], got values in [{lo}, {hi}]")
    return feas


@njit(cache=True, inline="always")
def _before(fa, ha, fb, hb) -> bool:
    """Queue order: smaller f, then smaller h (the cell nearer the goal: fewer expansions on ties)."""
    return fa < fb or (fa == fb and ha < hb)


@njit(cache=True, inline="always")
def _sift_up(hn, hf, hh, pos, k, v, fv, hv) -> None:
    """Place cell v with key (fv, hv) at heap slot k or above (moving a hole, not swapping)."""
    while k > 0:
        up = (k - 1) >> 1
        if not _before(fv, hv, hf[up], hh[up]):
            break
        hn[k], hf[k], hh[k] = hn[up], hf[up], hh[up]
        pos[hn[k]] = k
        k = up
    hn[k], hf[k], hh[k] = v, fv, hv
    pos[v] = k


@njit(cache=True, inline="always")
def _pop(hn, hf, hh, pos, size) -> int:
    """Remove and return the first cell of a heap of `size` entries."""
    top = hn[0]
    pos[top] = -1
    size -= 1
    if size == 0:
        return top
    v, fv, hv = hn[size], hf[size], hh[size]
    k = 0
    while True:
        c = 2 * k + 1
        if c >= size:
            break
        if c + 1 < size and _before(hf[c + 1], hh[c + 1], hf[c], hh[c]):
            c += 1
        if not _before(hf[c], hh[c], fv, hv):
            break
        hn[k], hf[k], hh[k] = hn[c], hf[c], hh[c]
        pos[hn[k]] = k
        k = c
    hn[k], hf[k], hh[k] = v, fv, hv
    pos[v] = k
    return top


@njit(cache=True, inline="always")
def _key(f) -> float:
    """f rounded to 1e-9 cells. Paths of equal cost sum their 1s and sqrt 2s in different orders and
    differ in the last bits; rounding makes such ties exact so the h tie-break sees them (on open
    floor only the path's own cells are expanded instead of ~5x as many). It costs at most 1e-9."""
    return np.floor(f * 1e9 + 0.5) * 1e-9


@njit(cache=True, inline="always")
def _octile(i, j, gi, gj) -> float:
    di, dj = abs(i - gi), abs(j - gj)
    return max(di, dj) + (_SQRT2 - 1.0) * min(di, dj)


@njit(cache=True, error_model="numpy")  # no zero-division checks on the index arithmetic
def _search(walk, feas, use_feas, weight, avoid, use_avoid, avoid_weight, si, sj, gi, gj, steps, length):
    rows, cols = walk.shape
    # Cells are numbered on the grid padded by one non-walkable ring, so moves need no bounds checks.
    # done[c]: expanded, or never to be (not walkable), so one load rejects both.
    wide = cols + 2
    n = (rows + 2) * wide
    free = np.zeros(n, np.bool_)
    for i in range(rows):
        for j in range(cols):
            free[(i + 1) * wide + j + 1] = walk[i, j]
    done = ~free
    offset = np.empty(8, np.int64)
    for d in range(8):
        offset[d] = steps[d, 0] * wide + steps[d, 1]
    m = feas.reshape(-1)
    g = np.full(n, np.inf)
    parent = np.empty(n, np.int64)
    # An indexed binary heap (pos[cell] = its slot, -1 when not queued) with decrease-key, so the
    # queue never holds more than one entry per cell.
    pos = np.full(n, -1, np.int64)
    hn, hf, hh = np.empty(n, np.int64), np.empty(n), np.empty(n)
    start, goal = (si + 1) * wide + sj + 1, (gi + 1) * wide + gj + 1
    g[start] = 0.0
    h0 = _octile(si, sj, gi, gj)
    _sift_up(hn, hf, hh, pos, 0, start, _key(h0), h0)
    size, expanded = 1, 0
    while size > 0:
        p = _pop(hn, hf, hh, pos, size)
        size -= 1
        done[p] = True
        expanded += 1
        if p == goal:
            break
        i, j = p // wide - 1, p % wide - 1
        base = (i * cols + j) * 8
        gp = g[p]
        for d in range(8):
            q = p + offset[d]
            if done[q]:
                continue
            di, dj = steps[d, 0], steps[d, 1]
            diagonal = di != 0 and dj != 0
            if diagonal and not (free[p + di * wide] and free[p + dj]):
                continue
            if use_avoid and (avoid[i + di, j + dj] or (diagonal and avoid[i + di, j] and avoid[i, j + dj])):
                c = length[d] + avoid_weight
            elif use_feas:
                c = length[d] + weight * (1.0 - m[base + d])
            else:
                c = length[d]
            gq = gp + c
            if gq < g[q]:
                g[q] = gq
                parent[q] = p
                hq = _octile(i + di, j + dj, gi, gj)
                k = pos[q]
                if k < 0:
                    k = size
                    size += 1
                _sift_up(hn, hf, hh, pos, k, q, _key(gq + hq), hq)
    if not done[goal]:
        return np.zeros((0, 2), np.int64), np.inf, expanded
    count = 1
    p = goal
    while p != start:
        p = parent[p]
        count += 1
    cells = np.empty((count, 2), np.int64)
    p = goal
    for k in range(count - 1, -1, -1):
        cells[k, 0], cells[k, 1] = p // wide - 1, p % wide - 1
        if k:
            p = parent[p]
    return cells, g[goal], expanded
