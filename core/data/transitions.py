"""Procedural transitions between standing and sitting, squatting or lying, with feet planted.

Each transition is a timed blend between two static poses (core.data.static_poses): local
rotations and the root slerp with an ease-in/out, the pelvis follows a curve that leans the trunk
forward before it lowers (as people do to keep balance), and while the feet should stay on the
floor the legs are re-solved every frame by the leg IK, so stance feet do not slide at all.
The reverse transitions (standing up, getting up) play the same construction backwards.

Canonical frame: the person ends (sitting/squatting/lying) with the pelvis over (0, 0) facing +x;
a seat or bed lies behind, towards -x.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from core.body.anny_body import anny_body
from core.body.skeleton import INDEX
from core.data.legik import flat_ankle_height, plant_feet
from core.data.motion import FPS, Motion
from core.data.static_poses import (StaticPose, sample_lie, sample_sit, sample_squat, sample_stand, settle)


# Seconds each blend takes. Measured from the last upright frame to the whole body at rest, sitting down
# takes about half its blend (the pelvis moves over the floor first), lying down the sit plus the lie.
SIT_SECONDS = (2.0, 3.2)
SQUAT_SECONDS = (1.8, 2.8)
LIE_SECONDS = (2.4, 3.2)  # from sitting on the bed's edge to lying
REST_SECONDS = (0.3, 0.7)  # at rest in the pose before the motion ends (or, reversed, before getting up)
LIE_SIDES = ("back", "left_side", "right_side")  # rolling onto the front would need a keyframe of its own


def _smooth(u: np.ndarray) -> np.ndarray:
    return u * u * (3 - 2 * u)


def _slerp(a: np.ndarray, b: np.ndarray, u: np.ndarray) -> np.ndarray:
    """(J,3,3) a, b and (N,) weights -> (N,J,3,3), per-joint shortest-arc interpolation."""
    delta = Rotation.from_matrix(np.swapaxes(a, -1, -2) @ b).as_rotvec()  # (J, 3)
    step = Rotation.from_rotvec((u[:, None, None] * delta[None]).reshape(-1, 3)).as_matrix()
    return a[None] @ step.reshape(len(u), len(a), 3, 3)


def _stand_matching(feet: dict, rng: np.random.Generator) -> tuple[StaticPose, np.ndarray]:
    """A standing pose whose feet are where the given (pelvis-relative, +x facing) feet are."""
    stand = sample_stand(rng)
    cx = (feet["left"][0] + feet["right"][0]) / 2 - 0.04  # stand just behind the toes' line
    return stand, np.array([cx, 0.0])


def _blend(start: StaticPose, start_xy: np.ndarray, end: StaticPose, end_xy: np.ndarray, duration: float,
           fps: float, feet: dict | None, lean: float) -> tuple[np.ndarray, np.ndarray]:
    """trans (N,3) and rotations (N,22,3,3) from `start` to `end` (both resting on their supports)."""
    n = max(int(round(duration * fps)), 2)
    u = _smooth(np.linspace(0.0, 1.0, n))
    rot = _slerp(start.rotations, end.rotations, u)
    z0 = start.support_height + start.pelvis_height
    z1 = end.support_height + end.pelvis_height
    # The pelvis travels horizontally first and descends later (and the reverse going up), while the
    # trunk leans forward in the middle of the movement.
    xy = start_xy + (end_xy - start_xy) * _smooth(np.clip(u * 1.3, 0, 1))[:, None]
    z = z0 + (z1 - z0) * _smooth(np.clip(u * 1.2 - 0.2, 0, 1))
    bump = Rotation.from_rotvec(np.outer(lean * np.sin(np.pi * u), [1.0, 0.0, 0.0])).as_matrix()
    rot[:, 0] = rot[:, 0] @ bump
    trans = np.column_stack([xy, z])
    if feet is not None:
        _plant(rot, trans, feet)
    return trans, rot


def _rest(trans: np.ndarray, rot: np.ndarray, rng: np.random.Generator, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """The last pose held for a moment."""
    n = int(round(rng.uniform(*REST_SECONDS) * fps))
    return np.concatenate([trans, np.repeat(trans[-1:], n, 0)]), np.concatenate([rot, np.repeat(rot[-1:], n, 0)])


def _plant(rot: np.ndarray, trans: np.ndarray, feet: dict, lift: np.ndarray | None = None) -> None:
    """Re-solve both legs every frame so the ankles stay flat at the world `feet` positions, raised
    by `lift` (N,) metres where given (a foot leaving the floor straight up)."""
    skel = anny_body().skeleton()
    plant_feet(rot, trans, feet, skel, flat_ankle_height(skel, anny_body().standing_pelvis_height()), lift=lift)


LEG_JOINTS = [INDEX[f"{s}_{j}"] for s in ("left", "right") for j in ("hip", "knee", "ankle")]


def _lift_feet_first(rot: np.ndarray, trans: np.ndarray, feet: dict, share: float = 0.3, height: float = 0.12) -> None:
    """Feet leave the floor vertically over the first `share` of the frames, then the legs swing on.

    Without this, legs slerping from the floor towards a bed sweep the feet along the floor.
    """
    n = len(trans)
    k = max(int(share * n), 2)
    up = _smooth(np.linspace(0, 1, k))
    target = rot[-1, LEG_JOINTS].copy()
    head = rot[:k].copy()
    _plant(head, trans[:k], feet, lift=height * up)
    rot[:k, LEG_JOINTS] = head[:, LEG_JOINTS]
    w = _smooth(np.linspace(0, 1, n - k + 1))[1:]
    for i, j in enumerate(LEG_JOINTS):
        rot[k:, j] = _slerp(head[-1, j][None], target[i][None], w)[:, 0]


def _motion(trans, rot, fps, action_from: str, action_to: str, meta: dict) -> Motion:
    n = len(trans)
    actions = np.where(np.arange(n) < n // 2, action_from, action_to)
    return Motion.from_matrices(trans, rot, fps=fps, actions=actions, meta=meta)


def sit_down(rng: np.random.Generator, seat: float | None = None, fps: float = FPS, rest: bool = True) -> Motion:
    """Stand in front of a seat (facing away from it) and sit down on it (and rest there a moment)."""
    sit = sample_sit(rng, seat, legs=("together", "apart"))
    feet = sit.params["feet"]
    stand, stand_xy = _stand_matching(feet, rng)
    settle([sit, stand])
    trans, rot = _blend(stand, stand_xy, sit, np.zeros(2), rng.uniform(*SIT_SECONDS), fps, feet,
                        lean=np.radians(rng.uniform(25, 40)))
    if rest:
        trans, rot = _rest(trans, rot, rng, fps)
    return _motion(trans, rot, fps, "stand", "sit", {"generator": "sit_down", **_plain(sit.params), "feet": feet})


def squat_down(rng: np.random.Generator, fps: float = FPS) -> Motion:
    squat = sample_squat(rng)
    feet = squat.params["feet"]
    stand, stand_xy = _stand_matching(feet, rng)
    stand_xy = np.array([stand_xy[0], 0.0])
    settle([squat, stand])
    trans, rot = _rest(*_blend(stand, stand_xy, squat, np.zeros(2), rng.uniform(*SQUAT_SECONDS), fps, feet,
                               lean=np.radians(rng.uniform(5, 15))), rng, fps)
    return _motion(trans, rot, fps, "stand", "squat", {"generator": "squat_down", **_plain(squat.params)})


def lie_down(rng: np.random.Generator, bed: float | None = None, fps: float = FPS) -> Motion:
    """Sit down on the edge of a bed, then lie back along it (on the back or on a side) and lift the
    legs onto it."""
    bed = float(bed if bed is not None else rng.uniform(0.45, 0.6))
    first = sit_down(rng, bed, fps, rest=False)
    edge = StaticPose("sit", first.pose([-1]).rotations[0].double().numpy(), bed)
    edge.pelvis_height = float(first.trans[-1, 2] - bed)
    lie = sample_lie(rng, bed, sides=LIE_SIDES)
    # Lie along the bed (the y axis): turn the canonical +x-lying pose by 90 degrees.
    turn = rng.choice([-1.0, 1.0]) * np.pi / 2
    lie.rotations[0] = Rotation.from_rotvec([0.0, 0.0, turn]).as_matrix() @ lie.rotations[0]
    settle([lie])
    # Halfway, the person is reclining on an elbow with the legs coming up: a keyframe that keeps the
    # root from slerping through a sideways somersault.
    mid = StaticPose("lie", _slerp(edge.rotations, lie.rotations, np.array([0.5]))[0], bed)
    mid.rotations[0] = (Rotation.from_rotvec([0.0, 0.0, turn / 2]).as_matrix() @ edge.rotations[0]
                        @ Rotation.from_rotvec([np.radians(-50), 0.0, 0.0]).as_matrix())
    mid.pelvis_height = (edge.pelvis_height + lie.pelvis_height) / 2
    duration = rng.uniform(*LIE_SECONDS)
    # The legs' swing up onto the bed is the longer half: the feet travel furthest then (in an even split
    # they swung at 3.5-5.5 m/s, faster than anyone lies down).
    t1, r1 = _blend(edge, np.zeros(2), mid, np.array([-0.2, 0.0]), 0.4 * duration, fps, None, lean=0.0)
    _lift_feet_first(r1, t1, first.meta["feet"])
    t2, r2 = _rest(*_blend(mid, np.array([-0.2, 0.0]), lie, np.array([-0.45, 0.0]), 0.6 * duration, fps, None,
                           lean=0.0), rng, fps)
    whole = np.concatenate([first.pose().trans.double().numpy(), t1[1:], t2[1:]])
    rots = np.concatenate([first.pose().rotations.double().numpy(), r1[1:], r2[1:]])
    actions = np.concatenate([first.actions, np.full(len(t1) + len(t2) - 2, "lie")])
    return Motion.from_matrices(whole, rots, fps=fps, actions=actions,
                                meta={"generator": "lie_down", "bed": bed, **_plain(lie.params)})


def reverse(m: Motion, generator: str) -> Motion:
    """The same movement played backwards (standing up from a seat, getting up from a bed)."""
    actions = None if m.actions is None else m.actions[::-1].copy()
    return Motion(m.trans[::-1].copy(), m.rotations[::-1].copy(), m.fps, actions, {**m.meta, "generator": generator})


def stand_up(rng: np.random.Generator, seat: float | None = None, fps: float = FPS) -> Motion:
    return reverse(sit_down(rng, seat, fps), "stand_up")


def get_up(rng: np.random.Generator, bed: float | None = None, fps: float = FPS) -> Motion:
    return reverse(lie_down(rng, bed, fps), "get_up")


def rise(rng: np.random.Generator, fps: float = FPS) -> Motion:
    return reverse(squat_down(rng, fps), "rise")


def _plain(params: dict) -> dict:
    return {k: v for k, v in params.items() if k != "feet"}


TRANSITIONS = {"stand->sit": sit_down, "sit->stand": stand_up, "stand->lie": lie_down, "lie->stand": get_up,
               "stand->squat": squat_down, "squat->stand": rise}
