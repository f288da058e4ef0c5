"""Analytic two-bone leg IK on SMPL-22, vectorised over frames (numpy, float64).

The generators plant feet by construction: they say where each ankle is and how each foot is
oriented, and this module returns the hip, knee and ankle local rotations that put them there.
The knee bends towards a given forward direction; twist is fixed by keeping each segment's rest
forward axis (SMPL +z) in the bend plane, so the knee acts as a hinge.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from core.body.skeleton import INDEX, Skeleton, standing_root

_EPS = 1e-9


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), _EPS)


def _orthogonal_part(v: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Unit component of v orthogonal to the unit `axis`."""
    return _unit(v - np.sum(v * axis, axis=-1, keepdims=True) * axis)


def frame_of(primary: np.ndarray, secondary: np.ndarray) -> np.ndarray:
    """(..., 3, 3) orthonormal frame whose columns are primary, secondary (made orthogonal), their cross."""
    u = _unit(primary)
    v = _orthogonal_part(secondary, u)
    return np.stack([u, v, np.cross(u, v)], axis=-1)


def align(rest_dir: np.ndarray, rest_fwd: np.ndarray, dir_: np.ndarray, fwd: np.ndarray) -> np.ndarray:
    """Rotation taking the rest (direction, forward) pair onto the target pair (direction exactly)."""
    return frame_of(dir_, fwd) @ np.swapaxes(frame_of(rest_dir, rest_fwd), -1, -2)


@dataclass(frozen=True)
class Leg:
    """Indices and rest offsets of one leg of a skeleton."""

    hip: int
    knee: int
    ankle: int
    foot: int
    hip_offset: np.ndarray  # pelvis -> hip, SMPL body axes
    thigh: np.ndarray  # hip -> knee
    shin: np.ndarray  # knee -> ankle
    toe: np.ndarray  # ankle -> foot (toe) joint

    @classmethod
    def of(cls, skeleton: Skeleton, side: str) -> "Leg":
        idx = [INDEX[f"{side}_{j}"] for j in ("hip", "knee", "ankle", "foot")]
        off = skeleton.offsets.double().numpy()
        return cls(*idx, *(off[i] for i in idx))


_FWD = np.array([0.0, 0.0, 1.0])  # SMPL body forward


def swing(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N, 3, 3) the smallest rotations taking unit directions a (N, 3) onto b (N, 3)."""
    axis = np.cross(a, b)
    sin, cos = np.linalg.norm(axis, axis=-1), np.sum(a * b, axis=-1)
    k = axis / np.maximum(sin, _EPS)[:, None]
    kx = np.zeros((len(a), 3, 3))
    kx[:, 0, 1], kx[:, 0, 2], kx[:, 1, 2] = -k[:, 2], k[:, 1], -k[:, 0]
    kx -= np.swapaxes(kx, -1, -2)
    return np.eye(3) + sin[:, None, None] * kx + (1 - cos)[:, None, None] * (kx @ kx)


def leg_ik(leg: Leg, root: np.ndarray, trans: np.ndarray, ankle: np.ndarray, foot: np.ndarray,
           forward: np.ndarray, keep: tuple[np.ndarray, np.ndarray] | None = None
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Local rotations (hip, knee, ankle), each (N, 3, 3), for world targets.

    root: (N,3,3) pelvis global rotation (the hip's parent); trans: (N,3) pelvis position;
    ankle: (N,3) ankle target; foot: (N,3,3) desired global rotation of the ankle joint;
    forward: (N,3) world direction the knee points to. Unreachable targets are approached as
    closely as the leg allows (fully stretched towards them). With `keep` (the hip's and knee's
    current local rotations), thigh and shin swing from where they are and keep their twist, so a
    leg whose targets are where it already is comes back unchanged; without, both are built from rest
    with the knee as a hinge.
    """
    l1, l2 = np.linalg.norm(leg.thigh), np.linalg.norm(leg.shin)
    hip = trans + root @ leg.hip_offset
    d_vec = ankle - hip
    d = np.clip(np.linalg.norm(d_vec, axis=-1), abs(l1 - l2) + 1e-4, l1 + l2 - 1e-4)
    d_hat = _unit(d_vec)
    bend = _orthogonal_part(forward, d_hat)
    cos_a = np.clip((l1 ** 2 + d ** 2 - l2 ** 2) / (2 * l1 * d), -1.0, 1.0)
    knee = hip + l1 * (cos_a[:, None] * d_hat + np.sqrt(1 - cos_a ** 2)[:, None] * bend)
    reach = hip + d[:, None] * d_hat  # the ankle where the leg can put it
    thigh, shin = _unit(knee - hip), _unit(reach - knee)
    root_t = np.swapaxes(root, -1, -2)
    if keep is not None:
        g_hip = root @ keep[0]
        g_hip = swing(_unit(g_hip @ leg.thigh), thigh) @ g_hip
        g_knee = g_hip @ keep[1]
        g_knee = swing(_unit(g_knee @ leg.shin), shin) @ g_knee
        return root_t @ g_hip, np.swapaxes(g_hip, -1, -2) @ g_knee, np.swapaxes(g_knee, -1, -2) @ foot
    # The knee's hinge axis (the body's left, at rest) is normal to the bend plane. Each segment's front
    # is its direction crossed with that axis: well defined even when a thigh points straight ahead
    # (sitting, squatting), where "forward minus its thigh component" would vanish and flip.
    hinge = _unit(np.cross(bend, d_hat))
    r_hip = align(leg.thigh, _FWD, (root_t @ thigh[..., None])[..., 0],
                  (root_t @ np.cross(thigh, hinge)[..., None])[..., 0])
    g_hip = root @ r_hip
    g_hip_t = np.swapaxes(g_hip, -1, -2)
    r_knee = align(leg.shin, _FWD, (g_hip_t @ shin[..., None])[..., 0],
                   (g_hip_t @ np.cross(shin, hinge)[..., None])[..., 0])
    g_knee = g_hip @ r_knee
    r_ankle = np.swapaxes(g_knee, -1, -2) @ foot
    return r_hip, r_knee, r_ankle


KNEE_FRONT = 0.05  # m towards the pelvis's front added to the knee's offset from the hip-ankle line (see knee_bend)


def knee_bend(joints: np.ndarray, leg: Leg, front: np.ndarray) -> np.ndarray:
    """(N, 3) the way a re-solved knee bends: as it did (a leg whose target stays put comes back as it was),
    a nearly straight one towards the pelvis's `front` (N, 3), and never by a switch between the two: a
    knee a centimetre off the hip-ankle line bent along that centimetre's direction, sideways as often as
    not, and jumped 15-20 cm in a frame when the next frame's went the other way. joints: (N, 22, 3)."""
    line = _unit(joints[:, leg.ankle] - joints[:, leg.hip])
    knee = joints[:, leg.knee] - joints[:, leg.hip] + KNEE_FRONT * front
    return knee - np.sum(knee * line, axis=1, keepdims=True) * line  # off the hip-ankle line


def turn_towards(g: np.ndarray, local: np.ndarray, goal: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """Rotate frames g (N, 3, 3) so g @ local points along goal (N, 3), by `weight` (N,) of the way."""
    a = g @ local
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    b = goal / np.maximum(np.linalg.norm(goal, axis=1, keepdims=True), 1e-9)
    axis = np.cross(a, b)
    sin = np.linalg.norm(axis, axis=1)
    angle = np.arctan2(sin, np.sum(a * b, axis=1)) * weight
    rotvec = axis / np.maximum(sin, 1e-9)[:, None] * angle[:, None]
    return Rotation.from_rotvec(rotvec).as_matrix() @ g


def levelled(g: np.ndarray, local: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """Roll frames g (N, 3, 3) about the direction g @ local points along until their x axis is level, by
    `weight` (N,) of the way: a foot (x its side to side, `local` its ankle-to-ball) standing flat on its sole,
    not on an edge."""
    f = _unit(g @ local)
    x = _orthogonal_part(g[:, :, 0], f)
    level = np.cross(np.array([0.0, 0.0, 1.0]), f)
    level = _unit(level * np.sign(np.sum(level * x, axis=1, keepdims=True) + 1e-12))
    angle = np.arctan2(np.sum(np.cross(x, level) * f, axis=1), np.sum(x * level, axis=1)) * weight
    return Rotation.from_rotvec(f * angle[:, None]).as_matrix() @ g


def kept_above(origin: np.ndarray, g: np.ndarray, offset: np.ndarray, floor: float | np.ndarray
               ) -> np.ndarray:
    """Joint rotations g (N, 3, 3), each pitched up just enough to keep the point `offset` away from the
    joint (at the (N, 3) `origin`) at height `floor` (a number or (N,)) or above: a foot's ball over its
    ankle, its toes' tip over its ball. The network points a foot it stands on toes down as often as not, and with the ankle on
    the floor its ball went 3-6 cm into it, which the push-out and bend-out then took out by lifting the
    body and bending the leg, off its pin."""
    point = g @ offset
    length = float(np.linalg.norm(offset))
    floor = np.broadcast_to(np.asarray(floor, np.float64), origin[:, 2].shape)
    low = point[:, 2] < floor - origin[:, 2]
    if not low.any():
        return g
    z = np.clip(floor[low] - origin[low, 2], -length, length)
    flat = point[low, :2] / np.maximum(np.linalg.norm(point[low, :2], axis=1, keepdims=True), 1e-9)
    goal = np.column_stack([flat * np.sqrt(length ** 2 - z ** 2)[:, None], z])
    out = g.copy()
    out[low] = turn_towards(g[low], offset, goal, np.ones(int(low.sum())))
    return out


def flat_ankle_height(skeleton: Skeleton, pelvis_height: float) -> float:
    """Height of an ankle joint when an upright body with its pelvis at `pelvis_height` stands flat."""
    off = skeleton.offsets.double().numpy()
    return float(pelvis_height + off[[INDEX["left_hip"], INDEX["left_knee"], INDEX["left_ankle"]]].sum(0)[1])


def plant_feet(rot: np.ndarray, trans: np.ndarray, feet: dict, skeleton: Skeleton, ankle_height: float,
               heading: float = 0.0, lift: np.ndarray | None = None) -> None:
    """Solve both legs of (N, 22, 3, 3) `rot` in place so the ankles stand flat, facing `heading`, at the
    world `feet` positions (side -> (x, y)), raised by `lift` (N,) metres where given."""
    n = len(trans)
    flat = standing_root(torch.full((n,), heading, dtype=torch.float64)).numpy()
    fwd = np.tile([np.cos(heading), np.sin(heading), 0.0], (n, 1))
    for side in ("left", "right"):
        leg = Leg.of(skeleton, side)
        target = np.tile([*feet[side], ankle_height], (n, 1))
        if lift is not None:
            target[:, 2] += lift
        rot[:, leg.hip], rot[:, leg.knee], rot[:, leg.ankle] = leg_ik(leg, rot[:, 0], trans, target, flat, fwd)
