"""An ordered map over worker processes, for dataset generation that is independent per room.

Each job must depend only on its own arguments (every room draws from a generator seeded by its own
seed), so the result is the same list, in the same order, for any number of workers. Processes are
spawned, never forked: a forked torch or OpenMP runtime can deadlock. Spawning costs a second or two
per worker (imports, numba's cached kernels), so small batches run in this process.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from typing import TypeVar

T = TypeVar("T")
R = TypeVar("R")

SERIAL_BELOW = 8  # jobs: fewer than this are not worth the workers' start-up


def workers() -> int:
    """CPU cores this process may use (SCENEMOTION_WORKERS overrides, e.g. 1 to profile serially)."""
    if os.environ.get("SCENEMOTION_WORKERS"):
        return max(1, int(os.environ["SCENEMOTION_WORKERS"]))
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def ordered_map(fn: Callable[[T], R], jobs: Iterable[T], processes: int | None = None,
                serial_below: int = SERIAL_BELOW) -> list[R]:
    """[fn(j) for j in jobs], computed by up to `processes` (default: every core) spawned workers.
    `fn` must be a module-level function and jobs and results picklable."""
    jobs = list(jobs)
    n = min(processes or workers(), len(jobs))
    if n <= 1 or len(jobs) < serial_below:
        return [fn(j) for j in jobs]
    with ProcessPoolExecutor(n, mp_context=get_context("spawn"), initializer=_one_core_each) as pool:
        return list(pool.map(fn, jobs, chunksize=max(1, len(jobs) // (4 * n))))


def _one_core_each() -> None:
    """Workers share the cores among themselves: no intra-op threads and no pools of their own on top."""
    import torch

    torch.set_num_threads(1)
    os.environ["SCENEMOTION_WORKERS"] = "1"
