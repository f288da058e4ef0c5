"""core.parallel: ordered_map gives the same list in the same order whether it runs in workers or here; a Pool's
jobs give what they would here, from workers that inherited its state."""

from __future__ import annotations

import os

import numpy as np

from core.parallel import SERIAL_BELOW, Pool, ordered_map, workers


def _draw(seed: int) -> tuple[int, float, int]:
    """A job that depends only on its own seed, and says which process ran it."""
    return seed, float(np.random.default_rng(seed).random()), os.getpid()


def test_workers_return_what_a_serial_loop_does_in_order():
    jobs = list(range(SERIAL_BELOW + 4))[::-1]
    spread = ordered_map(_draw, jobs, processes=2)
    here = [_draw(j) for j in jobs]
    assert [r[:2] for r in spread] == [r[:2] for r in here]
    assert {r[2] for r in spread} - {os.getpid()}, "no job ran in a worker process"


def test_a_small_batch_or_one_core_stays_in_this_process(monkeypatch):
    assert {r[2] for r in ordered_map(_draw, range(SERIAL_BELOW - 1), processes=2)} == {os.getpid()}
    monkeypatch.setenv("SCENEMOTION_WORKERS", "1")
    assert workers() == 1
    assert {r[2] for r in ordered_map(_draw, range(SERIAL_BELOW + 4))} == {os.getpid()}


# --- Pool: a run's jobs on forked workers that hold its state ----------------------------------------------


class _Unpicklable:
    """State that could not be sent to a worker, only inherited by one forked with it."""

    def __init__(self) -> None:
        self.scale = 3.0
        self.handle = lambda x: x  # lambdas do not pickle

    def __reduce__(self):
        raise TypeError("this state is inherited by fork, never pickled")


def _scaled(state: _Unpicklable, x: float) -> tuple[float, int]:
    return state.scale * x, os.getpid()


def _fails(state: _Unpicklable, x: float) -> float:
    raise ValueError(f"no good: {x}")


def _dies_in_a_worker(state: _Unpicklable, parent: int) -> str:
    if os.getpid() != parent:
        os._exit(1)  # as a worker killed for its memory would
    return "here"


def test_pool_jobs_run_in_workers_that_inherited_the_state_and_return_what_they_would_here():
    state = _Unpicklable()
    with Pool(state, processes=2) as pool:
        jobs = [pool.submit(_scaled, float(x)) for x in range(6)]
        got = [j.result() for j in jobs]
    assert [g[0] for g in got] == [3.0 * x for x in range(6)]
    assert {g[1] for g in got} - {os.getpid()}, "no job ran in a worker process"


def test_a_failing_job_raises_its_own_error_and_one_whose_worker_died_runs_here():
    with Pool(_Unpicklable(), processes=2) as pool:
        failing = pool.submit(_fails, 1.5)
        try:
            failing.result()
        except ValueError as e:
            assert "no good: 1.5" in str(e)
        else:
            raise AssertionError("the job's error was lost")
        assert pool.submit(_dies_in_a_worker, os.getpid()).result() == "here"
        assert pool.processes == 1 and pool.submit(_scaled, 2.0).result() == (6.0, os.getpid())


def test_one_core_or_no_fork_runs_the_jobs_here(monkeypatch):
    with Pool(_Unpicklable(), processes=1) as pool:
        assert pool.submit(_scaled, 1.0).result() == (3.0, os.getpid())
    monkeypatch.setattr("multiprocessing.get_all_start_methods", lambda: ["spawn"])
    with Pool(_Unpicklable(), processes=2) as pool:
        assert pool.processes == 1 and pool.submit(_scaled, 1.0).result()[1] == os.getpid()
