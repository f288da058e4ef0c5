"""Headless rendering tests that look at the pictures (EGL offscreen; they fail, never skip, without it)."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from app.render.camera import Camera
from app.render.gl import _with_defines, create_offscreen_context, load_program
from app.render.legend import draw_caption, draw_colorbar, draw_legend
from app.render.offscreen import render
from app.render.palette import PALETTE, semantic_colors
from app.render.renderables import GridOverlay, LineRenderable, MeshRenderable, ribbon, vertex_normals
from core.paths import SHADERS
from core.scene import labels as L

W, H = 320, 240
WHITE = (255, 255, 255)
RED, GREEN, BLUE, YELLOW = (220, 30, 30), (30, 200, 60), (40, 60, 230), (240, 220, 20)


def box(lo, hi) -> tuple[np.ndarray, np.ndarray]:
    """8 shared corners, 12 triangles (flat shading needs no duplicated vertices)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    v = np.array([[x, y, z] for z in (lo[2], hi[2]) for y in (lo[1], hi[1]) for x in (lo[0], hi[0])])
    f = np.array([[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4],
                  [2, 6, 3], [3, 6, 7], [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5]])
    return v, f


@pytest.fixture(scope="module")
def ctx():
    context = create_offscreen_context()
    yield context
    context.release()


def save(tmp_path, name: str, image: np.ndarray) -> None:
    Image.fromarray(image).save(tmp_path / f"{name}.png")


def pixel(image: np.ndarray, camera: Camera, point) -> np.ndarray:
    col, row = camera.project(np.asarray(point, float), image.shape[1], image.shape[0])[0]
    return image[int(row), int(col)].astype(int)


def close(rgb, expected, tol: int = 12) -> bool:
    return bool(np.abs(np.asarray(rgb, int) - np.asarray(expected, int)).max() <= tol)


def test_box_scene_three_quarter(ctx, tmp_path):
    floor_v, floor_f = box((-2, -2, -0.05), (2, 2, 0))
    red_v, red_f = box((-0.6, -0.6, 0), (0.6, 0.6, 1.2))
    floor = MeshRenderable(ctx, floor_v, floor_f, semantic_colors(np.full(8, L.FLOOR)), flat=True)
    red = MeshRenderable(ctx, red_v, red_f, np.tile([0.85, 0.1, 0.1], (8, 1)), flat=True)
    cam = Camera.framing(np.array([[-2, -2, -0.05], [2, 2, 1.2]]), "three_quarter", aspect=W / H)
    image = render([floor, red], cam, W, H)
    save(tmp_path, "box_three_quarter", image)

    assert image.shape == (H, W, 3) and image.dtype == np.uint8
    assert tuple(image[0, 0]) == WHITE and tuple(image[-1, -1]) == WHITE
    centre = image[H // 2 - 12:H // 2 + 12, W // 2 - 12:W // 2 + 12].reshape(-1, 3).astype(int)
    reddish = (centre[:, 0] > 1.6 * centre[:, 1]) & (centre[:, 0] > 1.6 * centre[:, 2])
    assert reddish.mean() > 0.9
    # Shading: the top face (lit by the sky) is brighter than a side, and nothing is murky.
    top, side = pixel(image, cam, (0, 0, 1.2)), pixel(image, cam, (-0.6, 0, 0.6))
    assert top.sum() > side.sum() and top[0] > 170
    # The whole floor slab is inside the frame.
    corners = cam.project(floor_v, W, H)
    assert (corners >= 0).all() and (corners[:, 0] < W).all() and (corners[:, 1] < H).all()
    for r in (floor, red):
        r.release()


def test_smooth_mesh_update_changes_colour_in_place(ctx, tmp_path):
    v, f = box((-0.5, -0.5, 0), (0.5, 0.5, 1))
    mesh = MeshRenderable(ctx, v, f, np.tile([0.1, 0.2, 0.9], (8, 1)))
    cam = Camera.framing(np.array([[-1, -1, 0], [1, 1, 1]]), "front", aspect=W / H)
    before = render([mesh], cam, W, H)
    mesh.update(vertices=v + [0.0, 0.0, 0.0], colors=np.tile([0.1, 0.9, 0.2], (8, 1)))
    after = render([mesh], cam, W, H)
    save(tmp_path, "smooth_before", before)
    save(tmp_path, "smooth_after", after)
    b, a = pixel(before, cam, (0, -0.5, 0.5)), pixel(after, cam, (0, -0.5, 0.5))
    assert b[2] > b[1] and a[1] > a[2]
    with pytest.raises(ValueError):
        mesh.update(vertices=v[:4])
    mesh.release()


def test_vertex_normals_are_area_weighted_unit_vectors():
    v, f = box((0, 0, 0), (1, 1, 1))
    n = vertex_normals(v, f)
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-5)
    assert (np.sign(n) == np.sign(v - 0.5)).all()  # each corner points out of the cube
    plane = vertex_normals(np.array([[0, 0, 0], [2, 0, 0], [0, 1, 0], [2, 1, 0]]), np.array([[0, 1, 2], [1, 3, 2]]))
    assert np.allclose(plane, [0, 0, 1])


def test_top_view_grid_overlay_quadrants(ctx, tmp_path):
    # Row i is y, column j is x: row 0 (low y) = red, green; row 1 (high y) = blue, yellow.
    rgba = np.array([[RED + (255,), GREEN + (255,)], [BLUE + (255,), YELLOW + (255,)]], np.uint8)
    grid = GridOverlay(ctx, (0.0, 0.0), 1.0, rgba, z=0.0)
    cam = Camera.framing(np.array([[0, 0, 0], [2, 2, 0]]), "top", aspect=W / H)
    image = render([grid], cam, W, H)
    save(tmp_path, "grid_top", image)

    assert cam.ortho
    quadrant = {"top_left": image[H // 4, W // 2 - 40], "top_right": image[H // 4, W // 2 + 40],
                "bottom_left": image[3 * H // 4, W // 2 - 40], "bottom_right": image[3 * H // 4, W // 2 + 40]}
    assert close(quadrant["top_left"], BLUE) and close(quadrant["top_right"], YELLOW)
    assert close(quadrant["bottom_left"], RED) and close(quadrant["bottom_right"], GREEN)
    assert tuple(image[H // 2, 3]) == WHITE  # beside the 2 x 2 m square in a 4:3 frame

    grid.update(rgba[::-1].copy())
    flipped = render([grid], cam, W, H)
    assert close(flipped[H // 4, W // 2 - 40], RED)
    grid.release()


def test_overlay_is_blended_and_keeps_bodies_visible(ctx, tmp_path):
    floor_v, floor_f = box((-1, -1, -0.05), (1, 1, 0))
    body_v, body_f = box((-0.2, -0.2, 0), (0.2, 0.2, 1.5))
    floor = MeshRenderable(ctx, floor_v, floor_f, np.tile([1.0, 1.0, 1.0], (8, 1)), flat=True)
    body = MeshRenderable(ctx, body_v, body_f, np.tile([0.1, 0.1, 0.9], (8, 1)), flat=True)
    rgba = np.zeros((20, 20, 4), np.uint8)
    rgba[..., 0], rgba[..., 3] = 255, 128
    heat = GridOverlay(ctx, (-1.0, -1.0), 0.1, rgba, border_px=1.0)
    cam = Camera.framing(np.array([[-1, -1, 0], [1, 1, 1.5]]), "top", aspect=W / H)
    image = render([heat, body, floor], cam, W, H)  # any order: the renderer sorts
    save(tmp_path, "overlay_blend", image)
    on_floor = pixel(image, cam, (0.55, 0.55, 0))
    assert on_floor[0] > 200 and 60 < on_floor[1] < 200  # half red over a light floor
    assert close(pixel(image, cam, (0, 0, 1.5)), pixel(render([body], cam, W, H), cam, (0, 0, 1.5)), 4)
    for r in (floor, body, heat):
        r.release()


def test_cut_discards_fragments_above_cut_height(ctx, tmp_path):
    v, f = box((-0.5, -0.5, 0), (0.5, 0.5, 3))
    cut_wall = MeshRenderable(ctx, v, f, np.tile([0.2, 0.6, 0.2], (8, 1)), flat=True, cut=np.ones(8, bool))
    solid = MeshRenderable(ctx, v, f, np.tile([0.2, 0.6, 0.2], (8, 1)), flat=True)
    cam = Camera.framing(np.array([[-0.5, -0.5, 0], [0.5, 0.5, 3]]), "side", aspect=W / H)
    cut_image = render([cut_wall], cam, W, H, cut_height=1.0)
    solid_image = render([solid], cam, W, H, cut_height=1.0)
    uncut_image = render([cut_wall], cam, W, H)
    save(tmp_path, "cut_side", cut_image)

    high, low = (0.5, 0, 2.0), (0.5, 0, 0.5)
    assert tuple(pixel(cut_image, cam, high)) == WHITE
    assert pixel(cut_image, cam, low)[1] > 120
    assert pixel(solid_image, cam, high)[1] > 120  # cut=None never cuts
    assert pixel(uncut_image, cam, high)[1] > 120  # the default cut height is infinite
    for r in (cut_wall, solid):
        r.release()


def test_cut_walls_seen_from_above_show_a_section_band(ctx, tmp_path):
    floor_v, floor_f = box((0, 0, -0.05), (2, 2, 0))
    wall_v, wall_f = box((0, 0.9, 0), (2, 1.1, 2.5))  # its bottom face lies in the floor's top plane
    v, f = np.concatenate([floor_v, wall_v]), np.concatenate([floor_f, wall_f + 8])
    labels = np.repeat([L.FLOOR, L.WALL], 8)
    room = MeshRenderable(ctx, v, f, semantic_colors(labels), flat=True, cut=labels == L.WALL)
    cam = Camera.framing(np.array([[0, 0, 0], [2, 2, 2.5]]), "top", aspect=W / H)
    image = render([room], cam, W, H, cut_height=1.2)
    save(tmp_path, "cut_top", image)
    band, floor = pixel(image, cam, (1, 1, 0)), pixel(image, cam, (1, 0.5, 0))
    assert close(band, PALETTE[L.WALL] * 0.62 * 255, 4)  # the section colour, not the floor
    assert floor[0] > 200 and floor[0] > floor[2] + 15  # the warm floor beside it
    room.release()


def test_translucent_mesh_blends_with_background(ctx, tmp_path):
    v, f = box((-0.5, -0.5, 0), (0.5, 0.5, 1))
    ghost = MeshRenderable(ctx, v, f, np.tile([0.0, 0.0, 1.0, 0.4], (8, 1)), flat=True)
    assert ghost.draw_order == 2
    cam = Camera.framing(np.array([[-0.5, -0.5, 0], [0.5, 0.5, 1]]), "front", aspect=W / H)
    image = render([ghost], cam, W, H)
    save(tmp_path, "ghost", image)
    r, g, b = pixel(image, cam, (0, -0.5, 0.5))
    assert 100 < r < 240 and b > r + 10  # white shows through a blue that is only partly opaque
    ghost.release()


def test_line_ribbon_on_floor(ctx, tmp_path):
    pts = np.array([[0.2, 1.0, 0.02], [1.0, 1.0, 0.02], [1.8, 1.6, 0.02]])
    line = LineRenderable(ctx, pts, np.array([0.9, 0.1, 0.5]), width=0.08)
    cam = Camera.framing(np.array([[0, 0, 0], [2, 2, 0]]), "top", aspect=W / H)
    image = render([line], cam, W, H)
    save(tmp_path, "line_top", image)
    assert close(pixel(image, cam, (0.6, 1.0, 0.02)), (230, 26, 128), 6)
    assert tuple(pixel(image, cam, (0.6, 1.3, 0.02))) == WHITE
    strip = ribbon(pts, 0.08)
    assert strip.shape == (6, 3)
    assert np.allclose(np.linalg.norm(strip[0] - strip[1]), 0.08)


def test_ribbon_survives_vertical_and_repeated_points():
    pts = np.array([[0, 0, 0], [0, 0, 1], [1, 0, 1], [1, 0, 1], [1, 1, 1]], float)
    strip = ribbon(pts, 0.1)
    assert np.isfinite(strip).all()
    assert np.allclose(np.linalg.norm(strip[0::2] - strip[1::2], axis=1).min(), 0.1, atol=1e-6)


def test_camera_matrices():
    cam = Camera(eye=(0, -5, 1), target=(0, 0, 1), near=0.1, far=50)
    view = cam.view_matrix()
    assert view.dtype == np.float32 and view.shape == (4, 4)
    assert np.allclose(view @ [0, -5, 1, 1], [0, 0, 0, 1], atol=1e-6)
    assert np.allclose(view @ [0, 0, 1, 1], [0, 0, -5, 1], atol=1e-5)  # the target lies down -Z
    assert np.allclose(view @ [1, -5, 1, 1], [1, 0, 0, 1], atol=1e-6)  # +X is screen right seen from -Y
    proj = cam.projection_matrix(4 / 3)
    for depth, ndc in ((0.1, -1.0), (50.0, 1.0)):
        clip = proj @ [0, 0, -depth, 1]
        assert np.isclose(clip[2] / clip[3], ndc, atol=1e-4)
    top = Camera.framing(np.array([[0, 0, 0], [4, 2, 1]]), "top")
    assert np.allclose(top.basis()[0], [1, 0, 0]) and np.allclose(top.basis()[1], [0, 1, 0])
    with pytest.raises(ValueError):
        Camera.framing(np.zeros((2, 3)), "isometric")


def test_three_quarter_comes_from_elevated_front_left():
    cam = Camera.framing(np.array([[0, 0, 0], [4, 3, 2.5]]), "three_quarter")
    d = np.asarray(cam.eye) - np.asarray(cam.target)
    assert d[0] < 0 and d[1] < 0
    assert np.isclose(np.degrees(np.arcsin(d[2] / np.linalg.norm(d))), 50, atol=1)


def test_load_program_inserts_defines_after_version(ctx):
    src = _with_defines((SHADERS / "mesh.frag").read_text(), {"FLAT": 1, "K": 3})
    assert src.splitlines()[:3] == ["#version 330 core", "#define FLAT 1", "#define K 3"]
    flat = load_program(ctx, "mesh", {"FLAT": 1})
    smooth = load_program(ctx, "mesh")
    assert "in_normal" not in flat and "in_normal" in smooth
    flat.release()
    smooth.release()


def test_palette_covers_mpcat40_with_distinct_room_classes():
    assert PALETTE.shape == (len(L.MPCAT40), 3) and PALETTE.min() >= 0 and PALETTE.max() <= 1
    key = [L.WALL, L.FLOOR, L.CHAIR, L.DOOR, L.TABLE, L.CABINET, L.SOFA, L.BED, L.STOOL, L.SHELVING]
    colors = PALETTE[key]
    gaps = np.abs(colors[:, None] - colors[None]).max(axis=-1) + np.eye(len(key))
    assert gaps.min() > 0.08
    assert np.ptp(PALETTE[L.WALL]) < 0.05  # wall is a grey
    out = semantic_colors(np.array([L.CHAIR, L.BED], np.uint8))
    assert out.dtype == np.float32 and out.shape == (2, 3)
    with pytest.raises(ValueError):
        semantic_colors(np.array([41]))


def changed_region(before: np.ndarray, after: np.ndarray) -> tuple[slice, slice]:
    rows, cols = np.nonzero(np.any(before != after, axis=-1))
    assert len(rows), "nothing was drawn"
    return slice(rows.min(), rows.max() + 1), slice(cols.min(), cols.max() + 1)


def test_legend_colorbar_caption_touch_their_corner_only(tmp_path):
    base = np.full((H, W, 3), 90, np.uint8)
    original = base.copy()
    legend = draw_legend(base, [("chair", PALETTE[L.CHAIR]), ("bed", PALETTE[L.BED])], "Semantics")
    bar = draw_colorbar(base, np.array([[0, 0, 0.5], [0, 0.8, 0.4], [1, 1, 0]]), 0.0, 2.0, "Score", "m")
    caption = draw_caption(base, "seed 7")
    save(tmp_path, "legend", legend)
    save(tmp_path, "colorbar", bar)
    assert np.array_equal(base, original)  # inputs are never mutated
    assert legend.shape == base.shape and legend.dtype == np.uint8

    rows, cols = changed_region(base, legend)
    assert rows.stop <= H // 2 and cols.start >= W // 2
    assert (legend[rows, cols] > 200).all(axis=-1).mean() > 0.5  # a light panel
    rows, cols = changed_region(base, bar)
    assert rows.start >= H // 3 and cols.start >= W // 2
    rows, cols = changed_region(base, caption)
    assert rows.start >= H // 2 and cols.stop <= W // 2

    with pytest.raises(ValueError):
        draw_legend(base, [], "x", corner="middle")


def test_empty_scene_renders_background_in_its_own_context():
    cam = Camera.framing(np.array([[0, 0, 0], [1, 1, 1]]), "front")
    image = render([], cam, 64, 48, background=(0.0, 0.5, 1.0))
    assert image.shape == (48, 64, 3) and close(image[10, 10], (0, 128, 255), 1)


def test_missing_egl_names_the_debian_packages(monkeypatch):
    def no_egl(**kwargs):
        raise Exception("libEGL.so.1: cannot open shared object file")

    monkeypatch.setattr("moderngl.create_standalone_context", no_egl)
    with pytest.raises(RuntimeError, match="libegl1 libgl1-mesa-dri libegl-mesa0"):
        create_offscreen_context()
