"""Feet kept on top of the furniture they are over.

Getting up from a bed, the network lowers the feet while they are still over the mattress: they sweep
through it, up to 28 cm deep, and reach the floor beyond its edge a quarter of a second later (bedroom
seed 9). Bending the legs out of it afterwards (core.body.clearance) finds a different way out from one
frame to the next and whips a foot a metre in a frame. Here each foot over furniture is raised, leg
re-solved, to stand on the top it is under, as a foot on a mattress does; past the edge it comes down no
faster than a step off a bed. Over the floor nothing changes: the foot planting sees to that.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import torch
from scipy.ndimage import gaussian_filter1d, maximum_filter1d

from core.body.anny_body import anny_body
from core.body.rotations import matrix_to_axis_angle
from core.data.legik import Leg, flat_ankle_height, kept_above, knee_bend, leg_ik, turn_towards
from core.data.motion import Motion
from core.motion.limits import lipschitz_below, rate_limited
from core.runs import true_runs
from core.scene.sdf_grid import Field


@dataclass(frozen=True)
class LiftConfig:
    reach: float = 0.7  # m above a foot joint within which the top of what it is inside of is looked for
    probe: float = 0.01  # m between the looks
    furniture: float = 0.05  # m: a top higher than this over the floor is furniture's (the floor is planted)
    sink: float = 0.01  # m a foot joint may be under its flat-standing height over that top
    ease: int = 4  # frames over which a lift eases in
    drop_speed: float = 1.5  # m/s a lift may let a foot down at, past the edge


def _depth_from_above(sdf: Field, points: np.ndarray, clear: np.ndarray | float, cfg: LiftConfig) -> np.ndarray:
    """(N,) m the (N, 3) points must rise to be `clear` above the furniture top over them (0 where they are,
    or where what is over them is the floor or nothing within cfg.reach)."""
    rise = np.arange(0.0, cfg.reach + 1e-9, cfg.probe)
    probes = points[:, None, :] + rise[None, :, None] * [0.0, 0.0, 1.0]
    with torch.no_grad():
        out = (sdf(torch.from_numpy(probes).float()).numpy() >= np.reshape(clear, (-1, 1)))
    need = np.where(out.any(axis=1), rise[np.argmax(out, axis=1)], 0.0)
    # Beside a side face (a foot passing a sofa's end) the way up is no way out: nothing is under it.
    return np.where((points[:, 2] + need - clear > cfg.furniture) & _something_under(sdf, points, cfg), need, 0.0)


def _something_under(sdf: Field, points: np.ndarray, cfg: LiftConfig) -> np.ndarray:
    """(N,) whether something is under the (N, 3) points, between them and cfg.furniture over the floor."""
    drop = np.arange(0.0, cfg.reach + 1e-9, cfg.probe)
    probes = points[:, None, :] - drop[None, :, None] * [0.0, 0.0, 1.0]
    with torch.no_grad():
        inside = sdf(torch.from_numpy(probes).float()).numpy() < 0
    return (inside & (probes[..., 2] > cfg.furniture)).any(axis=1)


def _came_from_above(sdf: Field, points: np.ndarray, need: np.ndarray, cfg: LiftConfig) -> np.ndarray:
    """`need` where the point went in through the top: over furniture the frame before. A foot that went in
    through a side (tucked under a seat's front) is nearer out that way, and is left to the bend-out."""
    out = need.copy()
    for a, b in true_runs(need > 0):
        if a > 0 and not _something_under(sdf, points[a - 1:a], cfg)[0]:
            out[a:b] = 0.0
    return out


def _eased(need: np.ndarray, step: float, ease: int) -> np.ndarray:
    """(T,) a lift at least `need`, eased in over `ease` frames and changing by at most `step` a frame,
    but 0 at both ends (the anchors keep their legs) and within `step` a frame of it near them."""
    lift = -lipschitz_below(-np.maximum(gaussian_filter1d(maximum_filter1d(need, 2 * ease + 1), ease / 2), need), step)
    frames = np.arange(len(lift))
    return np.minimum(lift, step * np.minimum(frames, frames[::-1]))


def lift_feet(motion: Motion, sdf: Field, cfg: LiftConfig = LiftConfig()) -> Motion:
    """Each foot over furniture raised onto its top, its leg re-solved and its ball pitched up over the top;
    the end frames (the anchors) keep their legs."""
    skel = anny_body().skeleton(motion.phenotype)
    rot = motion.pose().rotations.double().numpy().copy()
    trans = motion.trans.astype(np.float64)
    joints, glob = (x.numpy() for x in skel.forward_kinematics(torch.from_numpy(trans), torch.from_numpy(rot)))
    ankle_clear = flat_ankle_height(skel, anny_body().standing_pelvis_height(motion.phenotype)) - cfg.sink
    front = glob[:, 0, :, 2]
    changed = False
    for side in ("left", "right"):
        leg = Leg.of(skel, side)
        ankle, g_ankle = joints[:, leg.ankle], glob[:, leg.ankle]
        need = _came_from_above(sdf, ankle, _depth_from_above(sdf, ankle, ankle_clear, cfg), cfg)
        if not need.any():
            continue
        step = cfg.drop_speed / motion.fps
        target = ankle + _eased(need, step, cfg.ease)[:, None] * [0.0, 0.0, 1.0]
        # The ball over the top under it: the foot pitched up, not lifted further (a foot pointed down into a
        # mattress lifted until its ball was out held the ankle 30 cm over it).
        ball = target + g_ankle @ leg.toe
        ball_clear = ankle_clear + skel.offsets.double().numpy()[leg.foot][1]
        ball_need = _came_from_above(sdf, ball, _depth_from_above(sdf, ball, ball_clear, cfg), cfg)
        ball_lift = _eased(ball_need, step, cfg.ease)
        g_ankle = kept_above(target, g_ankle, leg.toe, np.where(ball_lift > 0, ball[:, 2] + ball_lift, -np.inf))
        # A foot pointing straight down has no direction over the top to pitch up in: it may turn from one
        # frame to the next, but its ball no faster than it moved or than a foot steps down.
        limit = np.maximum(np.linalg.norm(np.diff(joints[:, leg.foot], axis=0), axis=1), step)
        ball = rate_limited(target + g_ankle @ leg.toe, limit)
        g_ankle = turn_towards(g_ankle, leg.toe, ball - target, np.ones(len(target)))
        solved = leg_ik(leg, rot[:, 0], trans, target, g_ankle, knee_bend(joints, leg, front),
                        keep=(rot[:, leg.hip], rot[:, leg.knee]))
        frames = np.any(target != ankle, axis=1) | (ball_lift > 0)
        for joint, r in zip((leg.hip, leg.knee, leg.ankle), solved):
            rot[frames, joint] = r[frames]
        changed = True
    if not changed:
        return motion
    return replace(motion, rotations=matrix_to_axis_angle(torch.from_numpy(rot)).numpy())
