"""Loading user meshes into the world frame (Z up, metres, floor at z = 0) and saving GLB/PLY."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh

from core.errors import UserError
from mesh_helpers import quad
from core.scene import labels as L
from core.scene.io import TO_Z_UP, load_scene, save_glb, save_ply
from core.scene.scene import Door, Scene, SceneObject


# ---- small scenes, built in the world frame (Z up, metres) ---------------------------------------

def box(extents, center) -> trimesh.Trimesh:
    return trimesh.creation.box(extents=extents, transform=trimesh.transformations.translation_matrix(center))


def open_room(width=5.0, depth=4.0, height=2.5, partial_wall=False) -> list[tuple[str, trimesh.Trimesh]]:
    """A scan-like room: floor and four inward-facing walls as open surfaces, a closed box chair, no ceiling."""
    w, d, h = width, depth, height
    east_height = h / 2 if partial_wall else h  # scans often miss part of a wall
    return [
        ("floor", quad((0, 0, 0), (w, 0, 0), (0, d, 0), (0, 0, 1))),
        ("wall_0", quad((0, 0, 0), (w, 0, 0), (0, 0, h), (0, 1, 0))),
        ("wall_1", quad((0, d, 0), (w, 0, 0), (0, 0, h), (0, -1, 0))),
        ("wall_2", quad((0, 0, 0), (0, d, 0), (0, 0, h), (1, 0, 0))),
        ("wall_3", quad((w, 0, 0), (0, d, 0), (0, 0, east_height), (-1, 0, 0))),
        ("chair_01", box((0.5, 0.5, 0.9), (1.0, 1.0, 0.45))),
    ]


def merged(parts) -> trimesh.Trimesh:
    return trimesh.util.concatenate([m for _, m in parts])


def to_y_up(vertices: np.ndarray) -> np.ndarray:
    """Z-up -> Y-up, the inverse of the loader's rotation."""
    return vertices @ TO_Z_UP["y"]


def write_mesh(path: Path, vertices, faces) -> Path:
    trimesh.Trimesh(vertices, faces, process=False).export(path)
    return path


def assert_one_sentence_about(exc: pytest.ExceptionInfo, path: Path) -> None:
    message = str(exc.value)
    assert path.name in message and "\n" not in message and message.endswith(".")


# ---- the frame conventions ------------------------------------------------------------------------

@pytest.mark.parametrize("axis", list(TO_Z_UP))
def test_each_up_rotation_is_proper_and_maps_that_axis_to_plus_z(axis):
    rot = TO_Z_UP[axis]
    up = np.zeros(3)
    up["xyz".index(axis[-1])] = -1.0 if axis.startswith("-") else 1.0
    assert np.isclose(np.linalg.det(rot), 1.0)
    np.testing.assert_allclose(rot @ up, [0, 0, 1])


# ---- GLB / PLY round trips ------------------------------------------------------------------------

def glb_parts():
    return [
        ("floor", box((5, 4, 0.1), (2.5, 2, -0.05))),
        ("wall_3", box((0.1, 4, 2.5), (5.05, 2, 1.25))),
        ("chair_02", box((0.5, 0.5, 0.9), (1, 1, 0.45))),
        ("mystery_thing", box((0.3, 0.3, 0.3), (3, 3, 0.15))),
    ]


def test_glb_round_trip_keeps_positions_labels_objects_and_doors(tmp_path):
    parts = [(n, np.asarray(m.vertices), np.asarray(m.faces)) for n, m in glb_parts()]
    chair = SceneObject("chair_02", L.CHAIR, np.array([[0.75, 0.75, 0], [1.25, 1.25, 0.9]]), yaw=0.5,
                        seat_height=0.45)
    wall = SceneObject("wall_3", L.WALL, np.array([[5, 0, 0], [5.1, 4, 2.5]]))
    door = Door(center=np.array([2.0, 0.0]), normal=np.array([0.0, 1.0]), width=0.9)
    path = tmp_path / "room.glb"
    save_glb(parts, path, objects=[chair, wall], doors=[door], name="test_room")

    assert sorted(p.name for p in tmp_path.iterdir()) == ["room.glb", "room.scene.json"]  # no temp files left
    raw = trimesh.load(path, force="mesh", process=False)
    assert np.isclose(raw.bounds[1, 1], 2.5)  # the file itself is Y-up

    scene = load_scene(path)
    np.testing.assert_allclose(scene.vertices, np.concatenate([v for _, v, _ in parts]), atol=1e-5)
    offsets = np.cumsum([0] + [len(v) for _, v, _ in parts])
    np.testing.assert_array_equal(scene.faces, np.concatenate([f + o for (_, _, f), o in zip(parts, offsets)]))
    counts = [len(v) for _, v, _ in parts]
    assert scene.labels.dtype == np.uint8
    for (name, _, _), lo, n in zip(parts, offsets, counts):
        expected = {"floor": L.FLOOR, "wall_3": L.WALL, "chair_02": L.CHAIR, "mystery_thing": L.MISC}[name]
        assert set(scene.labels[lo:lo + n]) == {expected}, name
    assert scene.name == "test_room"
    assert [o.name for o in scene.objects] == ["chair_02", "wall_3"]
    assert scene.objects[0].seat_height == 0.45 and scene.objects[0].yaw == 0.5 and scene.objects[1].seat_height is None
    np.testing.assert_allclose(scene.objects[0].bounds, chair.bounds)
    np.testing.assert_allclose(scene.doors[0].center, door.center)
    np.testing.assert_allclose(scene.doors[0].normal, door.normal)
    assert scene.doors[0].width == 0.9
    assert scene.vertices.dtype == np.float32 and scene.faces.dtype == np.int32
    assert "glTF" in scene.normalisation.notes[0] and "node names for 3 of 4" in scene.normalisation.notes[-1]
    assert scene.solid is not None  # every part is closed
    assert scene.source == str(path)


def test_glb_node_transforms_are_applied_and_mirrors_keep_normals_outward(tmp_path):
    floor = quad((0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1))
    export = trimesh.Scene()
    # A Y-up file: the floor node is mirrored in x and scaled up, the chair node moved along glTF +X.
    export.add_geometry(trimesh.Trimesh(to_y_up(floor.vertices), floor.faces, process=False),
                        node_name="floor", transform=np.diag([-4.0, 4.0, 4.0, 1.0]))
    chair = box((0.5, 0.5, 0.9), (0, 0, 0.45))
    export.add_geometry(trimesh.Trimesh(to_y_up(chair.vertices), chair.faces, process=False), node_name="chair",
                        transform=trimesh.transformations.translation_matrix((-2.0, 0, 0)))
    path = tmp_path / "nodes.glb"
    export.export(path)

    scene = load_scene(path)
    assert "Labels from node names (2 nodes)." in scene.normalisation.notes
    floor_v = scene.vertices[scene.labels == L.FLOOR]
    np.testing.assert_allclose([floor_v.min(axis=0), floor_v.max(axis=0)], [[-4, 0, 0], [0, 4, 0]], atol=1e-6)
    chair_v = scene.vertices[scene.labels == L.CHAIR]
    np.testing.assert_allclose(chair_v.mean(axis=0), [-2, 0, 0.45], atol=1e-6)


def test_save_glb_overwrites_atomically_and_rejects_duplicate_names(tmp_path):
    path = tmp_path / "room.glb"
    parts = [(n, np.asarray(m.vertices), np.asarray(m.faces)) for n, m in glb_parts()]
    save_glb(parts, path)
    save_glb(parts[:3], path, name="again")
    assert load_scene(path).name == "again" and len(load_scene(path).vertices) == 24
    with pytest.raises(ValueError):
        save_glb([parts[0], parts[0]], tmp_path / "dup.glb")
    assert not (tmp_path / "dup.glb").exists()


def test_save_ply_round_trip_keeps_labels_and_objects(tmp_path):
    mesh = merged(open_room())
    labels = np.random.default_rng(0).integers(0, 41, len(mesh.vertices)).astype(np.uint8)
    obj = SceneObject("chair_01", L.CHAIR, np.array([[0.75, 0.75, 0], [1.25, 1.25, 0.9]]), seat_height=0.45)
    scene = Scene("saved", np.asarray(mesh.vertices, np.float32), np.asarray(mesh.faces, np.int32), labels,
                  objects=(obj,))
    path = tmp_path / "saved.ply"
    save_ply(scene, path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["saved.labels.npy", "saved.ply", "saved.scene.json"]

    back = load_scene(path)
    np.testing.assert_allclose(back.vertices, scene.vertices, atol=1e-6)
    np.testing.assert_array_equal(back.faces, scene.faces)
    np.testing.assert_array_equal(back.labels, labels)
    assert back.objects[0].name == "chair_01" and back.name == "saved"
    assert back.solid is None  # an open surface has no watertight union
    assert back.normalisation.up_axis == "z" and back.normalisation.unit_scale == 1.0


# ---- up axis, units and floor detection -----------------------------------------------------------

@pytest.mark.parametrize("unit, scale, word", [("mm", 1000.0, "millimetres"), ("cm", 100.0, "centimetres")])
def test_y_up_open_room_in_small_units_loads_as_z_up_metres(tmp_path, unit, scale, word):
    width = 4.0 if unit == "mm" else 3.0
    mesh = merged(open_room(width=width, depth=3.5))
    path = write_mesh(tmp_path / f"room_{unit}.ply", to_y_up(mesh.vertices) * scale, mesh.faces)

    scene = load_scene(path)
    np.testing.assert_allclose(scene.vertices, mesh.vertices, atol=1e-4)
    np.testing.assert_allclose(scene.bounds, [[0, 0, 0], [width, 3.5, 2.5]], atol=1e-4)
    norm = scene.normalisation
    assert norm.up_axis == "y" and norm.unit_scale == pytest.approx(1 / scale)
    assert "Detected Y-up" in norm.notes[0] and "rotated to Z-up" in norm.notes[0]
    assert f"Detected {word}" in norm.notes[1] and f"scaled by {1 / scale:g}" in norm.notes[1]
    assert "already at z=0" in norm.notes[2]
    floor = np.isclose(scene.vertices[:, 2], 0) & (scene.labels == L.FLOOR)
    assert floor.sum() >= 4  # the floor quad's corners, labelled from geometry
    assert set(scene.labels) == {L.FLOOR, L.MISC}


def test_prox_style_y_up_scan_with_the_floor_below_zero(tmp_path):
    rng = np.random.default_rng(1)
    # A fine grid with measurement noise stands in for a scanned floor.
    grid = trimesh.Trimesh(*trimesh.remesh.subdivide_to_size(
        np.array([[0, 0, 0], [6, 0, 0], [6, 5, 0], [0, 5, 0]], float), np.array([[0, 1, 2], [0, 2, 3]]), 0.25))
    grid.vertices[:, 2] += rng.normal(0, 0.003, len(grid.vertices))
    sofa_top = quad((3, 3.8, 0.45), (2, 0, 0), (0, 0.9, 0), (0, 0, 1))  # scans see seat tops, not undersides
    sofa_front = quad((3, 3.8, 0), (2, 0, 0), (0, 0, 0.45), (0, -1, 0))
    walls = [m for n, m in open_room(6, 5, 2.6, partial_wall=True) if n.startswith("wall")]
    mesh = trimesh.util.concatenate([grid, sofa_top, sofa_front, *walls])
    # PROX scans sit in the camera frame: Y up, the floor 1.3 m below the origin, shifted sideways.
    scan = to_y_up(mesh.vertices) + [-2.0, -1.3, 0.7]
    path = write_mesh(tmp_path / "N3OpenArea.ply", scan, mesh.faces)

    scene = load_scene(path)
    norm = scene.normalisation
    assert norm.up_axis == "y" and norm.unit_scale == 1.0
    assert norm.floor_offset == pytest.approx(-1.3, abs=0.003)
    assert "Moved the floor from z=-1.30 m to z=0." in norm.notes
    n_floor = len(grid.vertices)
    assert np.abs(scene.vertices[:n_floor, 2]).max() < 0.015
    assert (scene.labels[:n_floor] == L.FLOOR).mean() > 0.99
    assert (scene.labels[n_floor:n_floor + 4] == L.MISC).all()  # the seat top is well above the floor
    np.testing.assert_allclose(scene.bounds[1, 2], 2.6, atol=0.01)
    assert scene.name == "N3OpenArea"


def test_closed_solids_fall_back_to_the_thin_axis_or_the_format_convention(tmp_path):
    slab_room = [box((5, 4, 0.1), (2.5, 2, -0.05)), box((0.5, 0.5, 0.9), (1, 1, 0.45))]
    mesh = trimesh.util.concatenate(slab_room)  # closed parts: facing areas cancel; 1 m tall, 5 m wide
    scene = load_scene(write_mesh(tmp_path / "flat.stl", to_y_up(mesh.vertices), mesh.faces))
    assert scene.normalisation.up_axis == "y" and "thinnest along Y" in scene.normalisation.notes[0]
    np.testing.assert_allclose(scene.bounds, mesh.bounds, atol=1e-5)  # the slab's top is the floor

    tall = trimesh.util.concatenate([box((4, 4, 0.1), (2, 2, -0.05)), box((0.3, 0.3, 3.0), (2, 2, 1.5))])
    scene = load_scene(write_mesh(tmp_path / "cube_ish.ply", tall.vertices, tall.faces))
    assert scene.normalisation.up_axis == "z" and "PLY convention" in scene.normalisation.notes[0]


def test_obj_object_names_give_labels(tmp_path):
    export = trimesh.Scene()
    for name, mesh in [("Floor", box((5, 4, 0.1), (2.5, 2, -0.05))), ("Chair.001", box((0.5, 0.5, 0.9), (1, 1, 0.45))),
                       ("coffee-table", box((1, 0.6, 0.4), (3, 2, 0.2)))]:
        y_up = trimesh.Trimesh(to_y_up(mesh.vertices), mesh.faces, process=False)
        export.add_geometry(y_up, node_name=name, geom_name=name)
    path = tmp_path / "blender.obj"
    export.export(path)

    scene = load_scene(path)
    assert scene.normalisation.up_axis == "y"
    assert set(scene.labels) == {L.FLOOR, L.CHAIR, L.TABLE}
    chair = scene.labels == L.CHAIR
    np.testing.assert_allclose(scene.vertices[chair].max(axis=0), [1.25, 1.25, 0.9], atol=1e-5)


def test_up_and_units_overrides(tmp_path):
    hall = merged(open_room(width=60, depth=40, height=8))  # 60 m looks like centimetres to the detector
    path = write_mesh(tmp_path / "hall.ply", hall.vertices, hall.faces)
    scene = load_scene(path, units="m")
    assert scene.normalisation.unit_scale == 1.0 and "Units given as metres" in scene.normalisation.notes[1]
    np.testing.assert_allclose(scene.bounds[1], [60, 40, 8], atol=1e-4)

    closed = trimesh.util.concatenate([box((4, 4, 0.1), (2, 2, -0.05)), box((0.3, 0.3, 3.0), (2, 2, 1.5))])
    # Closed parts in a cube-ish box: nothing tells Y-up apart from the PLY default, Z-up.
    path = write_mesh(tmp_path / "y_up.ply", to_y_up(closed.vertices) * 100, closed.faces)
    scene = load_scene(path, up="y", units="cm")
    assert scene.normalisation.up_axis == "y" and "Up axis given as Y" in scene.normalisation.notes[0]
    assert "Units given as centimetres; scaled by 0.01." in scene.normalisation.notes
    np.testing.assert_allclose(scene.bounds, [[0, 0, -0.1], [4, 4, 3]], atol=1e-4)
    scene = load_scene(write_mesh(tmp_path / "down.ply", closed.vertices * [1, -1, -1], closed.faces), up="-z")
    np.testing.assert_allclose(scene.bounds, [[0, 0, -0.1], [4, 4, 3]], atol=1e-4)

    with pytest.raises(UserError, match="up='w'"):
        load_scene(path, up="w")
    with pytest.raises(UserError, match="units='inch'"):
        load_scene(path, units="inch")


# ---- label files ----------------------------------------------------------------------------------

@pytest.mark.parametrize("suffix", [".labels.npy", ".labels.txt"])
def test_labels_from_a_per_vertex_file(tmp_path, suffix):
    mesh = merged(open_room())
    path = write_mesh(tmp_path / "scan.ply", mesh.vertices, mesh.faces)
    labels = np.random.default_rng(2).integers(0, 41, len(mesh.vertices))
    label_path = tmp_path / f"scan{suffix}"
    np.save(label_path, labels) if suffix.endswith("npy") else np.savetxt(label_path, labels, fmt="%d")

    scene = load_scene(path)
    np.testing.assert_array_equal(scene.labels, labels)
    assert scene.normalisation.notes[-1] == f"Labels from scan{suffix} beside the mesh."


def test_obj_label_file_counts_vertices_in_file_order(tmp_path):
    path = tmp_path / "scan.obj"
    path.write_text("v 0 0 0\nv 9 0 0\nv 9 9 0\nv 0 9 0\nv 4 4 2\no chair\nf 5 1 2\no floor\nf 1 2 3\nf 1 3 4\n")
    np.save(tmp_path / "scan.labels.npy", np.array([2, 2, 2, 2, 3]))
    scene = load_scene(path, up="z")
    np.testing.assert_allclose(scene.vertices[4], [4, 4, 2])
    np.testing.assert_array_equal(scene.labels, [2, 2, 2, 2, 3])


def test_wrong_label_files_are_user_errors(tmp_path):
    mesh = merged(open_room())
    path = write_mesh(tmp_path / "scan.ply", mesh.vertices, mesh.faces)
    label_path = tmp_path / "scan.labels.npy"
    for bad, what in [(np.zeros(len(mesh.vertices) - 1, int), "labels but the mesh has"),
                      (np.full(len(mesh.vertices), 99), "outside"),
                      (np.zeros(len(mesh.vertices)), "float64")]:
        np.save(label_path, bad)
        with pytest.raises(UserError, match=what) as exc:
            load_scene(path)
        assert_one_sentence_about(exc, label_path)


# ---- bad input ------------------------------------------------------------------------------------

def test_missing_and_unsupported_files(tmp_path):
    with pytest.raises(UserError, match="does not exist") as exc:
        load_scene(tmp_path / "nowhere.ply")
    assert_one_sentence_about(exc, tmp_path / "nowhere.ply")
    fbx = tmp_path / "room.fbx"
    fbx.write_bytes(b"x")
    with pytest.raises(UserError, match="unsupported format") as exc:
        load_scene(fbx)
    assert_one_sentence_about(exc, fbx)


@pytest.mark.parametrize("name, content", [
    ("empty.ply", b""),
    ("notes.ply", b"hello, this is a shopping list\nmilk\n"),
    ("notes.obj", b"hello, this is a shopping list\nmilk\n"),
    ("notes.stl", b"hello, this is a shopping list\nmilk\n"),
    ("notes.glb", b"hello, this is a shopping list\nmilk\n"),
    ("points.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\n"),
])
def test_unreadable_or_empty_files(tmp_path, name, content):
    path = tmp_path / name
    path.write_bytes(content)
    with pytest.raises(UserError) as exc:
        load_scene(path)
    assert_one_sentence_about(exc, path)


def test_nan_vertices(tmp_path):
    mesh = merged(open_room())
    vertices = mesh.vertices.copy()
    vertices[3] = np.nan
    path = tmp_path / "nan.ply"
    header = f"ply\nformat ascii 1.0\nelement vertex {len(vertices)}\nproperty float x\nproperty float y\n" \
             f"property float z\nelement face {len(mesh.faces)}\nproperty list uchar int vertex_indices\nend_header\n"
    rows = [" ".join(map(str, v)) for v in vertices] + ["3 " + " ".join(map(str, f)) for f in mesh.faces]
    path.write_text(header + "\n".join(rows) + "\n")
    with pytest.raises(UserError, match="NaN") as exc:
        load_scene(path)
    assert_one_sentence_about(exc, path)


def test_scenes_without_a_floor(tmp_path):
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    path = write_mesh(tmp_path / "sphere.ply", sphere.vertices, sphere.faces)
    with pytest.raises(UserError, match="has no floor") as exc:
        load_scene(path)
    assert_one_sentence_about(exc, path)

    # A lone wall, Y-up by the glTF convention, so no detector can lay it flat.
    wall = quad((0, 0, 0), (4, 0, 0), (0, 0, 2.5), (0, 1, 0))
    path = tmp_path / "wall.glb"
    save_glb([("wall", wall.vertices, wall.faces)], path)
    with pytest.raises(UserError, match="has no floor") as exc:
        load_scene(path)
    assert_one_sentence_about(exc, path)

    chair = box((0.5, 0.5, 0.9), (0, 0, 0.45))  # its seat top is at the top, not near the bottom
    path = write_mesh(tmp_path / "chair.ply", chair.vertices, chair.faces)
    with pytest.raises(UserError, match="has no floor"):
        load_scene(path, up="z")


def test_malformed_scene_sidecar(tmp_path):
    mesh = merged(open_room())
    path = write_mesh(tmp_path / "scan.ply", mesh.vertices, mesh.faces)
    sidecar = tmp_path / "scan.scene.json"
    sidecar.write_text('{"objects": [{"name": "chair"}]}')
    with pytest.raises(UserError, match="malformed") as exc:
        load_scene(path)
    assert_one_sentence_about(exc, sidecar)


def test_closed_solid_room_saved_y_up_in_mm_loads_z_up_metres(tmp_path):
    # A room built of closed parts (boxes) has no net upward-facing area: the loader must find the up
    # axis from the parts that rest on the floor.
    from core.scene.procedural import generate_room

    room = generate_room(100_011, "bedroom")
    to_y_up = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])  # a proper rotation: Z-up -> Y-up
    v = room.vertices @ to_y_up.T * 1000.0 + np.array([0.0, 120.0, 0.0])  # millimetres, floor at 12 cm
    path = tmp_path / "room_yup_mm.ply"
    trimesh.Trimesh(v, room.faces, process=False).export(path)
    scene = load_scene(path)
    notes = " ".join(scene.normalisation.notes)
    assert "Y-up" in notes and "millimetres" in notes and "0.12" in notes
    assert np.allclose(np.ptp(scene.vertices, axis=0), np.ptp(room.vertices, axis=0), atol=1e-3)
    assert abs(scene.vertices[:, 2].min() - room.vertices[:, 2].min()) < 1e-3  # the floor slab top is at z=0
