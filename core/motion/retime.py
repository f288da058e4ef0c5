"""Taking the rush out of the network's timing.

The motion CVAE often does the right thing too fast: it gets up from a bed in half a second, drops onto a
seat in a third of one, swings the legs off a mattress at up to 5 m/s at the foot. No clean-up of the poses
can slow a movement down; giving it more time can. Where the body moves faster than a person does (any
joint faster than LIMB_SPEED, the pelvis up or down faster than RISE_SPEED, the trunk tipping faster than
TILT_SPEED, a body lying back travelling faster than SLIDE_SPEED), those frames are spread over more time,
easing in and out over PACE_SMOOTH: the motion is resampled along its own course, so the poses, the
pelvis's track, the predicted contacts and both end frames (the anchors) stay the network's, and only the
timing changes. The motion gets longer by what the slowing adds; where nothing rushes it is returned as it
is. The clean-up (core.motion.postopt) retimes its own result again, judging the joints' speed alone.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import torch
from scipy.ndimage import gaussian_filter1d, maximum_filter1d
from scipy.spatial.transform import Rotation

from core.body.anny_body import anny_body
from core.body.skeleton import INDEX
from core.data.motion import Motion
from core.metrics.physical import joints_of

LIMB_SPEED = 4.0  # m/s: a foot swinging through a brisk step reaches 3.5-3.8 m/s (the real walks); a pop is 4.5
RISE_SPEED = 1.0  # m/s the pelvis rises or sinks at, sitting down or getting up (a fall is 2; the real get-ups 1.1-1.6)
TILT_SPEED = math.radians(180.0)  # rad/s the trunk tips at, sitting up from lying (the real get-ups: up to 260-290)
# m/s the pelvis travels over the floor at while the trunk lies back (past LYING degrees from upright, easing in
# from SITTING): a body sitting up on a bed slid off it at 0.75 m/s, its get-up over in a second.
SLIDE_SPEED = 0.25
SITTING, LYING = math.radians(30.0), math.radians(60.0)
PACE_SMOOTH = 0.2  # s: sigma over which the slowing eases in and out (no visible change of pace)


def _pace(motion: Motion, limbs_only: bool) -> np.ndarray:
    """(T-1,) how many frames each of the motion's frame steps needs (1 where it is quick enough)."""
    fps = motion.fps
    joints = joints_of(motion, anny_body().skeleton(motion.phenotype))
    limbs = np.linalg.norm(np.diff(joints, axis=0), axis=-1).max(1) * fps / LIMB_SPEED
    if limbs_only:
        return _eased(np.maximum(limbs, 1.0), fps)
    rise = np.abs(np.diff(motion.trans[:, 2].astype(np.float64))) * fps / RISE_SPEED
    trunk = joints[:, INDEX["neck"]] - joints[:, INDEX["pelvis"]]
    trunk /= np.linalg.norm(trunk, axis=1, keepdims=True)
    tilt = np.arccos(np.clip(np.sum(trunk[1:] * trunk[:-1], axis=1), -1.0, 1.0)) * fps / TILT_SPEED
    lean = np.arccos(np.clip(trunk[:, 2], -1.0, 1.0))
    lying = np.clip((np.maximum(lean[1:], lean[:-1]) - SITTING) / (LYING - SITTING), 0.0, 1.0)
    travel = np.linalg.norm(np.diff(motion.trans[:, :2].astype(np.float64), axis=0), axis=1)
    slide = lying * travel * fps / SLIDE_SPEED
    return _eased(np.maximum.reduce([np.ones(len(limbs)), limbs, rise, tilt, slide]), fps)


def _eased(need: np.ndarray, fps: float) -> np.ndarray:
    """The per-step `need` eased in and out over PACE_SMOOTH: the widest need over the smoothing's reach first,
    so the smoothing widens a peak rather than lowering it."""
    sigma = PACE_SMOOTH * fps
    return np.maximum(gaussian_filter1d(maximum_filter1d(need, int(2 * sigma) + 1), sigma), 1.0)


def _slerp(rotvecs: np.ndarray, i: np.ndarray, f: np.ndarray) -> np.ndarray:
    """(N, J, 3) rotations a fraction f (N,) of the way from frames i to i + 1 of (T, J, 3) axis-angles."""
    a = Rotation.from_rotvec(rotvecs[i].reshape(-1, 3).astype(np.float64))
    b = Rotation.from_rotvec(rotvecs[i + 1].reshape(-1, 3).astype(np.float64))
    step = (a.inv() * b).as_rotvec() * np.repeat(f, rotvecs.shape[1])[:, None]
    return (a * Rotation.from_rotvec(step)).as_rotvec().reshape(len(i), -1, 3)


def _resample(motion: Motion, times: np.ndarray) -> Motion:
    """The motion at fractional frame `times` (ascending, from 0 to len - 1)."""
    i = np.minimum(np.floor(times).astype(int), len(motion) - 2)
    f = times - i
    trans = (1 - f)[:, None] * motion.trans[i] + f[:, None] * motion.trans[i + 1]
    rotations = _slerp(motion.rotations, i, f)
    rotations[[0, -1]] = motion.rotations[[0, -1]]  # the anchors, to the bit
    trans[[0, -1]] = motion.trans[[0, -1]]
    contacts = None
    if motion.contacts is not None:
        contacts = (1 - f)[:, None] * motion.contacts[i] + f[:, None] * motion.contacts[i + 1]
    actions = None if motion.actions is None else np.asarray(motion.actions)[np.rint(times).astype(int)]
    return replace(motion, trans=trans, rotations=rotations, contacts=contacts, actions=actions)


def retime(motion: Motion, passes: int = 2, limbs_only: bool = False) -> Motion:
    """`motion` slowed down wherever it moves faster than a person (module doc); a few `passes`, as the
    smoothing of one leaves a little of a sharp peak. Each pass's clock is read back onto the original's, so
    the frames are interpolated once, from the given ones. `limbs_only` judges the joints' speed alone: the
    clean-up's pops (a foot planted and let go, swung to its next pin) in a motion whose pelvis and trunk
    were timed already."""
    if len(motion) < 3:
        return motion
    out, times = motion, np.arange(len(motion), dtype=np.float64)
    for _ in range(passes):
        pace = _pace(out, limbs_only)
        if pace.max() <= 1.0 + 1e-6:
            break
        clock = np.concatenate([[0.0], np.cumsum(pace)])  # each frame's time in the slowed motion
        frames = int(round(clock[-1])) + 1
        # Frames evenly spaced in the slowed time, read back on the original's clock.
        times = np.interp(np.linspace(0.0, clock[-1], frames), clock, times)
        out = _resample(motion, times)
    return out
