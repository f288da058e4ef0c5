"""The studio's viewport draws its scene again only when the picture would change (camera, size, cut, what is
shown, or a change made to a renderable); otherwise the FBO keeps the last picture and the frame costs no GL work."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

W, H = 96, 64


@pytest.fixture(scope="module")
def viewport():
    from app.render.gl import create_offscreen_context
    from app.studio.viewport import Viewport
    from core.scene.builtin import resolve_scene

    ctx = create_offscreen_context()
    state = SimpleNamespace(scene=resolve_scene("studio"), cut_height=1.2, cut_walls=True, plain_scene=False,
                            show_anchors=True, show_ghosts=True, show_paths=True, show_body=True,
                            show_heatmap=False, heatmap_action="sit", heatmap=None, hidden=set(),
                            timeline=SimpleNamespace(trail=False))
    vp = Viewport(ctx, state)
    yield vp, state
    vp.release()
    ctx.release()


def _pixels(vp) -> np.ndarray:
    return np.frombuffer(vp.texture.read(), np.uint8).copy()


def test_an_unchanged_picture_is_not_drawn_again(viewport):
    vp, state = viewport
    assert vp.render(state, W, H, if_changed=True)
    first = _pixels(vp)
    assert not vp.render(state, W, H, if_changed=True)
    assert np.array_equal(_pixels(vp), first)  # the FBO still holds it
    assert vp.render(state, W, H)  # asked to, it always draws


def test_camera_size_and_cut_changes_redraw(viewport):
    vp, state = viewport
    vp.render(state, W, H, if_changed=True)
    vp.orbit.orbit(30.0, 0.0)
    assert vp.render(state, W, H, if_changed=True)
    assert vp.render(state, W + 8, H, if_changed=True)
    state.cut_height = 1.0
    assert vp.render(state, W + 8, H, if_changed=True)
    assert not vp.render(state, W + 8, H, if_changed=True)


def test_registering_changing_hiding_or_removing_a_structure_redraws(viewport):
    from app.render.renderables import LineRenderable

    vp, state = viewport
    vp.render(state, W, H, if_changed=True)
    line = LineRenderable(vp.ctx, np.array([[1.0, 1.0, 0.05], [3.0, 3.0, 0.05]]), np.array([1.0, 0.0, 0.0, 1.0]))
    vp.register("path/0/0", "paths", line, ("path", 0))
    assert vp.render(state, W, H, if_changed=True)
    line.update(colors=np.array([0.0, 1.0, 0.0, 1.0]))
    assert vp.render(state, W, H, if_changed=True)
    state.hidden = {("path", 0)}
    assert vp.render(state, W, H, if_changed=True)
    state.hidden = set()
    assert vp.render(state, W, H, if_changed=True)
    vp.remove_group("paths")
    assert vp.render(state, W, H, if_changed=True)
    assert not vp.render(state, W, H, if_changed=True)
