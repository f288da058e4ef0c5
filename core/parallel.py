"""Independent jobs spread over the machine's cores, in worker processes.

Two kinds. `ordered_map`, for dataset generation that is independent per room: each job depends only
on its own arguments (every room draws from a generator seeded by its own seed), so the result is the
same list, in the same order, for any number of workers; processes are spawned, a second or two each
(imports, numba's cached kernels), so small batches run in this process. And `Pool`, for the jobs of
one synthesis (each motion's clean-up): its workers are forked from the process that holds the scene's
fields, so they start with them in memory and are sent only each job's own arguments, at no start-up
cost worth a benchmark. A forked worker runs torch on one thread from its first job, so it never
enters an OpenMP region, where a forked runtime can deadlock (torch's own DataLoader workers do the
same). Without fork (macOS's and Windows' default) or with one core, a Pool runs its jobs here.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterable
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from multiprocessing import get_context
from typing import Any, TypeVar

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


_STATE: Any = None  # in a Pool's worker: the state it was forked with


class Pool:
    """Jobs `fn(state, *args)` on up to `processes` workers (default: every core) forked, on the first
    submit, from this process with `state` in memory; `fn` must be a module-level function and its
    arguments and result picklable. A context manager: the workers live for one batch of jobs, so they
    never hold a stale copy of the state. A job's result is what it would be here: one that raises,
    raises from `Job.result()`; one whose worker died (killed for memory) is run here instead, and so is
    every later job."""

    def __init__(self, state: Any, processes: int | None = None) -> None:
        self.state = state
        forks = "fork" in multiprocessing.get_all_start_methods()
        self.processes = (processes or workers()) if forks else 1
        self._executor: ProcessPoolExecutor | None = None

    def submit(self, fn: Callable[..., R], *args: Any) -> "Job":
        if self.processes > 1:
            if self._executor is None:
                self._executor = ProcessPoolExecutor(self.processes, mp_context=get_context("fork"),
                                                     initializer=_adopt, initargs=(self.state,))
            try:
                return Job(self, fn, args, self._executor.submit(_run, fn, *args))
            except BrokenProcessPool:
                self._broken()
        return Job(self, fn, args, None)

    def __enter__(self) -> "Pool":
        return self

    def __exit__(self, kind, *_) -> None:
        """The workers stop: once their jobs are done, or, leaving on an error (a cancelled run), with the
        jobs not yet started dropped and the running ones left to finish unread."""
        if self._executor is not None:
            self._executor.shutdown(wait=kind is None, cancel_futures=kind is not None)
            self._executor = None

    def _broken(self) -> None:
        self.processes = 1
        if self._executor is not None:
            self._executor.shutdown(wait=False, cancel_futures=True)
            self._executor = None


class Job:
    """One submitted job: its result, from a worker or computed here."""

    def __init__(self, pool: Pool, fn: Callable[..., Any], args: tuple, future: Future | None) -> None:
        self._pool, self._fn, self._args, self._future = pool, fn, args, future
        if future is None:
            self._value, self._error = _attempt(fn, pool.state, args)

    def result(self) -> Any:
        if self._future is not None:
            try:
                return self._future.result()
            except BrokenProcessPool:
                self._pool._broken()
                self._future = None
                self._value, self._error = _attempt(self._fn, self._pool.state, self._args)
        if self._error is not None:
            raise self._error
        return self._value

    def cancel(self) -> None:
        """Not started yet: never started (a job already running finishes, unread)."""
        if self._future is not None:
            self._future.cancel()


def _attempt(fn: Callable[..., Any], state: Any, args: tuple) -> tuple[Any, BaseException | None]:
    try:
        return fn(state, *args), None
    except Exception as e:  # raised again from Job.result(), as a worker's would be
        return None, e


def _adopt(state: Any) -> None:
    global _STATE
    _STATE = state
    _one_core_each()


def _run(fn: Callable[..., R], *args: Any) -> R:
    return fn(_STATE, *args)
