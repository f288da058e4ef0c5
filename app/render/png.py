"""PNG output, written atomically so an interrupted render never leaves a broken file."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from PIL import Image

from core.errors import UserError
from core.fileio import write_atomically


def check_png_path(path: str | Path) -> Path:
    """Fail before any work is done when the output name cannot be a PNG."""
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise UserError(f"--out {path} must end in .png.")
    return path


def save_png(image: np.ndarray, path: str | Path) -> None:
    path = check_png_path(path)
    if not path.parent.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(image)).save(buf, format="PNG")
    write_atomically({path: buf.getvalue()})
