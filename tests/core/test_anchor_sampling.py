"""Same-action penalty and sampling: repeated actions spread over different objects."""

import numpy as np
import pytest

from core.anchors.placement import PlacementScene, PosedBody, score_pose
from core.anchors.sampling import SamplingConfig, choose
from core.data.static_poses import sample_poses
from core.scene.builtin import resolve_scene


@pytest.fixture(scope="module")
def studio_sit():
    ps = PlacementScene.build(resolve_scene("studio"))
    assert len(ps.scene.seats()) >= 5
    placements = [score_pose(ps, PosedBody.of(p)) for p in sample_poses("sit", 4, np.random.default_rng(0))]
    return ps, max(placements, key=lambda p: np.isfinite(p.heatmap).sum())


def _objects(ps, choices):
    names = []
    for c in choices:
        hits = [o.name for o in ps.scene.seats() if np.all(c.xy >= o.footprint[0] - 0.15)
                and np.all(c.xy <= o.footprint[1] + 0.15)]
        names.append(hits[0] if hits else None)
    return names


def _place(placements, config, n=5, seed=1):
    rng, got = np.random.default_rng(seed), []
    for _ in range(n):
        got.append(choose(placements, "sit", rng, got, config))
    return got


def test_penalty_spreads_five_sit_anchors_over_objects(studio_sit):
    ps, placements = studio_sit
    spread = _objects(ps, _place(placements, SamplingConfig()))
    greedy = _objects(ps, _place(placements, SamplingConfig(penalty=False, sample=False)))
    assert None not in spread and len(set(spread)) >= 4
    assert len(set(greedy)) < len(set(spread))


def test_sampling_is_seeded(studio_sit):
    _, placements = studio_sit
    a = _place(placements, SamplingConfig(), seed=7)
    b = _place(placements, SamplingConfig(), seed=7)
    assert [c.cell for c in a] == [c.cell for c in b] and [c.yaw_index for c in a] == [c.yaw_index for c in b]


def test_nothing_possible_gives_none(studio_sit):
    _, placements = studio_sit
    from dataclasses import replace

    empty = replace(placements, score=np.full_like(placements.score, np.nan))
    assert choose(empty, "sit", np.random.default_rng(0)) is None


def test_stage_one_places_cvae_anchors_reproducibly(studio_sit):
    from core.anchors.pose_cvae import load_pose_cvae
    from core.anchors.stage import place_anchors

    ps, _ = studio_sit
    model = load_pose_cvae()
    a = place_anchors(ps, ["sit", "stand", "sit"], model, seed=3)
    b = place_anchors(ps, ["sit", "stand", "sit"], model, seed=3)
    assert all(x is not None for x in a)
    assert [x.choice.cell for x in a] == [x.choice.cell for x in b]
    assert [x.choice.action for x in a] == ["sit", "stand", "sit"]
    assert ps.walkable[a[1].choice.cell]  # the stander is on free floor
