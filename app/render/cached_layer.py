"""A picture kept offscreen (colour and depth) and drawn again only when what is in it changes.

The studio's viewport puts everything opaque that stays still (the scene, the anchors, the chosen
path) in one: while the timeline plays, a frame copies it into the viewport's framebuffer and draws only
the moving bodies and the translucent structures over it, which must blend over those bodies. The
copy carries depth, so what is drawn after it is hidden behind the still surfaces exactly as if they
had been drawn in the same frame.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable

import moderngl


class CachedLayer:
    """Holds one (w, h) colour + depth picture and the key of what it shows."""

    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx = ctx
        self.size = (0, 0)
        self.fbo = self._color = self._depth = None
        self.key: Hashable | None = None
        self.redraws = 0  # how many times the picture had to be drawn again (tests, benchmarks)

    def _ensure(self, size: tuple[int, int]) -> None:
        if size == self.size:
            return
        self._release()
        self._color = self.ctx.renderbuffer(size, 4, samples=0)
        self._depth = self.ctx.depth_renderbuffer(size, samples=0)
        self.fbo = self.ctx.framebuffer(color_attachments=[self._color], depth_attachment=self._depth)
        self.size, self.key = size, None

    def update(self, size: tuple[int, int], key: Hashable, draw: Callable[[moderngl.Framebuffer], None]) -> bool:
        """Make the picture the one for `key`: `draw(fbo)` paints it into the layer's framebuffer (clearing it
        first), only when `key` differs from the last one. True when it drew."""
        self._ensure(size)
        if key == self.key:
            return False
        draw(self.fbo)
        self.key = key
        self.redraws += 1
        return True

    def copy_to(self, target: moderngl.Framebuffer) -> None:
        """Colour and depth into `target` (the same size)."""
        self.ctx.copy_framebuffer(target, self.fbo)

    def _release(self) -> None:
        for obj in (self.fbo, self._color, self._depth):
            if obj is not None:
                obj.release()
        self.fbo = self._color = self._depth = None

    def release(self) -> None:
        self._release()
        self.size, self.key = (0, 0), None
