"""BVH of the SMPL-22 skeleton, and a reader for the round trip.

Layout written: the joints depth-first from the pelvis (ROOT), names as in core.body.skeleton.JOINTS.
OFFSETs are the body's T-pose rest offsets times `scale` (1.0 keeps metres, 100 gives centimetres),
in SMPL's body axes, which are the Y-up world of BVH (core.export.yup). The root has the channels
`Xposition Yposition Zposition Zrotation Xrotation Yrotation`, every other joint
`Zrotation Xrotation Yrotation`: degrees, composed in the listed order, local = Rz @ Rx @ Ry, the
convention of the CMU BVH files and of Blender's importer. The rest pose is SMPL's T-pose. Leaves end
in an `End Site` half their own offset further on, for display only.

The reader takes any channel order, but a BVH only becomes a Motion when its joints are SMPL-22's.
"""

from __future__ import annotations

import io
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from core.body.skeleton import INDEX, JOINTS, NUM_JOINTS, PARENTS, Skeleton
from core.data.motion import Motion
from core.errors import UserError
from core.export.yup import motion_from_yup, motion_to_yup

ROTATION_ORDER = "ZXY"
_ROOT_CHANNELS = ("Xposition", "Yposition", "Zposition") + tuple(f"{a}rotation" for a in ROTATION_ORDER)
_JOINT_CHANNELS = tuple(f"{a}rotation" for a in ROTATION_ORDER)
_CHILDREN = {j: [c for c in range(NUM_JOINTS) if PARENTS[c] == j] for j in range(NUM_JOINTS)}


@dataclass(frozen=True)
class BvhJoint:
    name: str
    parent: int  # index into BvhFile.joints, -1 for the root
    offset: np.ndarray  # (3,) in the file's units
    channels: tuple[str, ...]


@dataclass(frozen=True)
class BvhFile:
    """A parsed BVH: joints in file order and one row of channel values per frame, in the same order."""

    joints: tuple[BvhJoint, ...]
    frame_time: float
    frames: np.ndarray  # (F, total channels)


@dataclass(frozen=True)
class BvhMotion:
    """A BVH read back: the motion (Z-up, metres) and the skeleton its offsets describe."""

    motion: Motion
    skeleton: Skeleton


# --- writing -----------------------------------------------------------------------------------


def _depth_first(j: int = 0) -> list[int]:
    return [j] + [d for c in _CHILDREN[j] for d in _depth_first(c)]


def _hierarchy(j: int, offsets: np.ndarray, depth: int, out: list[str]) -> None:
    pad = "  " * depth
    kind = "ROOT" if j == 0 else "JOINT"
    channels = _ROOT_CHANNELS if j == 0 else _JOINT_CHANNELS
    out += [f"{pad}{kind} {JOINTS[j]}", f"{pad}{{", f"{pad}  OFFSET {_xyz(offsets[j])}",
            f"{pad}  CHANNELS {len(channels)} {' '.join(channels)}"]
    for c in _CHILDREN[j]:
        _hierarchy(c, offsets, depth + 1, out)
    if not _CHILDREN[j]:
        out += [f"{pad}  End Site", f"{pad}  {{", f"{pad}    OFFSET {_xyz(0.5 * offsets[j])}", f"{pad}  }}"]
    out.append(f"{pad}}}")


def _xyz(v: np.ndarray) -> str:
    return " ".join(f"{x:.6f}" for x in v)


def bvh_text(motion: Motion, skeleton: Skeleton, scale: float = 1.0) -> str:
    """The whole BVH file for a motion on a skeleton (offsets in metres, SMPL body axes)."""
    if not (np.isfinite(scale) and scale > 0):
        raise UserError(f"BVH scale {scale} must be a positive number (1 for metres, 100 for centimetres).")
    offsets = skeleton.offsets.double().numpy() * scale
    trans, rot = motion_to_yup(motion)
    order = _depth_first()
    with warnings.catch_warnings():
        # At 90 degrees about X the split between Z and Y is arbitrary; the matrix is still exact.
        warnings.filterwarnings("ignore", message=".*[Gg]imbal lock.*")
        euler = Rotation.from_matrix(rot[:, order].reshape(-1, 3, 3)).as_euler(ROTATION_ORDER, degrees=True)
    values = np.concatenate([trans * scale, euler.reshape(len(motion), -1)], axis=1)
    lines = ["HIERARCHY"]
    _hierarchy(0, offsets, 0, lines)
    lines += ["MOTION", f"Frames: {len(motion)}", f"Frame Time: {1.0 / motion.fps:.10f}"]
    buf = io.StringIO()
    np.savetxt(buf, values, fmt="%.6f")
    return "\n".join(lines) + "\n" + buf.getvalue()


# --- reading -----------------------------------------------------------------------------------


class _Tokens:
    def __init__(self, text: str) -> None:
        self._items = text.split()
        self.pos = 0

    def next(self) -> str:
        if self.pos >= len(self._items):
            raise ValueError("the file ends early")
        self.pos += 1
        return self._items[self.pos - 1]

    def expect(self, word: str) -> None:
        got = self.next()
        if got != word:
            raise ValueError(f"expected '{word}', found '{got}'")

    def floats(self, n: int) -> np.ndarray:
        return np.array([float(self.next()) for _ in range(n)])

    def rest(self) -> list[str]:
        return self._items[self.pos:]


def _parse_joint(tok: _Tokens, parent: int, joints: list[BvhJoint]) -> None:
    name = tok.next()
    tok.expect("{")
    tok.expect("OFFSET")
    offset = tok.floats(3)
    tok.expect("CHANNELS")
    channels = tuple(tok.next() for _ in range(int(tok.next())))
    index = len(joints)
    joints.append(BvhJoint(name, parent, offset, channels))
    while (word := tok.next()) != "}":
        if word == "JOINT":
            _parse_joint(tok, index, joints)
        elif word == "End":
            tok.expect("Site")
            tok.expect("{")
            tok.expect("OFFSET")
            tok.floats(3)
            tok.expect("}")
        else:
            raise ValueError(f"unexpected '{word}' inside joint {name}")


def parse_bvh(text: str) -> BvhFile:
    """Parse BVH text; ValueError says where it is malformed."""
    tok = _Tokens(text)
    tok.expect("HIERARCHY")
    tok.expect("ROOT")
    joints: list[BvhJoint] = []
    _parse_joint(tok, -1, joints)
    tok.expect("MOTION")
    tok.expect("Frames:")
    count = int(tok.next())
    tok.expect("Frame")
    tok.expect("Time:")
    frame_time = float(tok.next())
    width = sum(len(j.channels) for j in joints)
    values = np.array(tok.rest(), dtype=np.float64)
    if values.size != count * width:
        raise ValueError(f"{values.size} motion values where {count} frames x {width} channels were declared")
    return BvhFile(tuple(joints), frame_time, values.reshape(count, width))


def _rotations(bvh: BvhFile) -> tuple[np.ndarray, np.ndarray]:
    """Root positions (F, 3) and local rotation matrices (F, J, 3, 3), file units and order."""
    frames = len(bvh.frames)
    pos = np.tile(bvh.joints[0].offset, (frames, 1))
    rot = np.tile(np.eye(3), (frames, len(bvh.joints), 1, 1))
    col = 0
    for j, joint in enumerate(bvh.joints):
        block = bvh.frames[:, col:col + len(joint.channels)]
        col += len(joint.channels)
        axes = "".join(c[0].upper() for c in joint.channels if c.lower().endswith("rotation"))
        angles = block[:, [i for i, c in enumerate(joint.channels) if c.lower().endswith("rotation")]]
        for i, c in enumerate(joint.channels):
            if c.lower().endswith("position"):
                if j != 0:
                    raise ValueError(f"joint {joint.name} has a position channel; only the root may")
                pos[:, "xyz".index(c[0].lower())] += block[:, i]
        if axes:
            rot[:, j] = Rotation.from_euler(axes, angles, degrees=True).as_matrix().reshape(frames, 3, 3)
    return pos, rot


def _smpl22_order(bvh: BvhFile) -> list[int]:
    """File index of each SMPL-22 joint; ValueError unless the hierarchy is SMPL-22's."""
    names = [j.name for j in bvh.joints]
    if sorted(names) != sorted(JOINTS):
        raise ValueError(f"its joints are not SMPL-22's ({', '.join(names[:4])}, ...)")
    for joint in bvh.joints:
        parent = names[joint.parent] if joint.parent >= 0 else None
        want = JOINTS[PARENTS[INDEX[joint.name]]] if INDEX[joint.name] > 0 else None
        if parent != want:
            raise ValueError(f"joint {joint.name} hangs from {parent}, not {want}")
    return [names.index(n) for n in JOINTS]


def load_bvh(path: str | Path, scale: float = 1.0) -> BvhMotion:
    """Read an SMPL-22 BVH (as `bvh_text` writes it, any channel order); `scale` as it was written."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"BVH file {path} does not exist.")
    try:
        bvh = parse_bvh(path.read_text())
        order = _smpl22_order(bvh)
        pos, rot = _rotations(bvh)
    except (OSError, ValueError, UnicodeDecodeError) as e:
        raise UserError(f"{path} is not a readable SMPL-22 BVH: {e}.") from None
    offsets = np.stack([bvh.joints[i].offset for i in order]) / scale
    offsets[0] = 0.0  # a root OFFSET is already part of the root positions
    motion = motion_from_yup(pos / scale, rot[:, order], 1.0 / bvh.frame_time)
    return BvhMotion(motion, Skeleton(torch.from_numpy(offsets).float()))
