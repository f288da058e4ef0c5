"""Runs of consecutive True frames in a per-frame flag array."""

from __future__ import annotations

import numpy as np


def true_runs(flags: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) of each run of True."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], np.asarray(flags).astype(int), [0]])))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist()))


def run_flags(runs: list[tuple[int, int]], length: int) -> np.ndarray:
    """(length,) True inside each [start, stop) of `runs`: true_runs the other way."""
    flags = np.zeros(length, bool)
    for a, b in runs:
        flags[a:b] = True
    return flags
