"""Headless rendering of renderables to an image, for the CLI, tests and video export."""

from __future__ import annotations

import moderngl
import numpy as np
from PIL import Image

from app.render.camera import Camera
from app.render.gl import create_offscreen_context
from app.render.renderables import OPAQUE, TRANSLUCENT, eye_position

# llvmpipe MSAA is slow; rendering at twice the size and box-filtering down is cheaper and as smooth.
SUPERSAMPLE = 2


def render(renderables: list, camera: Camera, width: int = 960, height: int = 720,
           background: tuple[float, float, float] = (1.0, 1.0, 1.0), cut_height: float = float("inf"),
           ctx: moderngl.Context | None = None) -> np.ndarray:
    """Draw `renderables` seen by `camera`; returns (height, width, 3) uint8, top row first.

    `ctx` defaults to the context the renderables were made in; only when there is none is an
    EGL context made here, and then it is released before returning.
    """
    ctx = ctx or next((r.ctx for r in renderables), None)
    own = ctx is None
    ctx = ctx or create_offscreen_context()
    try:
        return _render(ctx, renderables, camera, width, height, background, cut_height)
    finally:
        if own:
            ctx.release()


def _render(ctx: moderngl.Context, renderables: list, camera: Camera, width: int, height: int,
            background: tuple[float, float, float], cut_height: float) -> np.ndarray:
    w, h = width * SUPERSAMPLE, height * SUPERSAMPLE
    color = ctx.renderbuffer((w, h), 4, samples=0)
    depth = ctx.depth_renderbuffer((w, h), samples=0)
    fbo = ctx.framebuffer(color_attachments=[color], depth_attachment=depth)
    try:
        fbo.use()
        ctx.viewport = (0, 0, w, h)
        fbo.clear(*background, 1.0, depth=1.0)
        ctx.enable(moderngl.DEPTH_TEST | moderngl.BLEND)
        ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA
        view, proj = camera.view_matrix(), camera.projection_matrix(width / height)
        for r in draw_sequence(renderables, view):
            r.draw(view, proj, cut_height=cut_height)
        raw = fbo.read(components=3, alignment=1)
    finally:
        fbo.release()
        color.release()
        depth.release()
    image = np.frombuffer(raw, np.uint8).reshape(h, w, 3)[::-1]  # GL rows run bottom-up
    return np.asarray(Image.fromarray(image).resize((width, height), Image.Resampling.BOX))


def draw_sequence(renderables: list, view: np.ndarray) -> list:
    """Opaque first, then ground overlays, then translucent objects far to near (so blending composes)."""
    eye = eye_position(view)

    def key(r) -> tuple[int, float]:
        order = getattr(r, "draw_order", OPAQUE)
        if order != TRANSLUCENT:
            return order, 0.0
        return order, -float(np.linalg.norm(np.asarray(r.center) - eye))

    return sorted(renderables, key=key)
