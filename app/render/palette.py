"""Colours for the mpcat40 semantic classes (sRGB floats in 0..1).

Hand-picked so the classes people meet in rooms (wall, floor, chair, door, table, cabinet, sofa, bed,
stool, shelving) read apart at a glance; large surfaces (wall, floor, ceiling) are quiet and light.
"""

from __future__ import annotations

import numpy as np

from core.scene.labels import MPCAT40

_HEX: dict[str, str] = {
    "void": "#8c8c8c",
    "wall": "#d9d9d6",
    "floor": "#e8d9bd",
    "chair": "#e0683a",
    "door": "#8a5a3b",
    "table": "#4a8fd4",
    "picture": "#c9a227",
    "cabinet": "#5fa85a",
    "cushion": "#e89ab0",
    "window": "#a9d6ec",
    "sofa": "#8b5bb8",
    "bed": "#2fa8a3",
    "curtain": "#b5739d",
    "chest_of_drawers": "#7d9c3a",
    "plant": "#3d8c40",
    "sink": "#b0c4cf",
    "stairs": "#a68b6d",
    "ceiling": "#f2f2f0",
    "toilet": "#e4d8f2",
    "stool": "#f2bf2e",
    "towel": "#f2a77a",
    "mirror": "#bcc8f0",
    "tv_monitor": "#3b3f4a",
    "shower": "#6fa8c8",
    "column": "#bdb6a8",
    "bathtub": "#9fd9d0",
    "counter": "#5f7f7a",
    "fireplace": "#a8493a",
    "lighting": "#fff08a",
    "beam": "#c2a25e",
    "railing": "#6d6d73",
    "shelving": "#d46a9f",
    "blinds": "#c9b6e0",
    "gym_equipment": "#5b6b8c",
    "seating": "#c7543f",
    "board_panel": "#9aa66b",
    "furniture": "#b08a48",
    "appliances": "#a3abb5",
    "clothes": "#3c5aa8",
    "objects": "#d68a4e",
    "misc": "#9a8fa3",
}


def _rgb(hex_colour: str) -> tuple[float, float, float]:
    h = hex_colour.lstrip("#")
    return tuple(int(h[i:i + 2], 16) / 255.0 for i in (0, 2, 4))


PALETTE: np.ndarray = np.array([_rgb(_HEX[name]) for name in MPCAT40], dtype=np.float32)  # (41, 3)


def class_color(label: int) -> tuple[float, float, float]:
    """The colour of one mpcat40 class id."""
    return tuple(float(c) for c in PALETTE[label])


def semantic_colors(labels: np.ndarray) -> np.ndarray:
    """(V,) mpcat40 ids -> (V, 3) float32 colours."""
    labels = np.asarray(labels)
    if labels.size and (labels.min() < 0 or labels.max() >= len(PALETTE)):
        raise ValueError(f"semantic labels must be mpcat40 ids 0..{len(PALETTE) - 1}, "
                         f"got values in {labels.min()}..{labels.max()}.")
    return PALETTE[labels.astype(np.intp)]


# Viridis (matplotlib's default perceptual map) at nine evenly spaced stops; linear in between.
_VIRIDIS = np.array([
    [0.267, 0.005, 0.329], [0.283, 0.141, 0.458], [0.254, 0.265, 0.530], [0.207, 0.372, 0.553],
    [0.164, 0.471, 0.558], [0.128, 0.567, 0.551], [0.135, 0.659, 0.518], [0.267, 0.749, 0.441],
    [0.478, 0.821, 0.318], [0.741, 0.873, 0.150], [0.993, 0.906, 0.144]], dtype=np.float32)


def viridis(t: np.ndarray) -> np.ndarray:
    """(...) values in [0, 1] -> (..., 3) colours."""
    x = np.clip(np.asarray(t, np.float32), 0, 1) * (len(_VIRIDIS) - 1)
    i = np.minimum(x.astype(int), len(_VIRIDIS) - 2)
    f = (x - i)[..., None]
    return _VIRIDIS[i] * (1 - f) + _VIRIDIS[i + 1] * f
