"""User constraints on stage-2 paths: painted masks over the floor grid.

`block` cells are taken out of the walkable floor: no path enters them. `avoid` cells stay walkable
but every move into one has feasibility m = 0, so paths go round them when they reasonably can and
cross them only where there is no other way. The weight of that m = 0 is AVOID_SCALE * (1 + w), not
the path's own w: with w = 1 an avoided cell would cost one extra cell of walking, so a painted band
a few cells wide would be crossed rather than walked round, and noisy mapper feasibility (each move
up to w more) could outweigh the detour. No move costs more than 1 + w per cell of its length, so
with the scale at 50 a detour whose whole length is under 50 cells (5 m at 0.1 m cells) per avoided
cell it spares is taken whatever the feasibility elsewhere says; in practice (feasibility mostly
high) much longer ones are.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from core.errors import UserError
from core.planning.astar import NEIGHBOURS

MODES = ("block", "avoid")
AVOID_SCALE = 50.0


@dataclass(frozen=True)
class Constraint:
    mask: np.ndarray  # (R, C) bool over the floor grid
    mode: str  # "block" (cells not walkable) or "avoid" (m = 0 for moves into those cells)

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise UserError(f"constraint mode {self.mode!r} is not one of {', '.join(MODES)}.")
        if np.ndim(self.mask) != 2:
            raise UserError(f"a constraint mask must be a 2-D grid of cells, got shape {np.shape(self.mask)}.")


def avoid_weight(weight: float) -> float:
    """The weight of m = 0 on moves into avoided cells for paths planned with `weight` (module doc)."""
    return AVOID_SCALE * (1.0 + weight)


def union(shape: tuple[int, int], constraints: Sequence[Constraint], mode: str) -> np.ndarray:
    """(R, C) bool: the cells any constraint of `mode` covers."""
    out = np.zeros(shape, bool)
    for c in constraints:
        if np.shape(c.mask) != tuple(shape):
            raise UserError(f"a {c.mode} mask of {np.shape(c.mask)[0]} x {np.shape(c.mask)[1]} cells does not "
                            f"match the floor grid of {shape[0]} x {shape[1]} cells.")
        if c.mode == mode:
            out |= np.asarray(c.mask, bool)
    return out


def avoid_moves(avoid: np.ndarray) -> np.ndarray:
    """(R, C, 8) bool: moves into an avoided cell, or diagonal moves squeezing between two avoided
    cells (which would slip through a one-cell diagonal line without entering it)."""
    rows, cols = avoid.shape
    pad = np.pad(avoid, 1)
    out = np.empty((rows, cols, 8), bool)
    for d, (di, dj) in enumerate(NEIGHBOURS):
        out[:, :, d] = pad[1 + di:1 + di + rows, 1 + dj:1 + dj + cols]
        if di and dj:
            out[:, :, d] |= pad[1 + di:1 + di + rows, 1:1 + cols] & pad[1:1 + rows, 1 + dj:1 + dj + cols]
    return out


def apply_constraints(walkable: np.ndarray, feasibility: np.ndarray | None,
                      constraints: Sequence[Constraint]) -> tuple[np.ndarray, np.ndarray | None]:
    """(walkable without the block cells, feasibility with m = 0 on avoid moves); the inputs are not
    modified. Feasibility stays None (standard A*) when nothing is avoided."""
    walk = np.asarray(walkable, bool)
    if not constraints:
        return walk, feasibility
    blocked = union(walk.shape, constraints, "block")
    walk = walk & ~blocked
    if blocked.any() and not walk.any():
        raise UserError("the block mask covers all the walkable floor: leave some floor unblocked.")
    avoid = union(walk.shape, constraints, "avoid")
    if not avoid.any():
        return walk, feasibility
    feas = np.ones((*walk.shape, 8), np.float32) if feasibility is None else np.array(feasibility, np.float32)
    feas[avoid_moves(avoid)] = 0.0
    return walk, feas
