"""Points on a polyline: the geometry the motion stage shares between completing and cleaning up."""

from __future__ import annotations

import numpy as np


def nearest_on_polyline(points: np.ndarray, polyline: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N, 2) the closest point of a (K, 2) polyline to each of (N, 2) points, and (N,) the segment it
    lies on (k: between polyline[k] and polyline[k + 1])."""
    a, ab = polyline[:-1], np.diff(polyline, axis=0)
    t = np.einsum("nkd,kd->nk", points[:, None] - a[None], ab) / np.maximum(np.einsum("kd,kd->k", ab, ab), 1e-12)
    q = a[None] + np.clip(t, 0.0, 1.0)[..., None] * ab[None]  # (N, K-1, 2)
    best = np.linalg.norm(points[:, None] - q, axis=-1).argmin(1)
    return q[np.arange(len(points)), best], best
