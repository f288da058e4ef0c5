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


def _bodies(vp):
    """A still opaque anchor, a translucent ghost and the timeline's body (live), standing in the studio."""
    from app.bench_studio import _rest_skins, _translation
    from app.render.renderables import SkinnedBody
    from app.studio.worker import GHOST_TOPOLOGY
    from core.export.skin import anny_skin_binding

    binding = anny_skin_binding(topology=GHOST_TOPOLOGY)
    mesh, rest = vp.mesh_of(binding), _rest_skins(binding)
    vp.register("anchor/0", "anchors", SkinnedBody(mesh, _translation((1.0, 1.0)) @ rest, (0.9, 0.3, 0.2)))
    vp.register("ghost/0", "ghosts", SkinnedBody(mesh, _translation((1.5, 1.2)) @ rest, (0.2, 0.4, 0.9, 0.35)))
    vp.register("body", "body", SkinnedBody(mesh, _translation((2.0, 1.5)) @ rest, (0.6, 0.6, 0.6)))
    return rest


def _one_pass(vp, state) -> np.ndarray:
    """The same picture drawn the plain way: everything shown, in draw order, into a fresh framebuffer."""
    from app.render.offscreen import draw_sequence

    cam = vp.orbit.camera()
    view, proj = cam.view_matrix(), cam.projection_matrix(W / H)
    tex = vp.ctx.texture((W, H), 4)
    fbo = vp.ctx.framebuffer([tex], vp.ctx.depth_renderbuffer((W, H)))
    vp._draw(fbo, draw_sequence(vp.visible(state), view), view, proj, state.cut_height, clear=True)
    pixels = np.frombuffer(tex.read(), np.uint8).copy()
    fbo.release()
    tex.release()
    return pixels


def test_the_still_layer_gives_the_picture_of_one_pass_and_playing_redraws_only_the_body(viewport):
    from app.bench_studio import _translation

    vp, state = viewport
    rest = _bodies(vp)
    vp.orbit.focus(np.array([0.5, 0.5, 0.0]), np.array([2.5, 2.0, 1.8]), W / H)
    assert vp.render(state, W, H, if_changed=True)
    # Colour and depth come back from the layer: the live body is hidden where still things are in front of
    # it, and the translucent ghost blends over whatever is behind it, as in one pass.
    assert np.mean(_pixels(vp) == _one_pass(vp, state)) > 0.999
    redraws = vp.still.redraws
    before = _pixels(vp)
    vp.items["body"].pose(_translation((2.3, 1.2)) @ rest)  # the timeline moved on
    assert vp.render(state, W, H, if_changed=True)
    assert vp.still.redraws == redraws  # the scene and the anchor were not drawn again
    assert not np.array_equal(_pixels(vp), before)  # but the body moved
    assert np.mean(_pixels(vp) == _one_pass(vp, state)) > 0.999
    vp.items["anchor/0"].color = (0.2, 0.8, 0.2)  # a still structure changed: the layer is drawn again
    assert vp.render(state, W, H, if_changed=True)
    assert vp.still.redraws == redraws + 1
    for group in ("anchors", "ghosts", "body"):
        vp.remove_group(group)


def test_a_spread_change_keeps_the_old_picture_one_frame_and_a_moving_camera_draws_at_once(viewport):
    vp, state = viewport
    vp.render(state, W, H)
    old = _pixels(vp)
    _bodies(vp)  # a run arrived
    assert not vp.render(state, W, H, if_changed=True, spread=True)  # the still layer only
    assert np.array_equal(_pixels(vp), old)  # the previous picture stays on show meanwhile
    assert vp.render(state, W, H, if_changed=True, spread=True)  # the rest, over the layer
    assert np.mean(_pixels(vp) == _one_pass(vp, state)) > 0.999
    assert not np.array_equal(_pixels(vp), old)
    for _ in range(3):  # orbiting: every frame drawn whole
        vp.orbit.orbit(20.0, 0.0)
        assert vp.render(state, W, H, if_changed=True, spread=True)
    for group in ("anchors", "ghosts", "body"):
        vp.remove_group(group)
