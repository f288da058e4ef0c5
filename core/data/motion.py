"""A motion clip in the canonical SMPL-22 representation, stored as AMASS-style npz.

On disk: `trans` (T, 3) pelvis positions, `root_orient` (T, 3) and `pose_body` (T, 63) axis-angle,
`mocap_frame_rate` and `mocap_framerate` (older tools read the second), plus optional per-frame
`actions` (str) and a JSON `meta` string. Z-up world, metres (see core.body.skeleton).
"""

from __future__ import annotations

import io
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from core.body.model import Phenotype, Pose
from core.body.rotations import axis_angle_to_matrix, matrix_to_axis_angle
from core.body.skeleton import NUM_JOINTS
from core.errors import UserError
from core.fileio import write_atomically

FPS = 30.0


@dataclass
class Motion:
    trans: np.ndarray  # (T, 3) float32
    rotations: np.ndarray  # (T, 22, 3) axis-angle float32: [0] root_orient, [1:] body joints
    fps: float = FPS
    actions: np.ndarray | None = None  # (T,) str, the action each frame belongs to
    meta: dict = field(default_factory=dict)
    # (T, 4) how likely each foot joint (left / right ankle, left / right toe) is on the ground, where a
    # model predicted it; the clean-up pins those feet. Not written to files.
    contacts: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.trans = np.asarray(self.trans, np.float32)
        self.rotations = np.asarray(self.rotations, np.float32)
        if self.trans.ndim != 2 or self.trans.shape[1] != 3 or self.rotations.shape != (len(self.trans), NUM_JOINTS, 3):
            raise ValueError(f"motion shapes disagree: trans {self.trans.shape}, rotations {self.rotations.shape}")
        if self.contacts is not None and np.shape(self.contacts) != (len(self.trans), 4):
            raise ValueError(f"motion contacts are {np.shape(self.contacts)}, not ({len(self.trans)}, 4)")

    def __len__(self) -> int:
        return len(self.trans)

    @property
    def duration(self) -> float:
        return len(self) / self.fps

    @property
    def phenotype(self) -> Phenotype:
        """The Anny body this motion was made for (`meta["body"]`); the default body when it says none."""
        try:
            return Phenotype(**(self.meta.get("body") or {}).get("phenotype", {}))
        except (TypeError, ValueError, AttributeError):
            raise UserError(f"the motion's meta names a body shape this version cannot read: "
                            f"{self.meta.get('body')!r}.") from None

    def pose(self, frames: slice | np.ndarray | None = None) -> Pose:
        """The frames as a batched SMPL-22 Pose (rotation matrices)."""
        sel = slice(None) if frames is None else frames
        rot = axis_angle_to_matrix(torch.from_numpy(self.rotations[sel]))
        return Pose(torch.from_numpy(self.trans[sel]), rot)

    @classmethod
    def from_matrices(cls, trans: np.ndarray, rotations: np.ndarray | torch.Tensor, **kw) -> "Motion":
        aa = matrix_to_axis_angle(torch.as_tensor(np.asarray(rotations, np.float32)))
        return cls(np.asarray(trans, np.float32), aa.numpy(), **kw)

    def to_npz_bytes(self) -> bytes:
        buf = io.BytesIO()
        extra = {} if self.actions is None else {"actions": np.asarray(self.actions, dtype=str)}
        np.savez_compressed(buf, trans=self.trans, root_orient=self.rotations[:, 0],
                            pose_body=self.rotations[:, 1:].reshape(len(self), 63),
                            mocap_frame_rate=np.float32(self.fps), mocap_framerate=np.float32(self.fps),
                            meta=np.asarray(json.dumps(self.meta)), **extra)
        return buf.getvalue()

    def save(self, path: str | Path) -> None:
        write_atomically({Path(path): self.to_npz_bytes()})


def load_motion(path: str | Path) -> Motion:
    """Read an npz written by `Motion.save` or an AMASS-style file with the same keys."""
    path = Path(path)
    if not path.exists():
        raise UserError(f"motion file {path} does not exist.")
    try:
        with np.load(path, allow_pickle=False) as z:
            trans, root, body = z["trans"], z["root_orient"], z["pose_body"][:, :63]
            fps = float(z["mocap_frame_rate"] if "mocap_frame_rate" in z else z["mocap_framerate"])
            actions = z["actions"] if "actions" in z else None
            meta = json.loads(str(z["meta"])) if "meta" in z else {}
    except (OSError, ValueError, KeyError) as e:
        raise UserError(f"{path} is not a motion npz (needs trans, root_orient, pose_body, mocap_frame_rate): "
                        f"{e}.") from None
    rotations = np.concatenate([root[:, None], body.reshape(len(body), 21, 3)], axis=1)
    return Motion(trans, rotations, fps, actions, meta)


def load_motion_or_dataset(path: str | Path, index: int = 0) -> Motion:
    """A single-clip npz, or clip `index` of a motions dataset written by `scenemotion data motions`."""
    path = Path(path)
    if not path.exists():
        raise UserError(f"motion file {path} does not exist.")
    try:
        with np.load(path, allow_pickle=False) as z:
            is_dataset = "offsets" in z
    except (OSError, ValueError) as e:
        raise UserError(f"{path} is not an npz file ({e}).") from None
    if not is_dataset:
        return load_motion(path)
    from core.data.datasets import unpack_motions

    with np.load(path, allow_pickle=False) as z:
        motions = unpack_motions(dict(z))
    if not 0 <= index < len(motions):
        raise UserError(f"--index {index} is outside the {len(motions)} motions in {path}.")
    return motions[index]
