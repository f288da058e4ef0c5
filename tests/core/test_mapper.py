"""Stage 2's Neural Mapper and the noise baselines: training, seeds, map shapes, the shipped
checkpoint, and that restricting the latent changes the character of the planned paths."""

import json

import numpy as np
import pytest
import torch

from core.data.paths import dataset_routes
from core.errors import UserError
from core.models.train import sha256
from core.paths import CACHE
from core.planning.mapper import (
    CHECKPOINT_NAME,
    DEFAULT_CHECKPOINT,
    REGION,
    MapperScene,
    NeuralMapper,
    build_training_set,
    cached_path_dataset,
    load_mapper,
    room_of,
    sample_maps,
    spine_frame,
    train_mapper,
)
from core.planning.noise import random_noise, shared_noise
from core.planning.planner import PlanningScene, plan_paths
from core.scene.procedural import TEST_SEEDS, generate_room


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("quick") / CHECKPOINT_NAME
    cache = tmp_path_factory.mktemp("cache")
    return out, cache, train_mapper(out, quick=True, seed=0, cache_dir=cache)


@pytest.fixture(scope="module")
def shipped():
    return load_mapper()


@pytest.fixture(scope="module")
def held_out():
    """The first test room's held-out pairs: (planning scene, mapper scene, dataset arrays)."""
    arrays, _ = cached_path_dataset(0, 1, "test", CACHE)
    ps = PlanningScene.build(generate_room(int(arrays["room_seed"][0])))
    assert int(arrays["room_seed"][0]) in TEST_SEEDS
    return ps, MapperScene.build(ps.walkable, ps.grid), arrays


def test_quick_training_lowers_the_loss_and_writes_a_loadable_checkpoint(quick):
    out, _, result = quick
    assert result.seconds < 60 and result.steps > 0
    assert result.history[-1]["loss"] < result.history[0]["loss"]
    model = load_mapper(out)
    assert isinstance(model, NeuralMapper) and not model.training
    entry = json.loads((out.parent / "manifest.json").read_text())["models"][CHECKPOINT_NAME]
    assert entry["sha256"] == sha256(out) and entry["command"] == "scenemotion train mapper --quick"
    assert entry["trained_on"]["split"] == "train"


def test_quick_training_is_reproducible_bit_for_bit(quick, tmp_path):
    out, cache, _ = quick
    again = tmp_path / CHECKPOINT_NAME
    train_mapper(again, quick=True, seed=0, cache_dir=cache)
    a, b = load_mapper(out).state_dict(), load_mapper(again).state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_training_set_shapes_and_targets():
    arrays, _ = cached_path_dataset(0, 2, "train")
    data = build_training_set(arrays, 0.15, np.random.default_rng(0))
    n = len(data["route"])
    assert n == len(arrays["route_pair"])
    assert data["context"].shape[:2] == data["target"].shape[:2] == data["mask"].shape[:2] == data["xy"].shape[:2]
    assert data["target"].shape[-1] == 8 and data["side"].shape == (n,)
    t = data["target"].float()
    assert 0.0 <= t.min() and t.max() <= 1.0
    near, far = t[:, :32], t[:, 32:]  # cells close to the route are far more feasible than the rest
    assert near.mean() > 2 * far.mean()


def test_maps_have_the_planner_shape_and_one_pass_equals_one_by_one(shipped, held_out):
    ps, ms, arrays = held_out
    s, g = arrays["start_ij"][0], arrays["goal_ij"][0]
    maps = sample_maps(shipped, ms, s, g, 6, torch.Generator().manual_seed(3))
    assert maps.shape == (6, *ps.grid.shape, 8) and maps.dtype == np.float32
    assert maps.min() >= 0.0 and maps.max() <= 1.0
    assert not maps[:, ~ps.walkable].any()  # nothing off the floor
    ctx = ms.context(s, g)
    assert not maps[:, ctx.excess > REGION].any()
    again = sample_maps(shipped, ms, s, g, 6, torch.Generator().manual_seed(3))
    assert np.array_equal(maps, again)
    z = shipped.sample_latents(6, torch.Generator().manual_seed(3))
    single = np.stack([shipped.maps(ctx, ps.walkable, z[k:k + 1])[0] for k in range(6)])
    # float32 sums in another order; a steep logit turns that into up to ~0.02 at a handful of cells
    gap = np.abs(single - maps)
    assert (gap <= 1e-3).mean() > 0.999 and gap.max() < 0.05, (gap.max(), (gap > 1e-3).sum())
    assert np.abs(maps[0] - maps[1]).max() > 0.1  # different latents, different maps


def test_noise_baselines_have_the_mapper_type_and_reproduce():
    shape = (20, 30)
    r = random_noise(shape, 4, np.random.default_rng(1))
    s = shared_noise(shape, 4, np.random.default_rng(1))
    for m in (r, s):
        assert m.shape == (4, *shape, 8) and m.dtype == np.float32 and 0 <= m.min() and m.max() <= 1
    assert np.array_equal(r, random_noise(shape, 4, np.random.default_rng(1)))
    assert np.array_equal(s, shared_noise(shape, 4, np.random.default_rng(1)))
    assert np.ptp(s, axis=(1, 2)).max() == 0  # one vector for every cell
    assert r[:, 0, 0].std() > 0.1 and np.abs(r[:, 0, 0] - r[:, 5, 7]).max() > 0.1  # independent cells


def test_mapper_paths_are_diverse_and_collision_free(shipped, held_out):
    ps, ms, arrays = held_out
    from core.data.paths import CYLINDER_TOLERANCE, cylinder_clearance, floorless_queries, route_separation

    floorless = floorless_queries(ps.scene)
    for pair in range(len(arrays["pair_room"])):
        s, g = arrays["start_ij"][pair], arrays["goal_ij"][pair]
        maps = sample_maps(shipped, ms, s, g, 8, torch.Generator().manual_seed(pair))
        paths = plan_paths(ps, ps.grid.center_of(s), ps.grid.center_of(g), list(maps), shipped.config.weight)
        gaps = [route_separation(a.points, b.points) for i, a in enumerate(paths) for b in paths[i + 1:]]
        assert max(gaps) > 0.1  # not one path eight times
        for p in paths:
            assert cylinder_clearance(ps.queries, floorless, p.points, ps.body).min() >= \
                ps.body.radius - CYLINDER_TOLERANCE
        humans = dataset_routes(arrays, pair)
        near = [min(route_separation(p.points, h) for h in humans) for p in paths]
        assert np.median(near) < 0.35  # they go the ways people go


def test_restricting_the_latent_changes_which_side_paths_keep(shipped, held_out):
    ps, ms, arrays = held_out
    offsets = {+1: [], -1: []}
    for pair in range(len(arrays["pair_room"])):
        s, g = arrays["start_ij"][pair], arrays["goal_ij"][pair]
        ctx = ms.context(s, g)
        for side in offsets:
            maps = sample_maps(shipped, ms, s, g, 12, torch.Generator().manual_seed(7), side=side)
            for p in plan_paths(ps, ps.grid.center_of(s), ps.grid.center_of(g), list(maps), shipped.config.weight):
                offsets[side].append(spine_frame(ctx.spine, ctx.normals, p.points)[:, 1].mean())
    assert np.mean(offsets[+1]) > np.mean(offsets[-1]) + 0.05  # metres: left half-space keeps left


def test_shipped_checkpoint_is_listed_in_the_manifest_and_small():
    entry = json.loads((DEFAULT_CHECKPOINT.parent / "manifest.json").read_text())["models"][CHECKPOINT_NAME]
    assert entry["sha256"] == sha256(DEFAULT_CHECKPOINT) and entry["command"] == "scenemotion train mapper"
    assert DEFAULT_CHECKPOINT.stat().st_size < 5e6 and entry["trained_on"]["split"] == "train"


def test_missing_or_corrupt_checkpoint_is_a_user_error(tmp_path):
    with pytest.raises(UserError, match="scenemotion train mapper"):
        load_mapper(tmp_path / "nope.pt")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(UserError, match="scenemotion train mapper"):
        load_mapper(bad)


def test_room_of_matches_the_planner_grid(held_out):
    ps, _, arrays = held_out
    grid, mask = room_of(arrays, 0)
    assert grid.shape == ps.grid.shape and np.array_equal(mask, ps.walkable)
