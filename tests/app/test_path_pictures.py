"""The stage-2 picture (app/render/path_pictures.py), looked at: each path's colour shows, the
direction marks and the mask are drawn, and the legend names what is there."""

import numpy as np
import pytest
from PIL import Image

from app.render.path_pictures import MASK_RGBA, path_colors, paths_picture
from core.planning.planner import PlanningScene
from core.scene.builtin import resolve_scene

SIZE = (640, 480)


@pytest.fixture(scope="module")
def studio():
    return PlanningScene.build(resolve_scene("studio"))


def pixels_near(image: np.ndarray, rgb, tol: int = 30) -> int:
    return int((np.abs(image.astype(int) - np.asarray(rgb, int)).max(-1) <= tol).sum())


def test_path_colours_are_distinct():
    c = path_colors(12)
    d = np.linalg.norm(c[:, None] - c[None], axis=-1) + np.eye(12)
    assert d.min() > 0.05 and c.min() >= 0 and c.max() <= 1


def test_each_path_and_the_mask_are_visible(studio, tmp_path):
    ps = studio
    free = ps.grid.center_of(np.argwhere(ps.walkable))
    lo = free[np.argmin(free.sum(1))]
    hi = free[np.argmax(free.sum(1))]
    paths = [np.linspace(lo, hi, 40) + np.array([0.0, dy]) for dy in (-0.4, 0.0, 0.4)]  # three straight lanes
    mask = np.zeros(ps.grid.shape, bool)
    mask[5:15, 5:15] = True
    image = paths_picture(ps.scene, ps.grid, ps.walkable, paths, lo, hi, SIZE, "three lanes", mask=mask)
    Image.fromarray(image).save(tmp_path / "paths.png")
    assert image.shape == (SIZE[1], SIZE[0], 3)
    for c in path_colors(3):
        assert pixels_near(image, np.round(c * 255)) > 100  # a path, not just its legend swatch
    assert pixels_near(image, MASK_RGBA[:3], 60) > 50
    without = paths_picture(ps.scene, ps.grid, ps.walkable, paths[:1], lo, hi, SIZE, "one lane")
    color = np.round(path_colors(1)[0] * 255)
    assert pixels_near(image, color) >= pixels_near(without, color) * 0.9  # same lane, drawn the same


def test_arrowheads_are_drawn(studio):
    from app.render.path_pictures import arrowheads

    pts = np.linspace([0.0, 0.0], [3.0, 0.0], 61)
    verts, faces = arrowheads(pts, 1.0, 0.1, 0.6)
    assert len(faces) == 5 and verts.shape == (15, 3)
    tips = verts[0::3, 0] - verts[1::3, 0]
    assert (tips > 0).all()  # every arrow points along the walk (+x)
