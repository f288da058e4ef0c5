"""Trajectories held to a speed: no step from one frame to the next longer than a limit."""

from __future__ import annotations

import numpy as np


def rate_limited(x: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """x (N, D) with no step from a frame to the next longer than limit (N-1,): a forward pass, then a
    backward one from x's last frame over its result, which leaves every step within the limit."""
    y = x.copy()
    for t in range(1, len(y)):
        d = x[t] - y[t - 1]
        y[t] = y[t - 1] + d * min(1.0, limit[t - 1] / max(float(np.linalg.norm(d)), 1e-12))
    z = y.copy()
    z[-1] = x[-1]
    for t in range(len(z) - 2, -1, -1):
        d = y[t] - z[t + 1]
        z[t] = z[t + 1] + d * min(1.0, limit[t] / max(float(np.linalg.norm(d)), 1e-12))
    return z


def lipschitz_below(x: np.ndarray, step: float) -> np.ndarray:
    """The largest (N,) sequence no greater than x anywhere whose frame-to-frame change is at most step."""
    y = x.copy()
    for t in range(1, len(y)):
        y[t] = min(y[t], y[t - 1] + step)
    for t in range(len(y) - 2, -1, -1):
        y[t] = min(y[t], y[t + 1] + step)
    return y
