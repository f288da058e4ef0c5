"""Painted path constraints as files: one (R, C) boolean `.npy` grid over the scene's floor grid per mode.

`NAME.avoid.npy` and `NAME.block.npy` are what the studio exports and imports, and an avoid grid is
what `scenemotion synth --avoid` reads, so a region painted in the studio steers the command line too.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from core.errors import UserError
from core.fileio import write_atomically
from core.planning.constraints import MODES, Constraint, union


def mask_path(stem: str | Path, mode: str) -> Path:
    stem = Path(stem)
    return stem.with_name(f"{stem.name}.{mode}.npy")


def mode_of(path: str | Path) -> str:
    """The mode a mask file's name says (`*.block.npy`); any other .npy grid is avoided."""
    return "block" if Path(path).name.endswith(".block.npy") else "avoid"


def save_masks(constraints: Sequence[Constraint], shape: tuple[int, int], stem: str | Path) -> list[Path]:
    """Write each mode that has painted cells as `stem.<mode>.npy`, all or none."""
    payload = {}
    for mode in MODES:
        mask = union(shape, constraints, mode)
        if mask.any():
            buf = io.BytesIO()
            np.save(buf, mask)
            payload[mask_path(stem, mode)] = buf.getvalue()
    if not payload:
        raise UserError("there is no painted mask to export: paint an avoid or block region first.")
    try:
        Path(stem).parent.mkdir(parents=True, exist_ok=True)
        write_atomically(payload)
    except OSError as e:
        raise UserError(f"cannot write the masks next to {stem}: {e.strerror or e}.") from None
    return list(payload)


def load_mask(path: str | Path, shape: tuple[int, int], mode: str | None = None) -> Constraint:
    """A mask file as a constraint of `mode` (default: what its name says), checked against the floor grid."""
    try:
        mask = np.load(path, allow_pickle=False)
    except OSError as e:
        raise UserError(f"cannot read the mask {path}: {e.strerror or 'not a .npy file'}.") from None
    except ValueError:
        raise UserError(f"cannot read the mask {path}: it is not a .npy grid of cells.") from None
    if mask.shape != tuple(shape) or mask.dtype.kind not in "biuf":
        raise UserError(f"{path}: the mask is {mask.shape} {mask.dtype}, the scene's floor grid is {tuple(shape)} "
                        f"cells (paint it in this scene, or export it from the studio).")
    return Constraint(mask.astype(bool), mode or mode_of(path))
