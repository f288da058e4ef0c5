"""Write a motion in any of the export formats, all files or none half-written.

Every file's bytes are built in memory first, then `core.fileio.write_atomically` puts them under
temporary names and renames them into place, so a failure leaves no partial file in the folder.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from core.body.anny_body import anny_body
from core.body.model import Phenotype
from core.data.motion import Motion
from core.errors import UserError
from core.export.amass import amass_npz_bytes
from core.export.bvh import bvh_text
from core.export.gltf import glb_bytes
from core.fileio import write_atomically

FORMATS: tuple[str, ...] = ("npz", "bvh", "glb")


@dataclass(frozen=True)
class ExportResult:
    files: dict[str, Path]  # format -> the file written


def _check_formats(formats: Iterable[str]) -> tuple[str, ...]:
    chosen = (formats,) if isinstance(formats, str) else tuple(formats)
    unknown = [f for f in chosen if f not in FORMATS]
    if unknown or not chosen:
        raise UserError(f"export formats {list(chosen)} are not a non-empty choice of {', '.join(FORMATS)}.")
    return tuple(dict.fromkeys(chosen))  # drop repeats, keep the order


def _check_stem(stem: str) -> None:
    if not stem or stem in (".", "..") or "/" in stem or "\\" in stem or stem.startswith("."):
        raise UserError(f"export name '{stem}' must be a plain file name (no folders, not starting with '.').")


def _encode(motion: Motion, fmt: str, phenotype: Phenotype, bvh_scale: float) -> bytes:
    if fmt == "npz":
        return amass_npz_bytes(motion, phenotype)
    if fmt == "bvh":
        return bvh_text(motion, anny_body().skeleton(phenotype), bvh_scale).encode()
    return glb_bytes(motion, phenotype)


def export_motion(motion: Motion, out_dir: str | Path, stem: str, formats: Iterable[str] = FORMATS,
                  phenotype: Phenotype | None = None, bvh_scale: float = 1.0) -> ExportResult:
    """Write `out_dir/stem.<fmt>` for each format, on `phenotype` (else the body the motion was made for);
    `bvh_scale` 100 writes the BVH in centimetres."""
    phenotype = motion.phenotype if phenotype is None else phenotype
    chosen = _check_formats(formats)
    _check_stem(stem)
    if len(motion) == 0 or not motion.fps > 0:
        raise UserError(f"motion '{stem}' has {len(motion)} frames at {motion.fps} fps: nothing to export.")
    out_dir = Path(out_dir)
    files = {fmt: out_dir / f"{stem}.{fmt}" for fmt in chosen}
    try:
        out_dir.mkdir(parents=True, exist_ok=True)  # first, so a bad folder fails before any encoding work
    except OSError as e:
        raise _unwritable(out_dir, e) from None
    payload = {files[fmt]: _encode(motion, fmt, phenotype, bvh_scale) for fmt in chosen}
    try:
        write_atomically(payload)
    except OSError as e:
        raise _unwritable(out_dir, e) from None
    return ExportResult(files)


def _unwritable(out_dir: Path, error: OSError) -> UserError:
    return UserError(f"cannot write exports to {out_dir} ({error.strerror or error}): choose a writable folder.")
