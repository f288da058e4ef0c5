"""core.parallel.ordered_map: the same list in the same order whether it runs in workers or here."""

from __future__ import annotations

import os

import numpy as np

from core.parallel import SERIAL_BELOW, ordered_map, workers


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
