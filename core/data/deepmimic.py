"""Real mocap: DeepMimic clips shipped with pybullet, retargeted to SMPL-22 on Anny.

The clips (`pybullet_data/data/motions/`, zlib licence, from Peng et al.'s DeepMimic) drive the
character `pybullet_data/humanoid/humanoid.urdf`. A clip is JSON `{"Loop": ..., "Frames": [...]}`; each
frame holds 44 numbers (the order of pybullet_envs/deep_mimic/env/humanoid_pose_interpolator.py):

    duration, root position (3), root rotation (w, x, y, z),
    chest (wxyz), neck (wxyz), right hip (wxyz), right knee (angle), right ankle (wxyz),
    right shoulder (wxyz), right elbow (angle), left hip (wxyz), left knee (angle), left ankle (wxyz),
    left shoulder (wxyz), left elbow (angle)

`duration` is the time to the next frame (the last frame's is unused). The world is Y-up, the clips walk
along +x, positions are metres (pybullet loads the URDF with globalScaling 0.25). Every URDF joint frame
has zero rpy, so at rest every link frame is the root frame: x forward, y up, z the body's right. Rest pose:
legs and arms hang straight down, feet flat pointing forward; knees and elbows turn about the link's z axis
(knee angles <= 0, elbow angles >= 0).

The `walker/` clips (0walk_forward, turn_left0/1, turn_right0/1) are humanoid3d clips too: same 44-number
layout, same character (pybullet_data/args/*_humanoid3d_walker_args.txt train one policy on the whole
folder with data/characters/humanoid3d.txt), 30 fps, about 1.2 s of walking each. The four turns are
reserved for independent evaluation: they are written as `eval_turn_*.npz` with
`meta["reserved_for_evaluation"] = true`, and `training_clips()` leaves them out.

Retargeting to SMPL-22 (axes x left, y up, z forward, relative to the T-pose):
  * M maps the humanoid's body axes to SMPL's (x fwd -> z, y up -> y, z right -> -x); W maps the Y-up
    world to the project's Z-up world (x -> x, y -> z, z -> -y), so the clip keeps its recorded facing.
  * A humanoid link k with world rotation G_k gives SMPL joint j the world rotation W G_k M^T O_j, where
    O_j turns the SMPL T-pose segment direction of j (from Anny's skeleton) onto the humanoid's rest one
    (straight down, for thighs, shins, upper arms and forearms; identity elsewhere). Local rotations
    follow from the parents' world rotations.
  * The chest joint is spread over spine1/2/3 as three equal thirds of its rotation (same axis, so the
    product is exactly the chest rotation: the upper body ends where the clip puts it, while the spine
    bends smoothly instead of folding at one vertebra).
  * Neck -> neck; head, collars and toes (SMPL's `*_foot`) stay at rest, and so do the wrists except where
    the clip leans on a hand: the humanoid's hands are 4 cm spheres, Anny's reach ~19 cm past the wrist,
    so there the wrist extends (or flexes, palm up) until the hand lies flat instead of piercing the floor.
  * The root translation is scaled by Anny's leg length over the humanoid's (hip->knee->ankle), so
    strides fit Anny's legs and planted feet do not slide; the humanoid root is the hip centre, so the
    pelvis goes where Anny's hip centre lands on it.
  * Resampled to 30 fps (slerp rotations, lerp positions and 1-DoF angles). Floor: on every frame where
    the humanoid touches its floor (lowest collision shape within 2 cm of it), the lowest vertex of the Anny
    mesh is put on z = 0; the lift is interpolated between such frames (flight phases keep the recorded
    vertical motion) and smoothed (see `floor_lift` for why one constant shift is not enough).

`pybullet`/`pybullet_data` are imported lazily, only to locate the shipped clips: nothing else needs them.
`python -m core.data.deepmimic` regenerates `assets/motions/`.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from core.body.model import Phenotype
from core.body.rotations import axis_angle_to_matrix, matrix_to_axis_angle, quaternion_to_matrix
from core.body.skeleton import INDEX, JOINTS, NUM_JOINTS, PARENTS, SMPL_TO_WORLD
from core.data.motion import FPS, Motion
from core.errors import UserError
from core.paths import ASSETS

MOTIONS_DIR = ASSETS / "motions"
FRAME_SIZE = 44
LICENCE = ("DeepMimic motion data (Peng et al. 2018) as shipped with pybullet in pybullet_data "
           "(Bullet Physics SDK, zlib licence)")

# Name in a frame -> (offset of its first number, 4 for a wxyz quaternion or 1 for an angle).
_LAYOUT: dict[str, tuple[int, int]] = {
    "chest": (8, 4), "neck": (12, 4),
    "right_hip": (16, 4), "right_knee": (20, 1), "right_ankle": (21, 4),
    "right_shoulder": (25, 4), "right_elbow": (29, 1),
    "left_hip": (30, 4), "left_knee": (34, 1), "left_ankle": (35, 4),
    "left_shoulder": (39, 4), "left_elbow": (43, 1),
}
_PARENT_LINK = {"chest": "root", "neck": "chest", **{f"{s}_{j}": p for s in ("left", "right") for j, p in (
    ("hip", "root"), ("knee", f"{s}_hip"), ("ankle", f"{s}_knee"), ("shoulder", "chest"), ("elbow", f"{s}_shoulder"))}}
# The humanoid's joint offsets from humanoid.urdf (parent link frame, metres after globalScaling 0.25).
URDF_SCALE = 0.25
URDF_OFFSETS: dict[str, tuple[float, float, float]] = {
    name: tuple(URDF_SCALE * c for c in xyz) for name, xyz in {
        "chest": (0.0, 0.944604, 0.0), "neck": (0.0, 0.895576, 0.0),
        "right_hip": (0.0, 0.0, 0.339548), "right_knee": (0.0, -1.686184, 0.0), "right_ankle": (0.0, -1.63948, 0.0),
        "right_shoulder": (-0.0962, 0.974, 0.73244), "right_elbow": (0.0, -1.099152, 0.0),
        "left_hip": (0.0, 0.0, -0.339548), "left_knee": (0.0, -1.686184, 0.0), "left_ankle": (0.0, -1.63948, 0.0),
        "left_shoulder": (-0.0962, 0.974, -0.73244), "left_elbow": (0.0, -1.099152, 0.0),
        "right_wrist": (0.0, -1.035788, 0.0), "left_wrist": (0.0, -1.035788, 0.0),
    }.items()
}
HUMANOID_LEG = -(URDF_OFFSETS["left_knee"][1] + URDF_OFFSETS["left_ankle"][1])  # hip -> knee -> ankle, 0.83 m

# Humanoid body axes -> SMPL body axes, and the humanoid's Y-up world -> the project's Z-up world.
M = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
W = SMPL_TO_WORLD.double().numpy()

# SMPL joint -> the humanoid link whose world rotation it takes (the spine is handled apart).
_DRIVEN = {
    **{f"{s}_{j}": f"{s}_{k}" for s in ("left", "right") for j, k in (
        ("hip", "hip"), ("knee", "knee"), ("ankle", "ankle"), ("shoulder", "shoulder"), ("elbow", "elbow"))},
    "neck": "neck",
}
# SMPL joint -> its child, whose T-pose offset is the segment direction turned onto the humanoid's rest one.
_SEGMENT_CHILD = {f"{s}_{j}": f"{s}_{c}" for s in ("left", "right") for j, c in (
    ("hip", "knee"), ("knee", "ankle"), ("shoulder", "elbow"), ("elbow", "wrist"))}
_DOWN = np.array([0.0, -1.0, 0.0])  # the humanoid's rest direction of limbs, in SMPL axes (M @ -y = -y)


@dataclass(frozen=True)
class ClipSpec:
    source: str  # path inside pybullet_data/data/motions
    label: str
    evaluation_only: bool = False


CLIPS: dict[str, ClipSpec] = {
    "walk": ClipSpec("humanoid3d_walk.txt", "walk"),
    "run": ClipSpec("humanoid3d_run.txt", "run"),
    "getup_faceup": ClipSpec("humanoid3d_getup_faceup.txt", "get up from lying on the back"),
    "getup_facedown": ClipSpec("humanoid3d_getup_facedown.txt", "get up from lying face down"),
    "crawl": ClipSpec("humanoid3d_crawl.txt", "crawl"),
    "walker_walk_forward": ClipSpec("walker/0walk_forward.txt", "walk"),
    # Reserved for independent evaluation: never train or tune on these.
    "eval_turn_left0": ClipSpec("walker/turn_left0.txt", "walk turning left", True),
    "eval_turn_left1": ClipSpec("walker/turn_left1.txt", "walk turning left", True),
    "eval_turn_right0": ClipSpec("walker/turn_right0.txt", "walk turning right", True),
    "eval_turn_right1": ClipSpec("walker/turn_right1.txt", "walk turning right", True),
}
EVALUATION_NOTE = "RESERVED FOR INDEPENDENT EVALUATION: never train on this clip or tune anything to it."


# --- parsing ---------------------------------------------------------------------------------------

@dataclass
class DeepMimicClip:
    """One clip as recorded: times (N,) seconds, root_pos (N, 3) Y-up metres, rotations as xyzw quaternions
    (N, 4) per spherical joint and angles (N,) per revolute joint, in the humanoid's own frames."""

    times: np.ndarray
    root_pos: np.ndarray
    root_quat: np.ndarray
    joints: dict[str, np.ndarray]
    loop: str = "none"
    source: str = ""

    @property
    def duration(self) -> float:
        return float(self.times[-1])


def _wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    q = q[..., [1, 2, 3, 0]]
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def parse_clip(path: str | Path) -> DeepMimicClip:
    """Read a DeepMimic humanoid3d motion file (see the module docstring for the layout)."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"DeepMimic clip {path} does not exist.")
    try:
        data = json.loads(path.read_text())
        frames = np.asarray(data["Frames"], dtype=np.float64)
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise UserError(f"{path} is not a DeepMimic motion file (JSON with a 'Frames' list of equal-length "
                        f"number lists): {e}.") from None
    if frames.ndim != 2 or frames.shape[1] != FRAME_SIZE or len(frames) < 2:
        raise UserError(f"{path} has frames of shape {frames.shape}; a DeepMimic humanoid clip needs at least two "
                        f"frames of {FRAME_SIZE} numbers (other characters, e.g. laikago, are not supported).")
    if not np.isfinite(frames).all() or (frames[:-1, 0] < 0).any() or frames[:-1, 0].sum() <= 0:
        raise UserError(f"{path} has non-finite numbers or non-positive frame durations.")
    times = np.concatenate([[0.0], np.cumsum(frames[:-1, 0])])
    joints = {name: (_wxyz_to_xyzw(frames[:, o:o + 4]) if n == 4 else frames[:, o].copy())
              for name, (o, n) in _LAYOUT.items()}
    return DeepMimicClip(times, frames[:, 1:4].copy(), _wxyz_to_xyzw(frames[:, 4:8]), joints,
                         str(data.get("Loop", "none")), str(path))


def _slerp(q0: np.ndarray, q1: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Row-wise slerp of unit quaternions (N, 4) with fractions t (N,), along the shorter arc."""
    dot = np.sum(q0 * q1, axis=-1)
    q1 = np.where(dot[:, None] < 0, -q1, q1)
    dot = np.abs(dot).clip(max=1.0)
    theta = np.arccos(dot)
    small = theta < 1e-6
    s = np.where(small, 1.0, np.sin(theta))
    a = np.where(small, 1.0 - t, np.sin((1.0 - t) * theta) / s)
    b = np.where(small, t, np.sin(t * theta) / s)
    q = a[:, None] * q0 + b[:, None] * q1
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def resample(clip: DeepMimicClip, fps: float = FPS) -> DeepMimicClip:
    """The clip at a fixed frame rate: frames k / fps for k = 0 .. floor(duration * fps)."""
    n = int(math.floor(clip.duration * fps + 1e-6)) + 1
    t = np.arange(n) / fps
    # Interval i with times[i] <= t < times[i+1]; zero-length intervals are never chosen.
    i = np.clip(np.searchsorted(clip.times, t, side="right") - 1, 0, len(clip.times) - 2)
    span = clip.times[i + 1] - clip.times[i]
    f = np.clip((t - clip.times[i]) / np.where(span > 0, span, 1.0), 0.0, 1.0)

    def lerp(x):
        return x[i] + (x[i + 1] - x[i]) * (f[:, None] if x.ndim == 2 else f)

    joints = {k: (_slerp(v[i], v[i + 1], f) if v.ndim == 2 else lerp(v)) for k, v in clip.joints.items()}
    return DeepMimicClip(t, lerp(clip.root_pos), _slerp(clip.root_quat[i], clip.root_quat[i + 1], f), joints,
                         clip.loop, clip.source)


# --- the humanoid's own kinematics -----------------------------------------------------------------

def _rot_z(angle: np.ndarray) -> np.ndarray:
    c, s, z, o = np.cos(angle), np.sin(angle), np.zeros_like(angle), np.ones_like(angle)
    return np.stack([c, -s, z, s, c, z, z, z, o], axis=-1).reshape(*angle.shape, 3, 3)


def _quat_matrix(q: np.ndarray) -> np.ndarray:
    return quaternion_to_matrix(torch.from_numpy(q)).numpy()


# humanoid.urdf's limits of its hinges; a few source frames overstep them by up to 4 degrees (a knee
# bending backwards in getup_facedown), so the angles are clamped to them.
HINGE_LIMITS = {"knee": (-3.14, 0.0), "elbow": (0.0, 3.14)}


def humanoid_link_rotations(clip: DeepMimicClip, clamp: bool = True) -> dict[str, np.ndarray]:
    """(N, 3, 3) world rotation (Y-up world, humanoid axes) of every link: root, chest, neck, limbs.

    With `clamp`, knee and elbow angles are held to the URDF's joint limits (HINGE_LIMITS)."""
    def hinge(name, angle):
        return _rot_z(np.clip(angle, *HINGE_LIMITS[name.split("_")[1]]) if clamp else angle)

    local = {k: (_quat_matrix(v) if v.ndim == 2 else hinge(k, v)) for k, v in clip.joints.items()}
    glob = {"root": _quat_matrix(clip.root_quat)}
    for name in _LAYOUT:  # parents come first in the layout
        glob[name] = glob[_PARENT_LINK[name]] @ local[name]
    return glob


def humanoid_joint_positions(clip: DeepMimicClip, clamp: bool = True) -> dict[str, np.ndarray]:
    """(N, 3) Y-up world position of every humanoid joint (and wrists), from the URDF's offsets."""
    rot = humanoid_link_rotations(clip, clamp)
    pos = {"root": clip.root_pos}
    parents = {**_PARENT_LINK, "left_wrist": "left_elbow", "right_wrist": "right_elbow"}
    for name in (*_LAYOUT, "left_wrist", "right_wrist"):
        p = parents[name]
        pos[name] = pos[p] + rot[p] @ np.asarray(URDF_OFFSETS[name])
    return pos


# The humanoid's collision shapes (humanoid.urdf, scaled): per link, spheres (centre, radius),
# capsules (two end centres, radius) and boxes (centre, half extents), in the link frame.
_S = URDF_SCALE
_SPHERES = {"root": ((0.0, 0.28 * _S, 0.0), 0.36 * _S), "chest": ((0.0, 0.48 * _S, 0.0), 0.44 * _S),
            "neck": ((0.0, 0.70 * _S, 0.0), 0.41 * _S),
            "left_wrist": ((0.0, 0.0, 0.0), 0.16 * _S), "right_wrist": ((0.0, 0.0, 0.0), 0.16 * _S)}
_CAPSULES = {f"{s}_{link}": (((0.0, (c + half) * _S, 0.0), (0.0, (c - half) * _S, 0.0)), r * _S)
             for s in ("left", "right") for link, c, half, r in (
                 ("hip", -0.84, 0.60, 0.22), ("knee", -0.80, 0.62, 0.20), ("shoulder", -0.56, 0.36, 0.18),
                 ("elbow", -0.48, 0.27, 0.16))}
_BOXES = {f"{s}_ankle": ((0.18 * _S, -0.09 * _S, 0.0), (0.354 * _S, 0.11 * _S, 0.18 * _S)) for s in ("left", "right")}


def humanoid_lowest_point(clip: DeepMimicClip) -> np.ndarray:
    """(N,) height (Y-up, metres) of the lowest point of the humanoid's collision shapes in each frame."""
    rot = humanoid_link_rotations(clip)
    rot["left_wrist"], rot["right_wrist"] = rot["left_elbow"], rot["right_elbow"]
    pos = humanoid_joint_positions(clip)
    lows = []
    for link, (c, r) in _SPHERES.items():
        lows.append((pos[link] + rot[link] @ np.asarray(c))[:, 1] - r)
    for link, (ends, r) in _CAPSULES.items():
        lows += [(pos[link] + rot[link] @ np.asarray(e))[:, 1] - r for e in ends]
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], np.float64)
    for link, (c, half) in _BOXES.items():
        pts = np.asarray(c) + corners * np.asarray(half)  # (8, 3) in the link frame
        lows.append((pos[link][:, None] + pts @ rot[link].transpose(0, 2, 1))[..., 1].min(1))
    return np.min(lows, axis=0)


# --- retargeting -------------------------------------------------------------------------------------

def _minimal_rotation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Smallest rotation taking unit vector a onto unit vector b (not opposite)."""
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    v, c = np.cross(a, b), float(np.dot(a, b))
    k = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return np.eye(3) + k + k @ k / (1.0 + c)


def _tpose_directions(offsets: np.ndarray) -> dict[str, np.ndarray]:
    return {j: offsets[INDEX[c]] for j, c in _SEGMENT_CHILD.items()}


def leg_length(offsets: np.ndarray) -> float:
    """Mean hip -> knee -> ankle length of an SMPL-22 skeleton's rest offsets (22, 3)."""
    return float(np.mean([np.linalg.norm(offsets[INDEX[f"{s}_knee"]]) + np.linalg.norm(offsets[INDEX[f"{s}_ankle"]])
                          for s in ("left", "right")]))


def _fractional(rot: np.ndarray, power: float) -> np.ndarray:
    aa = matrix_to_axis_angle(torch.from_numpy(rot))
    return axis_angle_to_matrix(aa * power).numpy()


# The humanoid's hands are 4 cm spheres at the wrists; Anny's reach ~19 cm past the wrist. Where the clip
# leans on a hand, the wrist extends (back of the hand towards the forearm) until the hand lies flat.
HAND_FLAT_BELOW = 0.06  # humanoid wrist-centre height (m) at and below which the hand is flat on the floor
HAND_FREE_ABOVE = 0.14  # ... and above which the wrist stays at rest (linear blend between)
MAX_WRIST_EXTENSION = math.radians(85.0)
MAX_WRIST_FLEXION = math.radians(80.0)


def _flatten_hands(clip: DeepMimicClip, glob: np.ndarray) -> None:
    """Extend the wrists (in place, world rotations `glob`) where the clip puts a hand on the floor."""
    heights = humanoid_joint_positions(clip)
    for side, sign in (("left", 1.0), ("right", -1.0)):
        h = heights[f"{side}_wrist"][:, 1]
        w = np.clip((HAND_FREE_ABOVE - h) / (HAND_FREE_ABOVE - HAND_FLAT_BELOW), 0.0, 1.0)
        elbow = glob[:, INDEX[f"{side}_elbow"]]
        a = elbow @ np.array([sign, 0.0, 0.0])  # forearm (and resting hand) direction, world
        b = elbow @ np.array([0.0, 1.0, 0.0])  # back-of-hand direction (SMPL's T-pose palms face down)
        # Hand direction after extending by t: cos t a + sin t b, horizontal when tan t = -a_z / b_z: the
        # smaller such turn is an extension when the palm faces down, a flexion when it faces up. Only a
        # hand pointing into the floor (a_z < 0) is turned.
        with np.errstate(divide="ignore", invalid="ignore"):
            target = np.arctan(np.nan_to_num(-a[:, 2] / b[:, 2], nan=0.0, posinf=np.pi, neginf=-np.pi))
        target = np.where(a[:, 2] < 0.0, np.clip(target, -MAX_WRIST_FLEXION, MAX_WRIST_EXTENSION), 0.0)
        glob[:, INDEX[f"{side}_wrist"]] = elbow @ _rot_z(sign * w * target)


def retarget(clip: DeepMimicClip, offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """World translation (N, 3, before the floor shift) and rotations (N, 22, 3, 3) on a skeleton with the
    given SMPL-22 rest offsets (22, 3); also returns the translation scale used."""
    offsets = np.asarray(offsets, np.float64)
    n = len(clip.times)
    links = humanoid_link_rotations(clip)
    world = {k: W @ g @ M.T for k, g in links.items()}  # SMPL body axes -> Z-up world
    rest = {j: _minimal_rotation(d, _DOWN) for j, d in _tpose_directions(offsets).items()}

    glob = np.zeros((n, NUM_JOINTS, 3, 3))
    glob[:] = np.eye(3)
    glob[:, 0] = world["root"]
    chest = M @ (links["root"].transpose(0, 2, 1) @ links["chest"]) @ M.T  # local chest rotation, SMPL axes
    third = _fractional(chest, 1.0 / 3.0)
    glob[:, INDEX["spine1"]] = glob[:, 0] @ third
    glob[:, INDEX["spine2"]] = glob[:, INDEX["spine1"]] @ third
    glob[:, INDEX["spine3"]] = glob[:, INDEX["spine2"]] @ third
    for j in JOINTS[1:]:
        if j in _DRIVEN:
            glob[:, INDEX[j]] = world[_DRIVEN[j]] @ rest.get(j, np.eye(3))
        elif not j.startswith("spine"):  # at rest: the same world rotation as the parent
            glob[:, INDEX[j]] = glob[:, PARENTS[INDEX[j]]]
    _flatten_hands(clip, glob)
    local = glob.copy()
    for j in range(1, NUM_JOINTS):
        local[:, j] = glob[:, PARENTS[j]].transpose(0, 2, 1) @ glob[:, j]

    scale = leg_length(offsets) / HUMANOID_LEG
    hip_centre = 0.5 * (offsets[INDEX["left_hip"]] + offsets[INDEX["right_hip"]])
    trans = scale * (clip.root_pos @ W.T) - glob[:, 0] @ hip_centre
    return trans, local, scale


def _lowest_vertex(motion: Motion, phenotype: Phenotype, batch: int = 32) -> np.ndarray:
    """(T,) lowest z of the Anny display mesh in each frame."""
    from core.body.anny_body import anny_body

    body, lows = anny_body(), []
    with torch.no_grad():
        for s in range(0, len(motion), batch):
            pose = motion.pose(slice(s, s + batch))
            lows.append(body.forward(pose, phenotype).vertices[..., 2].min(-1).values.numpy())
    return np.concatenate(lows)


CONTACT_HEIGHT = 0.02  # the humanoid touches the floor when its lowest collision point is this low (m)
FLOOR_SMOOTHING = 3.0  # Gaussian sigma (frames) of the vertical lift, so contact changes do not pop
FLOOR_TOLERANCE = 0.003  # how deep (m) a vertex may still end up below the floor after smoothing


def floor_lift(lowest: np.ndarray, contact: np.ndarray, periodic: bool = False) -> np.ndarray:
    """(T,) vertical shift that rests the body on z = 0 whenever the source character touches its floor.

    `lowest` is the lowest mesh vertex per frame before the shift, `contact` whether the humanoid touches
    the floor then. On contact frames the shift puts the lowest vertex on the floor; between contacts
    (flight, a kicked-up foot) it is interpolated, so the recorded vertical motion survives; then it is
    smoothed (around the cycle when `periodic`), with smooth bumps added wherever smoothing left a vertex
    below the floor. A constant shift cannot do this: Anny's back, hands and feet differ from the humanoid's
    spheres, capsules and boxes by different amounts, so one shift leaves a get-up clip lying 4-10 cm deep
    in the floor or standing that far above it.
    """
    from scipy.ndimage import gaussian_filter1d, maximum_filter1d

    frames = np.arange(len(lowest))
    if not contact.any():  # never touches: a single shift puts the clip's lowest point on the floor
        return np.full(len(lowest), -float(lowest.min()))
    mode = "wrap" if periodic else "nearest"
    need = -lowest  # the least lift that keeps each frame out of the floor
    on = frames[contact]
    if periodic:  # interpolate across the seam too
        n = len(lowest)
        on, values = np.concatenate([on - n, on, on + n]), np.tile(need[contact], 3)
    else:
        values = need[contact]
    lift = gaussian_filter1d(np.interp(frames, on, values), FLOOR_SMOOTHING, mode=mode)
    # Smoothing dips below `need` where the contact changes quickly (a hand lands, a heel strikes):
    # add smooth bumps over those frames until nothing is deeper than a few millimetres.
    width = 2 * int(round(2 * FLOOR_SMOOTHING)) + 1
    for _ in range(8):
        deficit = np.maximum(need - lift, 0.0)
        if deficit.max() <= FLOOR_TOLERANCE:
            break
        lift = lift + gaussian_filter1d(maximum_filter1d(deficit, width, mode=mode), FLOOR_SMOOTHING, mode=mode)
    return lift


def import_clip(path: str | Path, fps: float = FPS, phenotype: Phenotype = Phenotype(),
                meta: dict | None = None) -> Motion:
    """A DeepMimic humanoid clip as an SMPL-22 Motion at `fps`, sized to Anny's `phenotype`, resting on z = 0.

    `meta` entries are added to (and override) the motion's own `meta` (source, licence, retarget notes).
    """
    from core.body.anny_body import anny_body

    raw = parse_clip(path)
    clip = resample(raw, fps)
    offsets = anny_body().skeleton(phenotype).offsets.double().numpy()
    trans, local, scale = retarget(clip, offsets)
    motion = Motion.from_matrices(trans, local, fps=fps)
    contact = humanoid_lowest_point(clip) <= CONTACT_HEIGHT
    before = _lowest_vertex(motion, phenotype)
    lift = floor_lift(before, contact, periodic=raw.loop == "wrap")
    motion.trans[:, 2] += lift.astype(np.float32)
    lows = before + lift
    motion.meta = {
        "source": Path(path).name,
        "licence": LICENCE,
        "fps": fps,
        "source_fps": round(1.0 / float(np.median(np.diff(raw.times))), 3),
        "source_frames": len(raw.times),
        "loop": raw.loop,
        "character": "pybullet_data/humanoid/humanoid.urdf (globalScaling 0.25)",
        "body": phenotype.as_meta(),
        "retarget": {
            "translation_scale": round(scale, 5),
            "scale_rule": "Anny hip-knee-ankle length / humanoid hip-knee-ankle length",
            "floor": (f"per-frame vertical lift: the lowest Anny display-mesh vertex on z = 0 on frames where the "
                      f"humanoid's lowest collision point is <= {CONTACT_HEIGHT} m, interpolated between them, "
                      f"Gaussian-smoothed (sigma {FLOOR_SMOOTHING} frames)"),
            "floor_lift_m": [round(float(lift.min()), 4), round(float(lift.max()), 4)],
            "lowest_vertex_m": [round(float(lows.min()), 4), round(float(lows.max()), 4)],
            "spine": "chest rotation split into equal thirds over spine1, spine2, spine3",
            "rest_offsets": "thighs, shins, upper arms, forearms: SMPL T-pose segment turned onto the humanoid's "
                            "straight-down rest direction",
            "at_rest": ["head", "left_collar", "right_collar", "left_foot", "right_foot"],
            "wrists": (f"at rest, except that a hand the clip leans on (humanoid wrist centre below "
                       f"{HAND_FREE_ABOVE} m, fully below {HAND_FLAT_BELOW} m) is turned flat onto the floor"),
            "facing": "as recorded: the humanoid's +x (Y-up world) is the project's +x, its +z is -y",
        },
        **(meta or {}),
    }
    return motion


def pybullet_motions_dir() -> Path:
    """pybullet_data's `data/motions` folder (needs the optional `pybullet` package: pip install 'scenemotion[mocap]')."""
    try:
        import pybullet_data
    except ImportError:
        raise UserError("importing DeepMimic clips needs pybullet: pip install pybullet "
                        "(or the project's 'mocap' extra).") from None
    path = Path(pybullet_data.getDataPath()) / "data" / "motions"
    if not path.is_dir():
        raise UserError(f"pybullet is installed but {path} is missing; reinstall pybullet.")
    return path


def import_all(out_dir: str | Path = MOTIONS_DIR, names: list[str] | None = None) -> list[Path]:
    """Retarget the shipped clips (all of CLIPS, or `names`) and write `<name>.npz` files; returns their paths."""
    src_dir, out_dir = pybullet_motions_dir(), Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    unknown = sorted(set(names or ()) - set(CLIPS))
    if unknown:
        raise UserError(f"unknown DeepMimic clip name(s) {', '.join(unknown)}; choose from {', '.join(CLIPS)}.")
    written = []
    for name in names or list(CLIPS):
        spec = CLIPS[name]
        extra = {"source": f"pybullet_data/data/motions/{spec.source}", "name": name, "label": spec.label,
                 "split": "evaluation" if spec.evaluation_only else "train",
                 "reserved_for_evaluation": spec.evaluation_only}
        if spec.evaluation_only:
            extra["note"] = EVALUATION_NOTE
        motion = import_clip(src_dir / spec.source, meta=extra)
        path = out_dir / f"{name}.npz"
        motion.save(path)
        written.append(path)
    return written


def training_clips(directory: str | Path = MOTIONS_DIR) -> list[Path]:
    """The shipped clips one may train on (every npz not reserved for evaluation)."""
    return sorted(p for p in Path(directory).glob("*.npz") if not p.name.startswith("eval_"))


def unrolled(motion: Motion, seconds: float) -> Motion:
    """A wrapping clip (one gait cycle) repeated for at least `seconds`, each cycle starting where and
    facing how the last one would have gone on (its last step extrapolated), so it walks on."""
    from scipy.spatial.transform import Rotation

    def heading(rotvecs: np.ndarray) -> np.ndarray:  # SMPL's forward axis on the floor
        fwd = Rotation.from_rotvec(rotvecs.astype(np.float64)).as_matrix()[:, :2, 2]
        return np.arctan2(fwd[:, 1], fwd[:, 0])

    h = heading(motion.rotations[:, 0])
    spin = Rotation.from_rotvec([0.0, 0.0, 2 * h[-1] - h[-2] - h[0]])  # cycle start -> one step past its end
    trans, rot = [motion.trans.astype(np.float64)], [motion.rotations.astype(np.float64)]
    while len(trans) * len(motion) / motion.fps < seconds:
        t, r = trans[-1], rot[-1].copy()
        nxt = spin.apply(t - t[0]) + 2 * t[-1] - t[-2]
        nxt[:, 2] = t[:, 2]
        r[:, 0] = (spin * Rotation.from_rotvec(r[:, 0])).as_rotvec()
        trans.append(nxt)
        rot.append(r)
    return Motion(np.concatenate(trans), np.concatenate(rot), motion.fps, None, {**motion.meta, "unrolled": seconds})


def labelled_getup(motion: Motion, action: str = "lie") -> Motion:
    """A get-up clip with per-frame actions: `action` until the pelvis is at standing height, then stand."""
    from core.body.anny_body import anny_body

    standing = motion.trans[:, 2] >= anny_body().standing_pelvis_height(motion.phenotype) - 0.05
    up = int(np.argmax(standing)) if standing.any() else len(motion)
    actions = np.array([action] * up + ["stand"] * (len(motion) - up))
    return Motion(motion.trans, motion.rotations, motion.fps, actions, motion.meta)


# The walks that loop: the four turns end in another pose than they start in, so unrolled they would jump.
REFERENCE_WALKS = ("walk", "walker_walk_forward")
REFERENCE_GETUPS = ("getup_faceup", "getup_facedown")


def reference_clips(directory: str | Path = MOTIONS_DIR, seconds: float = 6.0) -> dict[str, Motion]:
    """The real clips as a reference for the motion-quality report: the walks unrolled to `seconds`,
    the get-ups labelled lie -> stand."""
    from core.data.motion import load_motion

    out = {name: unrolled(load_motion(Path(directory) / f"{name}.npz"), seconds) for name in REFERENCE_WALKS}
    out.update({name: labelled_getup(load_motion(Path(directory) / f"{name}.npz")) for name in REFERENCE_GETUPS})
    return out


def main() -> None:
    import os

    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    torch.set_num_threads(2)
    for path in import_all():
        print(path)


if __name__ == "__main__":
    main()
