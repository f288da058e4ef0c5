"""Diversity: average pairwise distance (APD) between samples, as ACTOR and the paper report it."""

from __future__ import annotations

import numpy as np


def apd(samples: np.ndarray) -> float:
    """Mean Euclidean distance between all pairs of (N, ...) samples (flattened per sample)."""
    x = np.asarray(samples, np.float64).reshape(len(samples), -1)
    if len(x) < 2:
        raise ValueError("APD needs at least two samples")
    sq = np.sum(x * x, axis=1)
    d2 = np.maximum(sq[:, None] + sq[None] - 2 * x @ x.T, 0.0)
    n = len(x)
    return float(np.sqrt(d2).sum() / (n * (n - 1)))


def resample_frames(sequence: np.ndarray, frames: int) -> np.ndarray:
    """(T, ...) -> (frames, ...) by linear interpolation in time, so clips of any length compare."""
    t = np.linspace(0, len(sequence) - 1, frames)
    lo = np.floor(t).astype(int)
    hi = np.minimum(lo + 1, len(sequence) - 1)
    w = (t - lo).reshape(-1, *([1] * (sequence.ndim - 1)))
    return sequence[lo] * (1 - w) + sequence[hi] * w
