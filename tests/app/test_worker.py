"""The studio's pipeline thread without a window: cancelling keeps what is on screen, the thread runs at a
lower priority than the UI, and a delivery carries matrices for every body (no meshes to upload)."""

from __future__ import annotations

import os
import time

import numpy as np
import pytest

from app.studio.worker import GHOST_TOPOLOGY, WORKER_NICENESS, RunDelivery, Worker
from core.pipeline import Request
from core.scene.builtin import resolve_scene


@pytest.fixture(scope="module")
def worker():
    w = Worker(resolve_scene("bedroom"))
    yield w
    w.close()


def _wait(worker: Worker, seconds: float = 240.0) -> list:
    end = time.perf_counter() + seconds
    got: list = []
    while time.perf_counter() < end:
        got += worker.poll()
        if not worker.busy:
            return got + worker.poll()
        time.sleep(0.02)
    raise AssertionError("the worker never went idle")


def test_a_delivery_is_matrices_for_every_body(worker):
    worker.submit_run(Request.of("sit,stand", samples=2))
    got = [d for d in _wait(worker) if isinstance(d, RunDelivery)]
    assert len(got) == 1
    d = got[0]
    assert len(d.anchor_skins) == 2 and all(s.shape == (22, 4, 4) for s in d.anchor_skins)
    assert d.ghosts and all(g.skin.shape == (22, 4, 4) for g in d.ghosts)
    assert d.skin.shape == (len(d.result.motion), 22, 4, 4)
    assert len(d.ghost_binding.vertices) < len(d.binding.vertices) // 5  # ghosts use the coarse mesh
    from core.anchors.placement import placed_vertices

    # The skinned anchor lands where the placement put its exact body (mm, not a different spot).
    c = d.result.chosen_anchors[0]
    exact = placed_vertices(c.body, c.choice.xy, c.choice.yaw, c.choice.z)
    assert np.abs(d.anchor_vertices[0].mean(0) - exact.mean(0)).max() < 0.02
    assert GHOST_TOPOLOGY == "scoring"
    # The Timeline's marks: per frame, each foot's contact and the scene fit, with their runs.
    m, frames = d.marks, len(d.result.motion)
    assert m.contact.shape == (frames, 2) and m.inside.shape == m.floating.shape == m.jolts.shape == (frames,)
    assert not m.jolts.any()  # no pop, spin or teleport in a sit -> stand
    assert m.contact.any(1).mean() > 0.5  # sitting, getting up and standing: mostly a foot down
    assert all(m.contact[a:b, 0].all() and (b == frames or not m.contact[b, 0]) for a, b in m.spans["left foot"])
    assert sum(b - a for a, b in m.spans["inside"]) == m.inside.sum()


def test_cancel_stops_the_run_and_delivers_nothing(worker):
    worker.submit_run(Request.of("sit,stand,lie", seed=7, samples=3))
    time.sleep(0.3)
    worker.cancel()
    got = _wait(worker, 60.0)
    assert not [d for d in got if isinstance(d, RunDelivery)], "a cancelled run still delivered"
    worker.submit_run(Request.of("sit,stand", samples=2))  # the cache and the thread still work
    assert [d for d in _wait(worker) if isinstance(d, RunDelivery)]


@pytest.mark.skipif(not hasattr(os, "getpriority"), reason="no per-thread priorities here")
def test_the_pipeline_thread_yields_to_the_ui(worker):
    tid = worker._thread.native_id
    assert os.getpriority(os.PRIO_PROCESS, tid) - os.getpriority(os.PRIO_PROCESS, 0) == WORKER_NICENESS


def test_a_motion_the_cache_answers_is_not_scored_again(worker):
    """An undo hands back a request seen before: its frame marks come from the worker's own cache."""
    runs = []
    for seed in (0, 1, 0):
        worker.submit_run(Request.of("sit,stand", samples=2, seed=seed))
        runs += [d for d in _wait(worker) if isinstance(d, RunDelivery)]
    assert len(runs) == 3 and runs[2].marks is runs[0].marks and runs[1].marks is not runs[0].marks
