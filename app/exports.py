"""A motion's files in one call: the data formats (core.export) and its pictures (app.render), as
`synth` writes them and the studio's Export dialog offers them.

Pictures are rendered offline, frame by frame, from the motion and the scene (no screen capture), so
the same motion gives the same video; each file is written atomically by its writer.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from core.data.motion import Motion
from core.errors import UserError
from core.export.writer import FORMATS, export_motion
from core.scene.scene import Scene

PICTURES: tuple[str, ...] = ("png", "gif", "mp4")  # a ghost-trail still, and the animation two ways
ALL: tuple[str, ...] = FORMATS + PICTURES
DESCRIPTIONS = {
    "npz": "AMASS-style SMPL-X keys (Z-up)", "bvh": "SMPL-22 skeleton animation", "glb": "skinned body (Y-up)",
    "png": "a ghost trail of the motion in the scene", "gif": "looping animation",
    "mp4": "H.264 video (needs imageio-ffmpeg)",
}


def export_files(motion: Motion, out_dir: str | Path, stem: str, formats: Iterable[str],
                 scene: Scene | None = None) -> list[Path]:
    """Write out_dir/stem.<format> for each of `formats` (any of ALL); the data files first, all of them
    or none, then each picture."""
    from app.render.motion_pictures import save_motion_picture

    chosen = tuple(dict.fromkeys(formats))
    unknown = [f for f in chosen if f not in ALL]
    if unknown or not chosen:
        raise UserError(f"export formats {list(chosen)} are not a non-empty choice of {', '.join(ALL)}.")
    data = tuple(f for f in chosen if f in FORMATS)
    files = list(export_motion(motion, out_dir, stem, data).files.values()) if data else []
    for ext in (f for f in chosen if f in PICTURES):
        files.append(save_motion_picture(motion, Path(out_dir) / f"{stem}.{ext}", scene=scene, kind="trail").path)
    return files
