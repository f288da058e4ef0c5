"""Stage 3: encoding, the Transformer CVAE's masks and seeds, a quick training run, completion, post-opt."""

from dataclasses import replace

import numpy as np
import pytest
import torch

from core.body.anny_body import anny_body
from core.metrics.physical import joints_of
from core.motion.complete import MotionScene, complete
from core.motion.encoding import (MAX_FRAMES, PoseAnchor, SegmentFrame, pad, path_of_motion, token_count,
                                  upsample)
from core.motion.model import MotionConfig, MotionModel
from core.motion.postopt import postoptimise
from core.motion.training import Batches, build_examples, cached_motions, room_of, train_motion, training_tensors
from core.models.train import load_checkpoint

TINY = MotionConfig(width=32, latent=8, heads=2, layers=1, ff=64, points=32)


@pytest.fixture(scope="module")
def motions():
    return cached_motions(5, 3, cache=False)[0]


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    out = tmp_path_factory.mktemp("motion") / "motion_cvae.pt"
    result = train_motion(out, quick=True, seed=0)
    return out, result


def test_segment_frame_round_trips():
    f = SegmentFrame.between(np.array([1.0, 2.0]), np.array([3.0, 4.0]))
    xy = np.random.default_rng(0).normal(size=(5, 2))
    assert np.allclose(f.xy_to_world(f.xy_to_local(xy)), xy)
    assert np.allclose(f.xy_to_local(np.array([3.0, 4.0])), [np.sqrt(8), 0.0])


def test_upsample_keeps_the_ends():
    tokens = torch.randn(token_count(100), 5)
    out = upsample(tokens, 100)
    assert out.shape == (100, 5) and torch.allclose(out[0], tokens[0]) and torch.allclose(out[-1], tokens[-1])


def test_variable_length_batches_are_masked(motions):
    arrays, _ = build_examples(motions, TINY, seed=0)
    model = MotionModel(TINY).eval()
    data = training_tensors(arrays, model)
    lengths = data["mask"].sum(1)
    assert len(set(lengths.tolist())) > 1 and data["root"].shape[1] == int(lengths.max())
    short = int(lengths.argmin())
    z = torch.randn(len(lengths), TINY.latent, generator=torch.Generator().manual_seed(0))
    with torch.no_grad():
        ctx, steps = model.refiner.condition(data)
        together = model.refiner.cvae.decode(z, ctx, steps, data["mask"])
        one = {k: v[[short]] for k, v in data.items()}
        n = int(lengths[short])
        one = {k: v[:, :n] if k in ("root", "body", "path", "mask", "joints") else v for k, v in one.items()}
        ctx1, steps1 = model.refiner.condition(one)
        alone = model.refiner.cvae.decode(z[[short]], ctx1, steps1, one["mask"])
    assert torch.allclose(together[short, :n], alone[0], atol=1e-5)  # padding changes nothing


def test_batches_cut_to_their_longest(motions):
    arrays, _ = build_examples(motions, TINY, seed=0)
    data = training_tensors(arrays, MotionModel(TINY))
    for batch in Batches(data, 2, seed=0):
        assert batch["mask"][:, -1].any() and batch["root"].shape[:2] == batch["mask"].shape


def test_pad_masks():
    x, m = pad([np.ones((3, 2)), np.ones((5, 2))])
    assert x.shape == (2, 5, 2) and m.sum() == 8 and not m[0, 3:].any()


def test_quick_training_lowers_the_loss_and_loads(trained):
    out, result = trained
    assert result.history[-1]["loss"] < result.history[0]["loss"]
    model = load_checkpoint(out, MotionModel).model
    assert isinstance(model.config, MotionConfig) and model.config.frames_per_metre > 0


def _case(motions):
    m = motions[0]
    return MotionScene(room_of(m)), PoseAnchor.of_frame(m, 0), PoseAnchor.of_frame(m, len(m) - 1), \
        path_of_motion(m.trans[:, :2])


def test_complete_is_seeded_finite_and_follows_the_length(trained, motions):
    model = load_checkpoint(trained[0], MotionModel).model
    ms, start, end, path = _case(motions)
    a = complete(ms, start, end, path, model, samples=3, seed=4)
    b = complete(ms, start, end, path, model, samples=3, seed=4)
    assert len(a) == 3 and all(np.array_equal(x.rotations, y.rotations) for x, y in zip(a, b))
    assert all(np.isfinite(m.trans).all() and np.isfinite(m.rotations).all() for m in a)
    assert not np.array_equal(a[0].rotations, a[1].rotations)  # samples differ
    star = complete(ms, start, end, path, model, samples=2, seed=4, refine=False, frames=90)
    assert len(star[0]) == 90 and set(np.unique(star[0].actions)) <= {"sit", "lie", "stand", "walk", "squat"}


def test_long_paths_are_chained(trained, motions):
    model = load_checkpoint(trained[0], MotionModel).model
    ms, start, end, path = _case(motions)
    out = complete(ms, start, end, path, model, samples=2, seed=0, frames=2 * MAX_FRAMES + 30)
    assert out[0].meta["pieces"] == 3 and len(out[0]) == 2 * MAX_FRAMES + 30
    assert np.isfinite(out[1].rotations).all() and np.abs(np.diff(out[0].trans, axis=0)).max() < 0.3


def test_postopt_matches_the_anchors(trained, motions):
    model = load_checkpoint(trained[0], MotionModel).model
    ms, start, end, path = _case(motions)
    m = complete(ms, start, end, path, model, samples=1, seed=1, frames=120)[0]
    out = postoptimise(m, ms.sdf, start, end)
    skel = anny_body().skeleton()
    j = joints_of(out, skel)
    anchors = joints_of(replace(out, trans=np.stack([start.trans, end.trans]),
                                rotations=np.stack([start.rotations, end.rotations]), actions=None, contacts=None), skel)
    assert np.linalg.norm(j[[0, -1]] - anchors, axis=-1).max() < 0.02
    assert len(out) >= len(m) and np.isfinite(out.rotations).all()  # a joint too fast is given more frames


def test_raw_output_is_held_to_the_anchors(trained, motions):
    """Without any post-processing, the network's first and last frames are the anchors' poses."""
    model = load_checkpoint(trained[0], MotionModel).model
    ms, start, end, path = _case(motions)
    m = complete(ms, start, end, path, model, samples=2, seed=3)[0]
    skel = anny_body().skeleton()
    j = joints_of(m, skel)
    anchors = joints_of(replace(m, trans=np.stack([start.trans, end.trans]),
                                rotations=np.stack([start.rotations, end.rotations]), actions=None, contacts=None), skel)
    assert np.linalg.norm(j[[0, -1]] - anchors, axis=-1).max() < 0.02


def test_planned_trajectory_runs_from_anchor_to_anchor(motions):
    model = MotionModel(TINY)
    arrays, _ = build_examples(motions, TINY, seed=0)
    data = training_tensors(arrays, model)
    base = model.planned_trajectory(data)
    last = data["mask"].sum(1) - 1
    rows = torch.arange(len(last))
    assert torch.allclose(base[:, 0], data["root"][:, 0], atol=1e-4)
    known = data["end"][:, -1] > 0.5
    assert torch.allclose(base[rows, last][known], data["root"][rows, last][known], atol=1e-4)
    assert torch.isfinite(base).all()


def test_the_root_is_held_by_turning_it_at_an_even_rate():
    """Getting up from lying on a side, the anchor's root is ~170 degrees from an upright output: held
    as a rotation it turns there evenly (added 6D vectors would flip in a token or two)."""
    from core.body.rotations import axis_angle_to_matrix, geodesic_angle

    model = MotionModel(replace(TINY, hold_rotations=True, hold_tokens=10.0))
    upright = axis_angle_to_matrix(torch.zeros(1, 40, 3))
    lying = axis_angle_to_matrix(torch.tensor([[0.0, np.radians(170.0), 0.0]], dtype=torch.float32))
    held = model.hold_orientation(upright, lying, upright[:, -1], torch.ones(1), torch.ones(1, 40, dtype=torch.bool))
    assert geodesic_angle(held[0, 0], lying[0]) < 1e-4 and geodesic_angle(held[0, -1], upright[0, -1]) < 1e-4
    steps = torch.rad2deg(geodesic_angle(held[0, 1:], held[0, :-1]))
    assert steps.sum() == pytest.approx(170.0, abs=0.5)
    assert steps.max() < 1.6 * 170.0 / 10  # smoothstep's peak rate over the hold's ten tokens


def test_upsampling_passes_every_token_and_changes_speed_smoothly():
    """Between 10 Hz tokens the pelvis follows a cubic: through every token, with no jolt in its speed at
    each (straight lines would change the speed all at once, and the pelvis jerk with it)."""
    t = torch.linspace(0, 4, token_count(121))
    tokens = torch.stack([torch.sin(t), torch.cos(2 * t)], 1).double()
    out = upsample(tokens, 121)
    at = np.round(np.linspace(0, 120, len(tokens))).astype(int)
    assert torch.allclose(out[at], tokens, atol=1e-6)
    lo, w = torch.arange(120) // 3, (torch.arange(120) % 3 / 3.0)[:, None].double()
    straight = torch.cat([tokens[lo] * (1 - w) + tokens[(lo + 1).clamp(max=len(tokens) - 1)] * w, tokens[-1:]])
    assert _largest_speed_change(out) < 0.5 * _largest_speed_change(straight)


def _largest_speed_change(x: torch.Tensor) -> torch.Tensor:
    return x.diff(n=2, dim=0).abs().max()


def test_a_body_drifting_as_it_gets_up_is_not_labelled_walking():
    """Exported per-frame actions say "walk" only where the body is up on its feet and moving: a pelvis
    that drifts while the body still lies (or sits) keeps the anchor's action."""
    from scipy.spatial.transform import Rotation

    from core.body.skeleton import standing_root
    from core.data.motion import Motion
    from core.motion.complete import _label

    n = 60
    upright = Rotation.from_matrix(standing_root(torch.tensor(0.0, dtype=torch.float64)).numpy())
    lying = Rotation.from_rotvec([0.0, -np.pi / 2, 0.0]) * upright  # on its back along x
    rot = np.zeros((n, 22, 3))
    rot[:, 0] = np.where(np.arange(n)[:, None] < 30, lying.as_rotvec(), upright.as_rotvec())
    trans = np.column_stack([0.5 * np.arange(n) / 30, np.zeros(n), np.where(np.arange(n) < 30, 0.6, 0.9)])
    labels = _label(Motion(trans, rot, 30), "lie", "stand")
    assert set(labels[:30]) == {"lie"} and set(labels[30:-1]) == {"walk"}
