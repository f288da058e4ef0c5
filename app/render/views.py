"""Turn core results (scenes, grids, bodies) into renderables and legends; shared by CLI and studio."""

from __future__ import annotations

import moderngl
import numpy as np

from app.render.palette import class_color, semantic_colors, viridis
from app.render.renderables import GridOverlay, MeshRenderable, SkinnedMesh
from core.scene import labels as L
from core.scene.grid import FloorGrid
from core.scene.scene import Scene

CUT_LABELS = (L.WALL, L.DOOR, L.CEILING)  # what the cut-away removes above the cut height
WALKABLE_RGBA = (46, 160, 67, 150)
BLOCKED_RGBA = (200, 40, 40, 120)
BODY_COLOR = (0.93, 0.72, 0.58)


PLAIN_COLOR = (0.82, 0.81, 0.79)


def scene_colors(scene: Scene, plain: bool = False) -> np.ndarray:
    """(V, 3) the scene's semantic class colours, or one neutral colour for all of it."""
    return np.tile(np.float32(PLAIN_COLOR), (len(scene.vertices), 1)) if plain else semantic_colors(scene.labels)


def scene_mesh(ctx: moderngl.Context, scene: Scene, plain: bool = False) -> MeshRenderable:
    """The scene shaded in its semantic colours (or plain), walls cut away for views from above."""
    return MeshRenderable(ctx, scene.vertices, scene.faces, scene_colors(scene, plain), flat=True,
                          cut=np.isin(scene.labels, CUT_LABELS))


def scene_legend(scene: Scene) -> list[tuple[str, tuple[float, float, float]]]:
    """(class name, colour) for every class present, most frequent first."""
    ids, counts = np.unique(scene.face_labels, return_counts=True)
    order = np.argsort(-counts)
    return [(L.MPCAT40[i].replace("_", " "), class_color(int(i))) for i in ids[order]]


def mask_overlay(ctx: moderngl.Context, grid: FloorGrid, mask: np.ndarray, on=WALKABLE_RGBA,
                 off=BLOCKED_RGBA, z: float = 0.012) -> GridOverlay:
    """A categorical two-colour overlay of a boolean grid mask (e.g. walkable / blocked)."""
    rgba = np.where(mask[..., None], np.array(on, np.uint8), np.array(off, np.uint8)).astype(np.uint8)
    return GridOverlay(ctx, grid.origin, grid.cell, rgba, z=z, border_px=1.0)


def body_mesh(ctx: moderngl.Context, vertices: np.ndarray, faces: np.ndarray, color=BODY_COLOR) -> MeshRenderable:
    """A body (Anny's closed display mesh), back faces culled."""
    return MeshRenderable(ctx, vertices, faces, np.asarray(color, np.float32), closed=True)


def skinned_mesh(ctx: moderngl.Context, binding) -> SkinnedMesh:
    """A core.export.skin.SkinBinding uploaded once for GPU skinning; each app.render.renderables.SkinnedBody
    made from it is one posed body (a closed surface: back faces culled)."""
    return SkinnedMesh(ctx, binding.vertices, binding.faces, binding.joints, binding.weights, len(binding.bind),
                       closed=True)


IMPOSSIBLE_RGBA = (90, 90, 90, 70)  # heatmap cells where nothing is possible


def heatmap_overlay(ctx: moderngl.Context, grid: FloorGrid, values: np.ndarray, vmin: float, vmax: float,
                    z: float = 0.015, impossible=IMPOSSIBLE_RGBA) -> GridOverlay:
    """A scalar field over the grid in viridis; NaN cells drawn as `impossible` (translucent grey)."""
    t = (values - vmin) / max(vmax - vmin, 1e-9)
    rgb = (viridis(np.nan_to_num(t)) * 255).astype(np.uint8)
    rgba = np.concatenate([rgb, np.full((*values.shape, 1), 215, np.uint8)], axis=-1)
    rgba[np.isnan(values)] = impossible
    return GridOverlay(ctx, grid.origin, grid.cell, rgba, z=z, border_px=0.5)
