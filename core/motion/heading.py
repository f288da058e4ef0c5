"""The body's heading over a completed motion: facing where it walks, turning no faster than a person.

The network's root can face well away from where the pelvis goes (walking sideways or backwards for
a while), and it can turn within a token or two where its own sense of the heading flips (an end
anchor that faces against the arrival, met by a turn in its last tenth of a second). Both are fixed
on the heading alone, a rotation about the vertical applied to the root, so the pelvis track, the
body's pose and both end frames (the anchors) stay exactly as they are:
1. facing travel: while the pelvis walks (WALKING), the heading is turned towards the travel
   direction wherever it is more than FACING off it, smoothly in time, and a spin the network makes
   as it walks is undone rather than followed round;
2. turn rate: a turn faster than MAX_TURN standing, WALK_TURN walking, is spread over the frames
   around it, keeping the total turn (so the motion still ends facing how its anchor faces), and
   mostly onto the frames where the body stands rather than walks (a person turns on the spot before
   setting off, not while striding away sideways); a body lying on its back has no heading to limit.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.spatial.transform import Rotation

from core.data.motion import Motion

MAX_TURN = math.radians(240.0)  # rad/s: a brisk turn on the spot, half a turn in three quarters of a second
WALK_TURN = math.radians(120.0)  # rad/s: walking, a person rounds a corner in under a second but turns no faster
WALKING = (0.3, 0.5)  # m/s: from the first speed on the body turns towards where it goes, fully from the second
FACING = math.radians(15.0)  # rad the heading may stray from the travel direction while walking
SPREAD = 1 / 6  # s: sigma of how a correction is spread over the frames around it
EASY_SPEED = 0.4  # m/s: at this pelvis speed a frame takes half the turn a standing one does...
MIN_EASE = 0.05  # ...and walking fast this share


def headings(rotvecs: np.ndarray) -> np.ndarray:
    """(T,) unwrapped heading (rad) of the body's forward axis on the floor, from (T, 3) root_orient."""
    fwd = Rotation.from_rotvec(np.asarray(rotvecs, np.float64)).as_matrix()[:, :2, 2]
    return np.unwrap(np.arctan2(fwd[:, 1], fwd[:, 0]))


def _spread(excess: np.ndarray, sigma: float, ease: np.ndarray) -> np.ndarray:
    """Each frame's share of `excess` spread as a Gaussian over its neighbours in proportion to their
    `ease`, the sum kept exactly."""
    reach = gaussian_filter1d(ease, sigma, mode="constant")
    return ease * gaussian_filter1d(excess / np.maximum(reach, 1e-12), sigma, mode="constant")


def uprightness(rotvecs: np.ndarray) -> np.ndarray:
    """(T,) how well the heading is defined, 1 upright to 0 lying on the back (the forward axis vertical,
    its heading noise): the length of the forward axis's shadow on the floor, squared."""
    level = np.linalg.norm(Rotation.from_rotvec(np.asarray(rotvecs, np.float64)).as_matrix()[:, :2, 2], axis=1)
    return np.clip(level, 0.0, 1.0) ** 2


def turn_ease(trans: np.ndarray, fps: float, upright: np.ndarray) -> np.ndarray:
    """(T,) how readily the body takes a turn about the vertical at each frame: fully while it stands
    (a person turns on the spot rather than walk off sideways), little while it walks fast, and not at
    all where it lies."""
    vel = np.gradient(np.asarray(trans, np.float64)[:, :2], axis=0) * fps
    slow = 1.0 / (1.0 + (np.linalg.norm(vel, axis=1) / EASY_SPEED) ** 4)
    return upright * (MIN_EASE + (1.0 - MIN_EASE) * slow)


def walking_weight(trans: np.ndarray, fps: float) -> np.ndarray:
    """(T,) 0 where the pelvis stands to 1 where it walks (WALKING), its velocity smoothed over SPREAD."""
    return _walking(_velocity(trans, fps))


def _velocity(trans: np.ndarray, fps: float) -> np.ndarray:
    """(T, 2) the pelvis's velocity on the floor, smoothed over SPREAD so a step's sway is not travel."""
    return gaussian_filter1d(np.gradient(np.asarray(trans, np.float64)[:, :2], axis=0) * fps, SPREAD * fps, axis=0,
                             mode="nearest")


def _walking(vel: np.ndarray) -> np.ndarray:
    return np.clip((np.linalg.norm(vel, axis=1) - WALKING[0]) / (WALKING[1] - WALKING[0]), 0.0, 1.0)


def limit_turn_rate(heading: np.ndarray, fps: float, max_rate: float | np.ndarray = MAX_TURN, passes: int = 200,
                    ease: np.ndarray | None = None, upright: np.ndarray | None = None) -> np.ndarray:
    """(T,) heading whose frame-to-frame turn is at most max_rate / fps (rad/s, one or per frame) where the
    body is `upright` (per frame, 1 by default; a lying body's heading may change as fast as it likes),
    first and last kept; the turn taken out of a fast frame goes to the frames around it as they `ease`
    (per frame)."""
    def between(x: np.ndarray | None) -> np.ndarray:
        return np.ones(len(heading) - 1) if x is None else np.maximum((x[1:] + x[:-1]) / 2, 1e-3)

    d = np.diff(heading)
    rate = between(np.broadcast_to(np.asarray(max_rate, np.float64), heading.shape))
    limit, weights = rate / fps / between(upright), between(ease)
    for _ in range(passes):
        over = np.abs(d) - limit
        if over.max(initial=0.0) <= 1e-9:
            break
        excess = np.where(over > 0, np.sign(d) * over, 0.0)
        d = d - excess + _spread(excess, SPREAD * fps, weights)
    return heading[0] + np.concatenate([[0.0], np.cumsum(d)])


def _wrap(angle: np.ndarray) -> np.ndarray:
    return np.angle(np.exp(1j * angle))


def face_travel(heading: np.ndarray, trans: np.ndarray, fps: float, passes: int = 4) -> np.ndarray:
    """(T,) heading turned towards the pelvis's travel direction where it walks and faces more than
    FACING away from it; the ends untouched but for whole turns. Smoothing flattens a pull's peak: a few
    passes take out what is left."""
    vel = _velocity(trans, fps)
    travel = np.arctan2(vel[:, 1], vel[:, 0])
    weight = _walking(vel)
    ends = np.clip(np.minimum(np.arange(len(heading)), np.arange(len(heading))[::-1]) / max(SPREAD * fps, 1.0), 0, 1)
    weight *= ends
    for _ in range(passes):
        off = _wrap(heading - travel)
        # The target is unwrapped along time rather than the pull taken frame by frame: where the network
        # spins round while it walks, the short way to the travel direction flips from one side to the
        # other, and smoothing such pulls cancels them instead of undoing the spin.
        target = heading + weight * (np.clip(off, -FACING, FACING) - off)
        correction = np.unwrap(target) - target[0] + heading[0] - heading
        # Whole turns only at the ends (the anchors), where smoothing would smear a correction into them.
        heading = heading + ends * gaussian_filter1d(correction, SPREAD * fps, mode="nearest") + (1 - ends) * correction
    return heading


def steady_heading(motion: Motion) -> Motion:
    """The motion with its root turned about the vertical so it faces where it walks and never spins."""
    if len(motion) < 3:
        return motion
    before = headings(motion.rotations[:, 0])
    upright = uprightness(motion.rotations[:, 0])
    # Slower turns while walking push a turn the body must make onto the frames where it stands.
    rate = MAX_TURN + (WALK_TURN - MAX_TURN) * walking_weight(motion.trans, motion.fps)
    after = limit_turn_rate(face_travel(before, motion.trans, motion.fps), motion.fps, rate,
                            ease=turn_ease(motion.trans, motion.fps, upright), upright=upright)
    after[0] = before[0]
    after[-1] = before[-1] + 2 * np.pi * np.round((after[-1] - before[-1]) / (2 * np.pi))  # the anchor, to whole turns
    turn = Rotation.from_rotvec(np.column_stack([np.zeros((len(motion), 2)), after - before]))
    rotations = motion.rotations.copy()
    rotations[:, 0] = (turn * Rotation.from_rotvec(motion.rotations[:, 0].astype(np.float64))).as_rotvec()
    return replace(motion, rotations=rotations)
