"""The body's heading over a completed motion: facing where it walks, turning no faster than a person.

The network's root can face well away from where the pelvis goes (walking sideways or backwards for
a while), and it can turn within a token or two where its own sense of the heading flips (an end
anchor that faces against the arrival, met by a turn in its last tenth of a second). Both are fixed
on the heading alone, a rotation about the vertical applied to the root, so the pelvis track, the
body's pose and both end frames (the anchors) stay exactly as they are:
1. facing travel: while the pelvis walks (WALKING), the heading is turned towards the travel
   direction wherever it is more than FACING off it, smoothly in time;
2. turn rate: a turn faster than MAX_TURN is spread over the frames around it, keeping the total turn
   (so the motion still ends facing how its anchor faces; a person turns on the spot instead).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.spatial.transform import Rotation

from core.data.motion import Motion

MAX_TURN = math.radians(240.0)  # rad/s: a brisk turn on the spot, half a turn in three quarters of a second
WALKING = (0.3, 0.5)  # m/s: from the first speed on the body turns towards where it goes, fully from the second
FACING = math.radians(20.0)  # rad the heading may stray from the travel direction while walking
SPREAD = 1 / 6  # s: sigma of how a correction is spread over the frames around it


def headings(rotvecs: np.ndarray) -> np.ndarray:
    """(T,) unwrapped heading (rad) of the body's forward axis on the floor, from (T, 3) root_orient."""
    fwd = Rotation.from_rotvec(np.asarray(rotvecs, np.float64)).as_matrix()[:, :2, 2]
    return np.unwrap(np.arctan2(fwd[:, 1], fwd[:, 0]))


def _spread(excess: np.ndarray, sigma: float) -> np.ndarray:
    """Each frame's share of `excess` spread as a Gaussian over its neighbours, the sum kept exactly."""
    reach = gaussian_filter1d(np.ones_like(excess), sigma, mode="constant")
    return gaussian_filter1d(excess / reach, sigma, mode="constant")


def limit_turn_rate(heading: np.ndarray, fps: float, max_rate: float = MAX_TURN, passes: int = 200) -> np.ndarray:
    """(T,) heading whose frame-to-frame turn is at most max_rate / fps, first and last kept."""
    d = np.diff(heading)
    limit = max_rate / fps
    for _ in range(passes):
        over = np.abs(d) - limit
        if over.max(initial=0.0) <= 1e-9:
            break
        excess = np.where(over > 0, np.sign(d) * over, 0.0)
        d = d - excess + _spread(excess, SPREAD * fps)
    return heading[0] + np.concatenate([[0.0], np.cumsum(d)])


def face_travel(heading: np.ndarray, trans: np.ndarray, fps: float, passes: int = 4) -> np.ndarray:
    """(T,) heading turned towards the pelvis's travel direction where it walks and faces more than
    FACING away from it; the ends untouched. Smoothing flattens a pull's peak: a few passes take out
    what is left."""
    vel = gaussian_filter1d(np.gradient(np.asarray(trans, np.float64)[:, :2], axis=0) * fps, SPREAD * fps, axis=0,
                            mode="nearest")
    travel = np.arctan2(vel[:, 1], vel[:, 0])
    weight = np.clip((np.linalg.norm(vel, axis=1) - WALKING[0]) / (WALKING[1] - WALKING[0]), 0.0, 1.0)
    ends = np.minimum(np.arange(len(heading)), np.arange(len(heading))[::-1]) / max(SPREAD * fps, 1.0)
    weight *= np.clip(ends, 0.0, 1.0)
    for _ in range(passes):
        off = np.angle(np.exp(1j * (heading - travel)))
        pull = -np.sign(off) * np.maximum(np.abs(off) - FACING, 0.0) * weight
        heading = heading + gaussian_filter1d(pull, SPREAD * fps, mode="nearest") * weight
    return heading


def steady_heading(motion: Motion) -> Motion:
    """The motion with its root turned about the vertical so it faces where it walks and never spins."""
    if len(motion) < 3:
        return motion
    before = headings(motion.rotations[:, 0])
    after = limit_turn_rate(face_travel(before, motion.trans, motion.fps), motion.fps)
    after[[0, -1]] = before[[0, -1]]
    turn = Rotation.from_rotvec(np.column_stack([np.zeros((len(motion), 2)), after - before]))
    rotations = motion.rotations.copy()
    rotations[:, 0] = (turn * Rotation.from_rotvec(motion.rotations[:, 0].astype(np.float64))).as_rotvec()
    return replace(motion, rotations=rotations)
