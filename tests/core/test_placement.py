"""Stage-1 placement scoring: the validity heatmap lights up what each action can use, nothing else."""

import numpy as np
import pytest
from scipy import ndimage

from core.anchors.placement import PlacementScene, PosedBody, nan_best, score_pose
from core.data.static_poses import sample_poses
from core.scene import labels as L
from core.scene.builtin import resolve_scene


@pytest.fixture(scope="module")
def bedroom():
    return PlacementScene.build(resolve_scene("bedroom"))


def _best(ps, action, n=4, seed=0):
    maps = [score_pose(ps, PosedBody.of(p)).heatmap for p in sample_poses(action, n, np.random.default_rng(seed))]
    return nan_best(np.stack(maps))


def test_sit_heatmap_lights_up_seats_and_nothing_else(bedroom):
    hm = _best(bedroom, "sit")
    valid = np.isfinite(hm)
    seats = np.isin(bedroom.heights.label, [L.CHAIR, L.SOFA, L.BED, L.STOOL])
    near_seat = ndimage.binary_dilation(seats, iterations=3)  # the pelvis may sit on a seat's edge
    assert valid.sum() > 30 and not (valid & ~near_seat).any()
    used = []
    for seat in bedroom.scene.seats():
        (i0, j0), (i1, j1) = bedroom.grid.cell_of(seat.footprint)
        used.append(valid[i0:i1 + 1, j0:j1 + 1].any())
    assert sum(used) >= 2  # more than one kind of seat is usable


def test_stand_heatmap_is_free_floor(bedroom):
    hm = _best(bedroom, "stand", n=2)
    valid = np.isfinite(hm)
    assert valid.sum() > 200 and not (valid & ~bedroom.walkable).any()


def test_lie_heatmap_is_on_the_bed(bedroom):
    hm = _best(bedroom, "lie", n=3)
    valid = np.isfinite(hm)
    on_bed = ndimage.binary_dilation(bedroom.heights.label == L.BED, iterations=2)
    assert valid.sum() > 20 and not (valid & ~on_bed).any()


def test_scores_are_reproducible(bedroom):
    p = sample_poses("sit", 1, np.random.default_rng(3))[0]
    a, b = score_pose(bedroom, PosedBody.of(p)), score_pose(bedroom, PosedBody.of(p))
    assert np.array_equal(a.score, b.score, equal_nan=True)


def test_a_chosen_anchor_settles_out_of_what_carries_it(bedroom):
    """settle_height lifts a body whose whole scoring mesh sinks deeper than SINK_LIMIT (the scored subset
    can miss a thigh), and leaves one that already rests within it alone."""
    import torch

    from core.anchors.placement import MAX_SETTLE_LIFT, SINK_LIMIT, scoring_vertices_at, settle_height

    p = sample_poses("lie", 1, np.random.default_rng(0))[0]  # on the bed: a chair's thin seat is shallow inside
    body = PosedBody.of(p)
    s = score_pose(bedroom, body)
    i, j, k = np.argwhere(np.isfinite(s.score))[np.nanargmax(s.score[np.isfinite(s.score)])]
    xy, yaw = bedroom.grid.center_of(np.array([i, j])), 2 * np.pi * k / s.score.shape[-1]

    def deepest(z: float) -> float:
        with torch.no_grad():
            return float(bedroom.sdf(scoring_vertices_at(body, xy, yaw, z)).min())

    z = float(s.z[i, j, k])
    sunk = z
    while deepest(sunk) > -SINK_LIMIT - 0.008:  # pressed into the mattress
        sunk -= 0.005
        assert sunk > z - 0.1
    lifted = settle_height(bedroom, body, xy, yaw, sunk)
    assert sunk < lifted <= sunk + MAX_SETTLE_LIFT and deepest(lifted) >= -SINK_LIMIT - 0.005
    rested = settle_height(bedroom, body, xy, yaw, lifted + 0.01)
    assert rested == pytest.approx(lifted + 0.01)  # within the limit already: unchanged


def test_a_polished_anchor_still_too_deep_gives_way_to_the_next_pose_sample(bedroom, monkeypatch):
    """With optimisation an anchor whose deepest vertex is beyond the 3 cm bound after its bend-out is traded for
    the next pose sample; when every try is that deep, the least deep is kept. Without, the first is taken."""
    import core.anchors.stage as stage
    from core.anchors.optimise import OptimiseConfig
    from core.anchors.pose_cvae import load_pose_cvae

    model, seen = load_pose_cvae(), []

    def deepest(depths):
        it = iter(depths)

        def fake(ps, body, choice):
            seen.append((next(it), choice))
            return seen[-1][0]
        return fake

    monkeypatch.setattr(stage, "_deepest", deepest([0.06, 0.04, 0.0]))
    out = stage.place_anchors(bedroom, ["sit"], model, seed=0, optimise=OptimiseConfig())
    assert len(seen) == 3 and out[0].choice is seen[2][1]
    seen.clear()
    monkeypatch.setattr(stage, "_deepest", deepest([0.06, 0.04, 0.05, 0.07]))
    out = stage.place_anchors(bedroom, ["sit"], model, seed=0, optimise=OptimiseConfig(), tries=4)
    assert len(seen) == 4 and out[0].choice is seen[1][1]
    seen.clear()
    stage.place_anchors(bedroom, ["sit"], model, seed=0)
    assert not seen
