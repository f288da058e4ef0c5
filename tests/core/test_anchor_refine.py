"""Stage 1 after sampling: post-optimisation, the PlaceRefiner, Table 1, and what no scene can offer."""

from dataclasses import replace

import numpy as np
import pytest
import torch

from core.anchors.evaluate import COLUMNS, ROWS, diversity, table1
from core.anchors.optimise import optimise_rigid, optimise_with_pose
from core.anchors.placement import PlacementScene, PosedBody, score_at, score_pose
from core.anchors.pose_cvae import load_pose_cvae
from core.anchors.refiner import load_refiner, refine
from core.anchors.refiner_training import train_refiner
from core.anchors.sampling import choose
from core.anchors.stage import parse_actions, place_anchors
from core.data.static_poses import sample_poses
from core.errors import UserError
from core.scene import labels as L
from core.scene.builtin import resolve_scene
from core.scene.procedural import generate_room
from core.scene.scene import Scene


@pytest.fixture(scope="module")
def studio():
    return PlacementScene.build(resolve_scene("studio"))


@pytest.fixture(scope="module")
def quick_refiner(tmp_path_factory):
    out = tmp_path_factory.mktemp("refiner") / "place_refiner.pt"
    result = train_refiner(out, quick=True)
    return out, result


def _jittered_sits(ps, n=12, seed=0):
    rng = np.random.default_rng(seed)
    body = PosedBody.of(sample_poses("sit", 1, rng)[0])
    placements = score_pose(ps, body)
    chosen = [choose(placements, "sit", rng) for _ in range(n)]
    xy = np.array([c.xy for c in chosen]) + rng.normal(0, 0.06, (n, 2))
    yaw = np.array([c.yaw for c in chosen]) + rng.normal(0, 0.15, n)
    return body, xy, yaw, np.array([c.z for c in chosen])


def test_scores_are_invariant_to_translating_the_whole_scene():
    scene = generate_room(100_003)
    shift = np.array([3.2, -2.0, 0.0], np.float32)  # whole cells and voxels, so the grids align the same way
    moved = replace(scene, vertices=scene.vertices + shift,
                    solid=(scene.solid[0] + shift, scene.solid[1]) if scene.solid is not None else None)
    a, b = PlacementScene.build(scene), PlacementScene.build(moved)
    body = PosedBody.of(sample_poses("sit", 1, np.random.default_rng(1))[0])
    sa, sb = score_pose(a, body).score, score_pose(b, body).score
    assert sa.shape == sb.shape
    same_nan = np.isnan(sa) == np.isnan(sb)
    assert same_nan.mean() > 0.999 and np.isfinite(sa).sum() > 10
    both = np.isfinite(sa) & np.isfinite(sb)
    assert np.allclose(sa[both], sb[both], atol=1e-3)


def test_rigid_post_optimisation_fits_better_and_never_worse(studio):
    body, xy, yaw, z = _jittered_sits(studio)
    out = optimise_rigid(studio, body, xy, yaw, z)
    assert np.all(out.loss_after <= out.loss_before + 1e-7)
    assert out.loss_after.mean() < 0.8 * out.loss_before.mean()
    assert np.abs(out.xy - xy).max() < 0.3  # it polishes, it does not relocate
    before, _ = score_at(studio, body, torch.from_numpy(xy), torch.from_numpy(yaw))
    after, _ = score_at(studio, body, torch.from_numpy(out.xy), torch.from_numpy(out.yaw))
    assert np.isfinite(after).sum() >= np.isfinite(before).sum()


def test_pose_post_optimisation_returns_a_fitting_body(studio):
    body, xy, yaw, z = _jittered_sits(studio, n=1, seed=2)
    out = optimise_with_pose(studio, body, xy[0], float(yaw[0]), float(z[0]), load_pose_cvae())
    assert out.loss_after[0] <= out.loss_before[0]
    assert out.body is not None and out.body.vertices.shape == body.vertices.shape


def test_refiner_quick_training_loss_falls(quick_refiner):
    _, result = quick_refiner
    assert result.history[-1]["recon"] < 0.8 * result.history[0]["recon"]
    assert np.isfinite(result.final["loss"])


def test_refined_anchors_stay_valid_and_near(studio, quick_refiner):
    model = load_refiner(quick_refiner[0])
    rng = np.random.default_rng(0)
    body = PosedBody.of(sample_poses("sit", 1, rng)[0])
    placements = score_pose(studio, body)
    gen = torch.Generator().manual_seed(0)
    for _ in range(6):
        c = choose(placements, "sit", rng)
        r = refine(studio, body, c, model, gen)
        assert np.isfinite(r.score) and np.linalg.norm(r.xy - c.xy) < 0.6
        s, _ = score_at(studio, body, torch.tensor(r.xy[None]), torch.tensor([r.yaw]))
        assert np.isfinite(s[0])


def test_refining_is_reproducible(studio, quick_refiner):
    model = load_refiner(quick_refiner[0])
    names = parse_actions("sit,stand")
    a = place_anchors(studio, names, load_pose_cvae(), seed=4, refiner=model)
    b = place_anchors(studio, names, load_pose_cvae(), seed=4, refiner=model)
    assert [p.choice.xy.tolist() for p in a] == [p.choice.xy.tolist() for p in b]
    assert all(len(p.candidates) >= 1 for p in a)


def test_diversity_of_identical_anchors_is_zero():
    same = np.ones((50, 5))
    assert diversity(same) == (0.0, 0.0)
    spread = np.random.default_rng(0).normal(size=(100, 5))
    entropy, cluster = diversity(spread)
    assert 2.0 < entropy <= np.log(20) + 1e-9 and cluster > 0


def test_table1_tiny_run_has_every_row_and_column_in_range(quick_refiner):
    t = table1(scenes=1, samples=6, actions=("sit",), refiner_path=quick_refiner[0])
    assert list(t.rows) == list(ROWS) and t.columns == COLUMNS
    for values in t.rows.values():
        assert len(values) == len(COLUMNS) and all(np.isfinite(values))
    assert all(0.0 <= t.value(r, "Non-collision w/ opt") <= 1.0 for r in ROWS)
    assert "scenemotion eval --table 1" in t.setup["command"]


def _empty_room() -> Scene:
    import trimesh

    floor = trimesh.creation.box((4.0, 4.0, 0.1))
    floor.apply_translation((2.0, 2.0, -0.05))
    return Scene.from_parts("empty", [(L.FLOOR, np.asarray(floor.vertices), np.asarray(floor.faces))])


@pytest.mark.parametrize("action, needs", [("sit", "chair"), ("lie", "bed")])
def test_an_action_the_scene_cannot_offer_is_one_sentence(action, needs):
    ps = PlacementScene.build(_empty_room())
    with pytest.raises(UserError, match=rf"cannot place '{action}': the scene has no .*{needs}"):
        place_anchors(ps, [action], load_pose_cvae(), seed=0, tries=1)


def test_an_unknown_action_is_one_sentence():
    with pytest.raises(UserError, match="give a comma-separated list of"):
        parse_actions("sit,dance")
