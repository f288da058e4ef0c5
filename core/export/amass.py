"""AMASS-style, SMPL-X-compatible npz of a motion, and a reader for AMASS-style files.

Keys follow AMASS's SMPL-X release: `trans` (T, 3), `root_orient` (T, 3), `pose_body` (T, 63),
`pose_jaw` (T, 3), `pose_eye` (T, 6), `pose_hand` (T, 90), the flat `poses` (T, 165) in SMPL-X's
joint order (root 3 | body 63 | jaw 3 | left eye 3, right eye 3 | left hand 45, right hand 45),
`betas`, `num_betas`, `gender`, `surface_model_type`, `mocap_frame_rate` and `mocap_framerate`
(older tools read the second), `mocap_time_length`; axis-angle, Z-up world, metres. Jaw, eyes and
hands are zeros: SMPL-22 has none. `actions` and the JSON `meta` of `Motion.save` ride along, so
`core.data.motion.load_motion` reads these files too.

Two honest limits. `trans` is our pelvis position; SMPL-X puts the pelvis at `trans + J0(betas)`, its rest
pelvis position, which we cannot compute without its licence-walled files; a user who owns them
subtracts J0 once. And `betas` are zeros: the body shape is Anny's phenotype, kept in `meta["body"]`.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np

from core.body.model import Phenotype
from core.data.motion import Motion
from core.errors import UserError

# Slices of SMPL-X's flat 165-value pose (55 joints x 3).
POSES_LAYOUT: dict[str, slice] = {
    "root_orient": slice(0, 3), "pose_body": slice(3, 66), "pose_jaw": slice(66, 69),
    "pose_eye": slice(69, 75), "pose_hand": slice(75, 165),
}
NUM_POSE_VALUES = 165
NUM_BETAS = 16  # what AMASS's SMPL-X files carry
GENDERS = ("neutral", "male", "female")


def amass_arrays(motion: Motion, phenotype: Phenotype | None = None, gender: str = "neutral",
                 betas: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """The npz's arrays for a motion; `phenotype` (the Anny body it was made for) goes into meta."""
    if gender not in GENDERS:
        raise UserError(f"gender '{gender}' is not one of {', '.join(GENDERS)}.")
    betas = np.zeros(NUM_BETAS, np.float32) if betas is None else np.asarray(betas, np.float32).reshape(-1)
    n = len(motion)
    poses = np.zeros((n, NUM_POSE_VALUES), np.float32)
    poses[:, :66] = motion.rotations.reshape(n, 66)
    meta = dict(motion.meta)
    if phenotype is not None:
        meta["body"] = phenotype.as_meta()
    arrays = {key: poses[:, part] for key, part in POSES_LAYOUT.items()}
    arrays.update(
        trans=motion.trans, poses=poses, betas=betas, num_betas=np.int64(len(betas)),
        gender=np.asarray(gender), surface_model_type=np.asarray("smplx"),
        mocap_frame_rate=np.float64(motion.fps), mocap_framerate=np.float64(motion.fps),
        mocap_time_length=np.float64(motion.duration), meta=np.asarray(json.dumps(meta)),
    )
    if motion.actions is not None:
        arrays["actions"] = np.asarray(motion.actions, dtype=str)
    return arrays


def amass_npz_bytes(motion: Motion, phenotype: Phenotype | None = None, gender: str = "neutral",
                    betas: np.ndarray | None = None) -> bytes:
    """The whole compressed npz file, ready for `core.fileio.write_atomically`."""
    buf = io.BytesIO()
    np.savez_compressed(buf, **amass_arrays(motion, phenotype, gender, betas))
    return buf.getvalue()


def load_amass(path: str | Path) -> Motion:
    """An AMASS-style npz as a Motion: `root_orient` + `pose_body`, else the first 66 values of `poses`
    (SMPL-X's 165 or SMPL+H's 156 share them), `trans`, and either frame-rate key."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"motion file {path} does not exist.")
    try:
        with np.load(path, allow_pickle=False) as z:
            return _motion_from(z)
    except (OSError, ValueError, KeyError) as e:
        raise UserError(f"{path} is not an AMASS-style npz (needs trans, root_orient + pose_body or poses, "
                        f"and mocap_frame_rate): {e}.") from None


def _motion_from(z: np.lib.npyio.NpzFile) -> Motion:
    trans = z["trans"]
    if "root_orient" in z and "pose_body" in z:
        rot66 = np.concatenate([z["root_orient"], z["pose_body"][:, :63]], axis=1)
    else:
        rot66 = z["poses"][:, :66]
    fps = float(z["mocap_frame_rate"] if "mocap_frame_rate" in z else z["mocap_framerate"])
    actions = z["actions"] if "actions" in z else None
    meta = json.loads(str(z["meta"])) if "meta" in z else {}
    return Motion(trans, rot66.reshape(len(rot66), 22, 3), fps, actions, meta)
