"""Resting a posed body on a support surface (a seat, a bed, the floor) by a vertical shift."""

from __future__ import annotations

import numpy as np


def lift_onto(vertices: np.ndarray, footprint: np.ndarray, top: float) -> float:
    """Vertical shift that puts the lowest vertex above the (2, 2) x/y `footprint` on height `top`.

    Raises ValueError when no vertex lies above the footprint (the body is not over the support).
    """
    lo, hi = footprint
    over = np.all((vertices[:, :2] >= lo) & (vertices[:, :2] <= hi), axis=1)
    if not over.any():
        raise ValueError("no body vertex lies above the support's footprint")
    return float(top - vertices[over, 2].min())
