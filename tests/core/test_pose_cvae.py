"""Stage 1's pose CVAE and the shared training loop: training, seeds, checkpoints, plausibility."""

import json

import numpy as np
import pytest
import torch

from core.anchors.pose_cvae import (
    ACTIONS,
    DEFAULT_CHECKPOINT,
    PoseCVAE,
    PoseCVAEConfig,
    build_pose_training_set,
    load_pose_cvae,
    pose_joints,
    train_pose_cvae,
)
from core.body.skeleton import INDEX
from core.errors import UserError
from core.metrics.diversity import apd
from core.models.train import TrainConfig, load_checkpoint, save_checkpoint, sha256, train

N = 100  # samples per action for the plausibility and diversity checks


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("quick") / "pose_cvae.pt"
    return out, train_pose_cvae(out, quick=True, seed=0)


@pytest.fixture(scope="module")
def shipped():
    return load_pose_cvae()


@pytest.fixture(scope="module")
def held_out():
    """Procedural poses the shipped model never saw (the test split), N per action."""
    data, _ = build_pose_training_set(seed=0, count=5 * N, split="test")
    return data


@pytest.fixture(scope="module")
def samples(shipped):
    g = torch.Generator().manual_seed(1)
    out = {}
    for a in ACTIONS:
        rot, height = shipped.sample([a] * N, g)
        out[a] = (rot, height, pose_joints(rot, height).numpy())
    return out


# --- the training loop ---------------------------------------------------------------------------


def test_quick_training_lowers_the_loss_and_writes_a_loadable_checkpoint(quick):
    out, result = quick
    first, last = result.history[0], result.history[-1]
    assert result.steps > 0 and result.seconds < 30
    assert last["loss"] < 0.6 * first["loss"]
    assert last["joints_m2"] < first["joints_m2"] and last["rot6d"] < first["rot6d"]
    ckpt = load_checkpoint(out, PoseCVAE)
    assert isinstance(ckpt.model, PoseCVAE) and ckpt.config == PoseCVAEConfig()
    assert ckpt.meta["trained_on"]["count"] == 300 and ckpt.meta["quick"]
    assert ckpt.meta["final_losses"]["loss"] == pytest.approx(last["loss"])
    manifest = json.loads((out.parent / "manifest.json").read_text())
    assert manifest["models"]["pose_cvae.pt"]["sha256"] == sha256(out)


def test_quick_pose_training_is_reproducible_bit_for_bit(quick, tmp_path):
    again = tmp_path / "pose_cvae.pt"
    result = train_pose_cvae(again, quick=True, seed=0)
    assert result.history == quick[1].history
    a, b = load_pose_cvae(quick[0]).state_dict(), load_pose_cvae(again).state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_training_is_reproducible_bit_for_bit():
    def run():
        torch.manual_seed(3)
        model = torch.nn.Linear(4, 1)
        x = torch.randn(50, 4, generator=torch.Generator().manual_seed(0))
        y = x.sum(1, keepdim=True)
        loss = lambda m, b, s: {"loss": ((m(b[0]) + 0.01 * torch.randn(len(b[0]), 1) - b[1]) ** 2).mean()}
        r = train(model, loss, (x, y), TrainConfig(epochs=4, batch_size=8, lr=1e-2, seed=5, log_every=0))
        return r, model

    (r1, m1), (r2, m2) = run(), run()
    assert r1.history == r2.history and r1.steps == 4 * 7
    assert all(torch.equal(a, b) for a, b in zip(m1.state_dict().values(), m2.state_dict().values()))
    assert r1.history[-1]["loss"] < r1.history[0]["loss"]


def test_training_takes_a_loader_and_stops_at_the_time_limit():
    model = torch.nn.Linear(2, 1)
    loader = [torch.randn(4, 2) for _ in range(3)]
    seen = []
    r = train(model, lambda m, b, s: {"loss": m(b).square().mean()}, loader,
              TrainConfig(epochs=50, lr=1e-2, log_every=1, max_minutes=0.0), progress=seen.append)
    assert r.stopped_early and r.steps == 1 and len(r.history) == 1
    assert seen[0]["terms"]["loss"] >= 0 and seen[-1]["end_of_epoch"]


def test_a_long_run_resumes_from_its_last_epoch(tmp_path):
    state = tmp_path / "state.pt"
    x = torch.randn(40, 4, generator=torch.Generator().manual_seed(0))
    data, loss = (x, x.sum(1, keepdim=True)), (lambda m, b, s: {"loss": ((m(b[0]) - b[1]) ** 2).mean()})

    def run(epochs: int, minutes: float | None = None):
        torch.manual_seed(1)
        model = torch.nn.Linear(4, 1)
        cfg = TrainConfig(epochs=epochs, batch_size=8, lr=1e-2, log_every=0, resume=str(state), max_minutes=minutes)
        return train(model, loss, data, cfg), model

    first, _ = run(3)  # a sitting that ends after three of six epochs
    again, model = run(6)
    assert first.steps == 3 * 5 and again.steps == 6 * 5 and len(again.history) == 6
    assert again.history[:3] == first.history and again.history[-1]["loss"] < first.history[-1]["loss"]
    assert again.seconds >= first.seconds
    state.write_bytes(b"torn")
    with pytest.raises(UserError, match="cannot resume"):
        run(6)


# --- sampling -------------------------------------------------------------------------------------


def test_same_generator_same_samples_and_valid_rotations(shipped):
    actions = list(ACTIONS) * 4
    r1, h1 = shipped.sample(actions, torch.Generator().manual_seed(7))
    r2, h2 = shipped.sample(actions, torch.Generator().manual_seed(7))
    r3, _ = shipped.sample(actions, torch.Generator().manual_seed(8))
    assert torch.equal(r1, r2) and torch.equal(h1, h2) and not torch.equal(r1, r3)
    assert r1.shape == (20, 22, 3, 3) and h1.shape == (20,)
    assert torch.isfinite(r1).all() and torch.isfinite(h1).all() and (h1 >= 0).all()
    eye = torch.eye(3).expand_as(r1)
    assert torch.allclose(r1 @ r1.transpose(-1, -2), eye, atol=1e-4)
    assert torch.allclose(torch.linalg.det(r1), torch.ones(20, 22), atol=1e-4)
    # Tensors of indices and names are the same condition.
    r4, _ = shipped.sample(torch.tensor([ACTIONS.index(a) for a in actions]), torch.Generator().manual_seed(7))
    assert torch.equal(r1, r4)


def test_unknown_action_is_a_user_error(shipped):
    with pytest.raises(UserError, match="'dance' is not one of sit, lie"):
        shipped.sample(["sit", "dance"], torch.Generator())


# --- the shipped checkpoint: plausible, diverse poses per action -----------------------------------


def _legs(j):
    hips, knees, ankles = j[:, [1, 2]], j[:, [4, 5]], j[:, [7, 8]]
    thigh, shank = knees - hips, ankles - knees
    cos = (thigh * shank).sum(-1) / np.linalg.norm(thigh, axis=-1) / np.linalg.norm(shank, axis=-1)
    knee_bend = np.degrees(np.arccos(np.clip(cos, -1, 1)))  # 0 = straight
    thigh_elevation = np.degrees(np.arcsin(np.abs(thigh[..., 2]) / np.linalg.norm(thigh, axis=-1)))
    return knee_bend, thigh_elevation


def _head_up(j):
    return j[:, INDEX["head"], 2] - j[:, INDEX["pelvis"], 2]


def _axis_elevation(j):
    axis = j[:, INDEX["head"]] - j[:, INDEX["pelvis"]]
    return np.degrees(np.arcsin(np.abs(axis[:, 2]) / np.linalg.norm(axis, axis=1)))


def test_shipped_checkpoint_is_listed_in_the_manifest_and_small():
    manifest = json.loads((DEFAULT_CHECKPOINT.parent / "manifest.json").read_text())
    entry = manifest["models"][DEFAULT_CHECKPOINT.name]
    assert entry["sha256"] == sha256(DEFAULT_CHECKPOINT), "the manifest describes another file"
    assert entry["command"] == "scenemotion train pose" and entry["trained_on"]["count"] >= 10_000
    assert DEFAULT_CHECKPOINT.stat().st_size < 5e6


def test_sitting_samples_have_flexed_hips_and_knees(samples):
    _, height, j = samples["sit"]
    knee, thigh = _legs(j)
    # Thresholds leave room for the data's own share: a quarter of its sitters stretch their legs out.
    assert np.median(thigh.min(1)) < 30 and (thigh.min(1) < 45).mean() > 0.9  # at least one thigh near horizontal
    assert np.median(np.abs(j[:, [4, 5], 2] - j[:, [1, 2], 2]).min(1)) < 0.12  # knee height close to hip height
    assert (np.abs(j[:, [4, 5], 2] - j[:, [1, 2], 2]).min(1) < 0.2).mean() > 0.6  # the data: 0.72
    assert (knee.max(1) > 40).mean() > 0.55  # the data: 0.70
    assert (_axis_elevation(j) > 60).mean() > 0.95  # the trunk is upright
    assert (j[:, [7, 8], 2].min(1) < -0.25).mean() > 0.95  # feet hang below the seat
    assert 0.03 < np.median(height.numpy()) < 0.2  # pelvis just above the seat


def test_standing_samples_are_upright_with_straight_knees(samples):
    _, height, j = samples["stand"]
    knee, _ = _legs(j)
    assert (_head_up(j) > 0.5).mean() > 0.95
    assert (knee.max(1) < 35).mean() > 0.9
    assert (np.abs(j[:, [7, 8], 2]).max(1) < 0.1).mean() > 0.9  # feet at the floor
    assert 0.75 < np.median(height.numpy()) < 0.95


def test_lying_samples_are_horizontal(samples):
    _, height, j = samples["lie"]
    assert (_axis_elevation(j) < 20).mean() > 0.9
    assert (np.abs(_head_up(j)) < 0.3).mean() > 0.9
    assert np.median(height.numpy()) < 0.45


def test_walking_and_squatting_samples(samples):
    _, h_walk, j_walk = samples["walk"]
    _, h_squat, j_squat = samples["squat"]
    assert (_head_up(j_walk) > 0.5).mean() > 0.95 and np.median(h_walk.numpy()) > 0.7
    knee, _ = _legs(j_squat)
    assert (knee.max(1) > 50).mean() > 0.9 and np.median(h_squat.numpy()) < 0.7
    # A walker's legs are apart along the walking direction (+x) more than a stander's.
    stride = lambda j: np.abs(j[:, 7, 0] - j[:, 8, 0])
    assert np.median(stride(j_walk)) > np.median(stride(samples["stand"][2])) + 0.08


def test_samples_are_diverse_compared_to_the_data(samples, held_out):
    for i, a in enumerate(ACTIONS):
        data = held_out["joints"][held_out["action"] == i][:N].numpy()
        ours, theirs = apd(samples[a][2]), apd(data)
        assert ours > 0
        assert 0.4 * theirs < ours < 1.5 * theirs, f"{a}: APD {ours:.3f} m vs the data's {theirs:.3f} m"
    # Different actions give different poses: the mean pose of sit differs from stand's.
    assert np.linalg.norm(samples["sit"][2].mean(0) - samples["stand"][2].mean(0), axis=-1).mean() > 0.15


# --- broken checkpoints ------------------------------------------------------------------------------


def test_missing_or_corrupt_checkpoint_is_a_user_error(tmp_path, quick):
    with pytest.raises(UserError, match=r"missing; run `scenemotion train pose` to rebuild it\."):
        load_pose_cvae(tmp_path / "nope.pt")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(UserError, match=r"corrupt.*run `scenemotion train pose` to rebuild it\."):
        load_pose_cvae(bad)
    cut = tmp_path / "cut.pt"
    cut.write_bytes(quick[0].read_bytes()[:5000])  # a truncated download
    with pytest.raises(UserError, match="corrupt"):
        load_pose_cvae(cut)
    other = tmp_path / "other.pt"
    save_checkpoint(other, torch.nn.Linear(2, 2), TrainConfig())
    with pytest.raises(UserError, match="holds a Linear"):
        load_pose_cvae(other)
    stale = tmp_path / "stale.pt"
    save_checkpoint(stale, PoseCVAE(PoseCVAEConfig(hidden=64)), PoseCVAEConfig(hidden=128))
    with pytest.raises(UserError, match="does not fit"):
        load_pose_cvae(stale)
