"""core.pipeline: each stage recomputes only when its own inputs change; everything upstream stays bit-identical."""

import threading
from dataclasses import replace

import numpy as np
import pytest

from core.errors import UserError
from core.pipeline import AnchorEdit, Cancelled, Pipeline, Request
from core.planning.constraints import Constraint
from core.scene.builtin import resolve_scene


@pytest.fixture(scope="module")
def run():
    seen = []
    pipe = Pipeline(resolve_scene("studio"), progress=seen.append)
    req = Request.of("sit,stand", seed=2, samples=2)
    return pipe, req, pipe.run(req), seen


def _same_anchors(a, b) -> bool:
    return all(np.array_equal(x.choice.xy, y.choice.xy) and x.choice.yaw == y.choice.yaw and x.body is y.body
               for x, y in zip(a.chosen_anchors, b.chosen_anchors))


def _same_paths(a, b) -> bool:
    return all(np.array_equal(x.points, y.points) for x, y in zip(a.chosen_paths, b.chosen_paths))


def test_a_run_holds_k_alternatives_per_stage_and_one_motion(run):
    _, req, r, seen = run
    assert len(r.anchors) == 2 and all(len(a) == 2 for a in r.anchors)
    assert len(r.paths) == 1 and len(r.paths[0]) == 2 and len(r.segments[0]) == 2
    assert len(r.motion) == len(r.segments[0][0]) and np.isfinite(r.motion.trans).all()
    assert set(r.recomputed) == {"anchors", "paths", "motion"}
    assert {p.stage for p in seen} == {"anchors", "paths", "motion"}


def test_resampling_stage_2_keeps_the_anchors_bit_identical(run):
    pipe, req, r, _ = run
    r2 = pipe.run(replace(req, paths=replace(req.paths, seed=9)))
    assert r2.recomputed == ("paths", "motion") and _same_anchors(r, r2)
    assert not _same_paths(r, r2)


def test_resampling_stage_3_keeps_anchors_and_paths_bit_identical(run):
    pipe, req, r, _ = run
    r3 = pipe.run(replace(req, motion=replace(req.motion, seed=9)))
    assert r3.recomputed == ("motion",) and _same_anchors(r, r3) and _same_paths(r, r3)
    assert not np.array_equal(r.motion.rotations, r3.motion.rotations)


def test_choosing_another_alternative_recomputes_nothing_upstream(run):
    pipe, req, r, _ = run
    again = pipe.run(req)
    assert again.recomputed == () and _same_paths(r, again)
    other = pipe.run(replace(req, motion=replace(req.motion, choice=(1,))))
    assert other.recomputed == ()
    assert not np.array_equal(other.motion.trans, r.motion.trans)


def test_moving_an_anchor_replans_downstream_and_says_whether_it_fits(run):
    pipe, req, r, _ = run
    stand = r.chosen_anchors[1].choice
    step = next(np.array(d) for d in ((0.3, 0.0), (-0.3, 0.0), (0.0, 0.3), (0.0, -0.3))
                if np.isfinite(pipe.anchor_fit(r.chosen_anchors[1], tuple(stand.xy + d), stand.yaw)))
    moved = pipe.run(replace(req, edits=(AnchorEdit(1, tuple(float(v) for v in stand.xy + step), stand.yaw),)))
    assert moved.recomputed == ("paths", "motion")
    assert np.allclose(moved.chosen_anchors[1].choice.xy, stand.xy + step)
    assert np.array_equal(moved.chosen_anchors[0].choice.xy, r.chosen_anchors[0].choice.xy)
    assert moved.anchor_valid == [True, True]
    table = next(o for o in pipe.scene.objects if o.label == 5)  # a table: no one stands inside it
    inside = tuple(float(v) for v in table.center[:2])
    assert np.isnan(pipe.anchor_fit(r.chosen_anchors[1], inside, 0.0))
    assert np.isfinite(pipe.anchor_fit(r.chosen_anchors[1], tuple(stand.xy), stand.yaw))
    assert pipe.run(replace(req, edits=(AnchorEdit(1, inside, 0.0),))).anchor_valid == [True, False]


def test_an_avoid_mask_replans_paths_only(run):
    pipe, req, r, _ = run
    mask = np.zeros(pipe.planning.grid.shape, bool)
    mask[:3] = True
    r2 = pipe.run(replace(req, constraints=(Constraint(mask, "avoid"),)))
    assert r2.recomputed == ("paths", "motion") and _same_anchors(r, r2)


def test_a_cancelled_run_raises_and_leaves_the_cache_usable(run):
    pipe, req, r, _ = run
    stop = threading.Event()
    stop.set()
    with pytest.raises(Cancelled):
        pipe.run(replace(req, motion=replace(req.motion, seed=123)), cancel=stop)
    assert pipe.run(req).recomputed == ()


def test_a_choice_beyond_the_held_alternatives_is_one_sentence(run):
    pipe, req, _, _ = run
    with pytest.raises(UserError, match="only 2 are held"):
        pipe.run(replace(req, paths=replace(req.paths, choice=(5,))))


def test_one_action_is_a_held_pose():
    r = Pipeline(resolve_scene("studio")).run(Request.of("stand", seed=0))
    assert r.paths == [] and len(r.motion) == 30
    assert np.allclose(r.motion.trans, r.motion.trans[0])


def test_anchors_a_blocked_band_cuts_apart_are_one_sentence(run):
    pipe, _, r, _ = run
    grid, walk = pipe.planning.grid, pipe.floor
    cols = np.flatnonzero(walk.any(axis=0))
    middle = cols[len(cols) // 2]
    band = np.zeros(grid.shape, bool)
    band[:, middle - 1:middle + 2] = True
    left, right = (grid.center_of(np.argwhere(walk[:, c:c + 1]) + [0, c])[0] for c in (cols[2], cols[-3]))
    req = Request.of("stand,stand", seed=1, constraints=(Constraint(band, "block"),),
                     edits=(AnchorEdit(0, tuple(left), 0.0), AnchorEdit(1, tuple(right), 0.0)))
    with pytest.raises(UserError, match="block"):
        pipe.run(req)


def test_an_optimised_sequence_stays_out_of_the_scene_and_on_its_supports(run):
    """Issue 7's per-frame scene fit: every frame of an optimised lie -> sit -> stand sequence keeps 95 % of
    the body out of the scene and neither sinks nor floats beyond the 3 cm bound; so do its anchors."""
    from core.anchors.placement import scoring_vertices_at
    from core.metrics.scene_fit import FIT_BOUND, scene_fit

    pipe = run[0]
    result = pipe.run(Request.of("lie,sit,stand", seed=1, optimise_anchors=True, optimise_motion=True))
    for a in result.chosen_anchors:
        v = scoring_vertices_at(a.body, a.choice.xy, a.choice.yaw, a.choice.z)
        assert -float(pipe.placement.sdf(v).min()) <= FIT_BOUND, a.choice.action
    fit = scene_fit(result.motion, pipe.placement.sdf, step=1)
    assert fit.worst_non_collision >= 0.95, fit.worst_non_collision
    assert fit.max_sink <= FIT_BOUND and fit.max_float <= FIT_BOUND, (fit.max_sink, fit.max_float)


def test_a_run_on_worker_processes_gives_what_one_process_gives(run, monkeypatch):
    pipe = run[0]
    req = Request.of("sit,stand,walk", seed=4, samples=2, optimise_motion=True)
    spread = pipe.run(req)
    pipe.cache.clear()
    monkeypatch.setenv("SCENEMOTION_WORKERS", "1")
    here = pipe.run(req)
    for a, b in zip(sum(spread.anchors, []), sum(here.anchors, [])):
        assert np.array_equal(a.choice.xy, b.choice.xy) and (a.choice.yaw, a.choice.z) == (b.choice.yaw, b.choice.z)
    # A worker runs torch on one thread, this process on several: their sums can differ in the last bit, and
    # the clean-up's retiming carries that into where its frames fall, its bend-out's Adam steps into an arm
    # (2e-5 rad at an elbow, studio seed 4).
    for a, b in zip(sum(spread.segments, []), sum(here.segments, [])):
        assert len(a) == len(b) and np.allclose(a.trans, b.trans, atol=1e-6)
        assert np.allclose(a.rotations, b.rotations, atol=1e-4)
