import numpy as np
import pytest
import trimesh

from core.scene import labels as L
from core.scene.builtin import BUILTINS, builtin_path, resolve_scene
from core.scene.checks import overlapping_objects, room_problems
from core.scene.procedural import ROOM_TYPES, SHOWCASE_SEEDS, TEST_SEEDS, TRAIN_SEEDS, generate_room
from core.scene.queries import SceneQueries


def test_seed_ranges_never_overlap():
    ranges = [set(TRAIN_SEEDS), set(TEST_SEEDS), set(SHOWCASE_SEEDS)]
    assert all(not (a & b) for i, a in enumerate(ranges) for b in ranges[i + 1:])


def test_fifty_test_rooms_are_usable():
    kinds = set()
    for seed in list(TEST_SEEDS)[:50]:
        scene = generate_room(seed)
        kinds.add(scene.name.rsplit("_", 1)[0])
        solid = trimesh.Trimesh(*scene.solid, process=False)
        assert solid.is_watertight and solid.is_volume, scene.name
        assert not overlapping_objects(scene), scene.name
        assert room_problems(scene) == [], scene.name  # doors joined, every seat reachable
        assert len(scene.doors) >= 1 and len(scene.seats()) >= 1
    assert kinds == set(ROOM_TYPES)


def test_generation_is_deterministic():
    a, b = generate_room(123, "studio"), generate_room(123, "studio")
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.labels, b.labels)
    assert not np.array_equal(a.vertices, generate_room(124, "studio").vertices)


@pytest.mark.parametrize("room_type", ROOM_TYPES)
def test_furniture_sizes_are_plausible(room_type):
    scene = generate_room(TEST_SEEDS[7], room_type)
    for o in scene.objects:
        size = o.bounds[1] - o.bounds[0]
        assert 0.3 <= size[2] <= 2.2, o.name
        if o.label in (L.CHAIR, L.SOFA, L.STOOL):
            assert 0.35 <= o.seat_height <= 0.66, o.name
        if o.label == L.BED:
            assert 0.44 <= o.seat_height <= 0.61 and max(size[:2]) >= 1.9
    floor = scene.vertices[scene.labels == L.FLOOR]
    assert np.isclose(floor[:, 2].max(), 0.0, atol=1e-6)


def test_all_furniture_kinds_appear_across_rooms():
    names = {o.name.rsplit("_", 1)[0] for seed in list(TEST_SEEDS)[:30] for o in generate_room(seed).objects}
    assert {"chair", "stool", "sofa", "armchair", "bed", "table", "desk", "cabinet", "shelf"} <= names


@pytest.mark.parametrize("name", list(BUILTINS))
def test_builtin_scenes_ship_and_match_the_generator(name):
    assert builtin_path(name).exists()
    scene = resolve_scene(name)
    fresh = generate_room(BUILTINS[name].seed, BUILTINS[name].room_type)
    assert np.allclose(np.sort(scene.vertices, axis=0), np.sort(fresh.vertices, axis=0), atol=1e-5)
    assert [o.name for o in scene.objects] == [o.name for o in fresh.objects]
    assert scene.solid is not None and room_problems(scene, SceneQueries(scene)) == []


def test_some_builtin_scene_has_five_seats():
    assert max(len(resolve_scene(n).seats()) for n in BUILTINS) >= 5
