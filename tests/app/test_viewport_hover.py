"""The viewport's hover tooltip text (issue 8: cell score, path cost, frame), without a window."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from app.render.camera import Camera
from app.studio.viewport import hover_lines
from core.pipeline import StageSettings
from core.scene.grid import FloorGrid

W = H = 200


def _state(**kw) -> SimpleNamespace:
    values = np.full((20, 20), np.nan)
    values[10, 10] = 0.734  # the cell holding (0.05, 0.05)
    heatmap = SimpleNamespace(action="sit", values=values, grid=FloorGrid(np.array([-1.0, -1.0]), 0.1, (20, 20)))
    path = SimpleNamespace(points=np.column_stack([np.linspace(-1, 1, 21), np.zeros(21)]), length=2.0, cost=23.5)
    other = SimpleNamespace(points=np.column_stack([np.linspace(-1, 1, 21), np.full(21, 0.8)]), length=2.1, cost=30)
    motion = SimpleNamespace(trans=np.column_stack([np.linspace(-1, 1, 41), np.zeros(41), np.ones(41)]))
    run = SimpleNamespace(result=SimpleNamespace(paths=[[other, path]], motion=motion),
                          request=SimpleNamespace(paths=StageSettings(samples=2, choice=(1,))))
    base = dict(heatmap=heatmap, run=run, cut_height=1.2, show_paths=True, show_body=True, hidden=set())
    return SimpleNamespace(**{**base, **kw})


def _top() -> Camera:
    return Camera(eye=(0.05, 0.05, 10.0), target=(0.05, 0.05, 0.0), up=(0.0, 1.0, 0.0), ortho=True, ortho_height=4.0)


def test_hover_reports_cell_path_and_frame():
    lines = hover_lines(_state(), _top(), W / 2, H / 2, W, H, heatmap_z=1.25)
    assert lines[0] == "sit validity at cell (10, 10): 0.734"
    assert lines[1] == "path 1, sample 2 (chosen): 2.00 m, cost 23.5"
    assert lines[2].startswith("the body passes here at frame 21 ") and lines[2].endswith("of 41")


def test_hover_elsewhere_says_less():
    state = _state()
    # 0.5 m up the screen: off the path (0.5 m away) but on a cell where nothing fits.
    lines = hover_lines(state, _top(), W / 2, H / 2 - 0.5 * H / 4.0, W, H, heatmap_z=1.25)
    assert lines == ["sit validity at cell (15, 10): nothing fits"]
    assert hover_lines(state, _top(), W / 2, H / 2, W, H, heatmap_z=None)[0].startswith("path 1")
    hidden = _state(hidden={("path", 0)})
    assert hover_lines(hidden, _top(), W / 2, H / 2, W, H, heatmap_z=None) == []
