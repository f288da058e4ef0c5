"""The stage-2 picture for `scenemotion render --show paths`: K sampled paths between two points,
seen from above over the walkable grid, each in its own colour with arrowheads along it, and any
constraint mask.

Everything floats just above the wall cut (like the heatmap) so no furniture hides a path; blocked
cells stay clear so the furniture under them shows.
"""

from __future__ import annotations

import colorsys
from collections.abc import Sequence

import numpy as np
import trimesh

from app.render import legend
from app.render.camera import Camera
from app.render.gl import create_offscreen_context
from app.render.offscreen import render
from app.render.renderables import LineRenderable, MeshRenderable
from app.render.views import mask_overlay, scene_legend, scene_mesh
from core.scene.grid import FloorGrid
from core.scene.scene import Scene

CUT_HEIGHT = 1.2  # as the other views from above: walls cut here
GRID_Z = CUT_HEIGHT + 0.05
MASK_Z = CUT_HEIGHT + 0.07
PATH_Z = CUT_HEIGHT + 0.1
WALKABLE_RGBA = (46, 160, 67, 70)  # fainter than the grid view's: the paths are the subject
MASK_RGBA = (235, 120, 20, 150)
CLEAR_RGBA = (0, 0, 0, 0)
REFERENCE_COLOR = (0.15, 0.15, 0.15)
START_COLOR, GOAL_COLOR = (1.0, 1.0, 1.0), (0.1, 0.1, 0.1)
ARROW_EVERY = 0.6  # metres between direction marks
SHOWN_IN_LEGEND = 8


def path_colors(k: int) -> np.ndarray:
    """(k, 3) distinct saturated colours: hues spread by the golden angle, two lightness levels."""
    hues = (np.arange(k) * 0.618034) % 1.0
    return np.array([colorsys.hls_to_rgb(h, 0.45 if i % 2 == 0 else 0.58, 0.85) for i, h in enumerate(hues)])


def arrowheads(points: np.ndarray, z: float, size: float, every: float) -> tuple[np.ndarray, np.ndarray]:
    """Flat triangles pointing along a polyline every `every` metres: (V, 3) vertices, (F, 3) faces."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] <= every:
        marks = np.array([s[-1] / 2])
    else:
        marks = np.arange(every / 2, s[-1] - every / 4, every)
    verts, faces = [], []
    for m in marks:
        k = min(int(np.searchsorted(s, m, side="right")) - 1, len(seg) - 1)
        t = (points[k + 1] - points[k]) / max(seg[k], 1e-9)
        p = points[k] + t * (m - s[k])
        n = np.array([-t[1], t[0]])
        tri = [p + t * size, p - t * size * 0.6 + n * size * 0.75, p - t * size * 0.6 - n * size * 0.75]
        faces.append(np.arange(3) + len(verts))
        verts += [(*v, z) for v in tri]
    return np.array(verts, np.float32), np.array(faces, np.int32)


def _disc(center: np.ndarray, radius: float, z: float) -> trimesh.Trimesh:
    disc = trimesh.creation.cylinder(radius=radius, height=0.01, sections=32)
    disc.apply_translation([center[0], center[1], z])
    return disc


def paths_picture(scene: Scene, grid: FloorGrid, walkable: np.ndarray, paths: Sequence[np.ndarray],
                  start_xy: np.ndarray, goal_xy: np.ndarray, size: tuple[int, int], caption: str = "",
                  mask: np.ndarray | None = None, mask_label: str = "avoid", reference: np.ndarray | None = None,
                  title: str = "sampled paths") -> np.ndarray:
    """A top view of `scene` with the walkable cells, `paths` ((N, 2) world polylines, start to goal)
    in distinct colours with arrowheads, start and goal discs, an optional `mask` (R, C) of cells
    (e.g. an avoid region) and an optional `reference` polyline (e.g. standard A*) in dark grey."""
    w, h = size
    walkable = np.asarray(walkable, bool)
    colors = path_colors(len(paths))
    width = max(0.03, 0.006 * max(scene.bounds[1, :2] - scene.bounds[0, :2]))
    ctx = create_offscreen_context()
    try:
        items = [scene_mesh(ctx, scene), mask_overlay(ctx, grid, walkable, WALKABLE_RGBA, CLEAR_RGBA, z=GRID_Z)]
        if mask is not None:
            items.append(mask_overlay(ctx, grid, np.asarray(mask, bool), MASK_RGBA, CLEAR_RGBA, z=MASK_Z))
        lines = ([(reference, REFERENCE_COLOR, 1.6 * width)] if reference is not None else []) + [
            (p, c, width) for p, c in zip(paths, colors)]
        for k, (pts, color, wide) in enumerate(lines):
            pts = np.asarray(pts, np.float64)
            if len(pts) < 2:
                continue
            z = PATH_Z + 0.002 * k  # later paths on top, no z-fighting where they share a lane
            items.append(LineRenderable(ctx, np.column_stack([pts, np.full(len(pts), z)]), np.asarray(color), wide))
            verts, faces = arrowheads(pts, z + 0.001, 3.0 * width, ARROW_EVERY)
            items.append(MeshRenderable(ctx, verts, faces, np.asarray(color), flat=True))
        top = PATH_Z + 0.002 * len(lines) + 0.01
        for center, color in ((start_xy, START_COLOR), (goal_xy, GOAL_COLOR)):
            ring = _disc(np.asarray(center), 0.16, top)
            dot = _disc(np.asarray(center), 0.12, top + 0.011)
            items.append(MeshRenderable(ctx, ring.vertices, ring.faces, np.array((0.1, 0.1, 0.1)), flat=True))
            items.append(MeshRenderable(ctx, dot.vertices, dot.faces, np.array(color), flat=True))
        image = render(items, Camera.framing(scene.bounds, "top", aspect=w / h), w, h, cut_height=CUT_HEIGHT)
    finally:
        ctx.release()
    entries = [(f"path {i + 1}", tuple(c)) for i, c in enumerate(colors[:SHOWN_IN_LEGEND])]
    if len(paths) > SHOWN_IN_LEGEND:
        entries.append((f"... {len(paths) - SHOWN_IN_LEGEND} more", tuple(colors[SHOWN_IN_LEGEND])))
    if reference is not None:
        entries.append(("standard A*", REFERENCE_COLOR))
    entries += [("start", START_COLOR), ("goal", GOAL_COLOR), ("walkable", tuple(np.array(WALKABLE_RGBA[:3]) / 255))]
    if mask is not None:
        entries.append((mask_label, tuple(np.array(MASK_RGBA[:3]) / 255)))
    image = legend.draw_legend(image, entries, title, corner="top_left")
    image = legend.draw_legend(image, scene_legend(scene), "semantic class")
    return legend.draw_caption(image, caption or f"{scene.name}  |  {len(paths)} paths")
