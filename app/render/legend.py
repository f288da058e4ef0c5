"""Legends, colour bars and captions burnt into rendered images (Pillow), so screenshots explain themselves."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from PIL import Image, ImageDraw, ImageFont

CORNERS = ("top_left", "top_right", "bottom_left", "bottom_right")
_PANEL_FILL = (255, 255, 255, 215)
_PANEL_EDGE = (0, 0, 0, 70)
_INK = (25, 25, 25, 255)


@dataclass(frozen=True)
class _Style:
    """Sizes derived from the image height so a legend reads the same at any resolution."""

    font: ImageFont.FreeTypeFont
    title_font: ImageFont.FreeTypeFont
    size: int
    pad: int

    @classmethod
    def for_height(cls, height: int) -> _Style:
        size = max(11, round(height * 0.026))
        return cls(ImageFont.load_default(size=size), ImageFont.load_default(size=round(size * 1.15)),
                   size, max(4, round(size * 0.6)))


def _text_size(draw: ImageDraw.ImageDraw, text: str, font: ImageFont.FreeTypeFont) -> tuple[int, int]:
    left, top, right, bottom = draw.textbbox((0, 0), text, font=font)
    return right - left, bottom - top


def _origin(image_size: tuple[int, int], panel: tuple[int, int], corner: str, margin: int) -> tuple[int, int]:
    if corner not in CORNERS:
        raise ValueError(f"corner must be one of {', '.join(CORNERS)}, got {corner!r}.")
    (w, h), (pw, ph) = image_size, panel
    x = w - pw - margin if corner.endswith("right") else margin
    y = margin if corner.startswith("top") else h - ph - margin
    return x, y


def _composite(image: np.ndarray, paint) -> np.ndarray:
    """Run `paint(draw, style, size)` on a transparent layer over a copy of `image`; returns RGB uint8."""
    base = Image.fromarray(np.asarray(image, dtype=np.uint8)).convert("RGBA")
    layer = Image.new("RGBA", base.size, (0, 0, 0, 0))
    paint(ImageDraw.Draw(layer), _Style.for_height(base.height), base.size)
    return np.asarray(Image.alpha_composite(base, layer).convert("RGB"))


def _rgb255(color) -> tuple[int, int, int]:
    return tuple(int(round(float(np.clip(c, 0.0, 1.0)) * 255)) for c in color[:3])


def _panel(draw: ImageDraw.ImageDraw, box: tuple[int, int, int, int], style: _Style) -> None:
    draw.rounded_rectangle(box, radius=style.pad // 2, fill=_PANEL_FILL, outline=_PANEL_EDGE)


def draw_legend(image: np.ndarray, entries: list[tuple[str, tuple[float, float, float]]], title: str,
                corner: str = "top_right") -> np.ndarray:
    """A panel with `title` and one colour swatch + name per entry; returns a new image."""

    def paint(draw: ImageDraw.ImageDraw, s: _Style, size: tuple[int, int]) -> None:
        title_w, title_h = _text_size(draw, title, s.title_font)
        row_h = s.size + s.pad // 2
        names_w = max((_text_size(draw, name, s.font)[0] for name, _ in entries), default=0)
        panel_w = max(title_w, s.size + s.pad + names_w) + 2 * s.pad
        panel_h = 2 * s.pad + title_h + s.pad + len(entries) * row_h
        x, y = _origin(size, (panel_w, panel_h), corner, s.pad)
        _panel(draw, (x, y, x + panel_w, y + panel_h), s)
        draw.text((x + s.pad, y + s.pad), title, font=s.title_font, fill=_INK, anchor="lt")
        top = y + 2 * s.pad + title_h
        for k, (name, color) in enumerate(entries):
            ry = top + k * row_h
            draw.rectangle((x + s.pad, ry, x + s.pad + s.size, ry + s.size),
                           fill=_rgb255(color) + (255,), outline=(60, 60, 60, 255))
            draw.text((x + 2 * s.pad + s.size, ry + s.size // 2), name, font=s.font, fill=_INK, anchor="lm")

    return _composite(image, paint)


def _format(value: float) -> str:
    return f"{value:.3g}"


def draw_colorbar(image: np.ndarray, colors: np.ndarray, vmin: float, vmax: float, title: str, units: str = "",
                  corner: str = "bottom_right") -> np.ndarray:
    """A vertical colour bar (first sample at `vmin`, bottom) with min/mid/max ticks; returns a new image."""
    colors = np.asarray(colors, dtype=np.float32).reshape(-1, 3)

    def paint(draw: ImageDraw.ImageDraw, s: _Style, size: tuple[int, int]) -> None:
        heading = f"{title} [{units}]" if units else title
        ticks = [(vmax, 0.0), ((vmin + vmax) / 2, 0.5), (vmin, 1.0)]
        labels_w = max(_text_size(draw, _format(v), s.font)[0] for v, _ in ticks)
        title_w, title_h = _text_size(draw, heading, s.title_font)
        bar_w, bar_h, tick = s.size, max(4 * s.size, round(size[1] * 0.3)), s.pad // 2 + 2
        panel_w = max(title_w, bar_w + tick + s.pad // 2 + labels_w) + 2 * s.pad
        panel_h = 2 * s.pad + title_h + s.pad + bar_h + s.size // 2
        x, y = _origin(size, (panel_w, panel_h), corner, s.pad)
        _panel(draw, (x, y, x + panel_w, y + panel_h), s)
        draw.text((x + s.pad, y + s.pad), heading, font=s.title_font, fill=_INK, anchor="lt")
        bx, by = x + s.pad, y + 2 * s.pad + title_h + s.size // 4
        for row, rgb in enumerate(_bar_rows(colors, bar_h)):
            draw.line((bx, by + row, bx + bar_w - 1, by + row), fill=rgb + (255,))
        draw.rectangle((bx, by, bx + bar_w - 1, by + bar_h - 1), outline=(60, 60, 60, 255))
        for value, frac in ticks:
            ty = by + round(frac * (bar_h - 1))
            draw.line((bx + bar_w, ty, bx + bar_w + tick, ty), fill=_INK, width=max(1, s.size // 12))
            draw.text((bx + bar_w + tick + s.pad // 2, ty), _format(value), font=s.font, fill=_INK, anchor="lm")

    return _composite(image, paint)


def _bar_rows(colors: np.ndarray, height: int) -> list[tuple[int, int, int]]:
    """Colours for each pixel row of a bar, top (max) first, linearly interpolated between samples."""
    t = np.linspace(1.0, 0.0, height) * (len(colors) - 1)
    rgb = np.stack([np.interp(t, np.arange(len(colors)), colors[:, c]) for c in range(3)], axis=1)
    return [_rgb255(c) for c in rgb]


def draw_caption(image: np.ndarray, text: str) -> np.ndarray:
    """One line of text at the bottom-left on a light backing; returns a new image."""

    def paint(draw: ImageDraw.ImageDraw, s: _Style, size: tuple[int, int]) -> None:
        w, h = _text_size(draw, text, s.font)
        x, y = _origin(size, (w + 2 * s.pad, h + s.pad), "bottom_left", s.pad)
        _panel(draw, (x, y, x + w + 2 * s.pad, y + h + s.pad), s)
        draw.text((x + s.pad, y + (h + s.pad) // 2), text, font=s.font, fill=_INK, anchor="lm")

    return _composite(image, paint)
