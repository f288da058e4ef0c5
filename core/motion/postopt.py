"""Optional clean-up of a completed motion: exact anchor ends, no penetration, planted stance feet.

The network's frames are close to, not exactly at, the anchors, its feet slide a little in stance,
and a hand or knee may graze furniture. In order:
0. corridor: where the pelvis strays more than `corridor` from the planned path (the network
   may swing a get-up or a turn wide, through the wall the path went round), it is pulled back,
   smoothly; the path was planned where a person fits, so near it the body is clear of the scene.
   A body over the furniture it gets up from or sits down on, or clear of everything, is left be;
1. penetration push-out: a smooth per-frame pelvis offset, found by Gauss-Newton on the scene SDF at
   the trunk's and legs' scoring vertices, that lifts or moves the body out of what it is inside of and
   lowers a body that floats above everything onto its support (nobody in these motions jumps: some
   part of a body always rests on the floor, a seat or a bed); a body is never lifted off what it was
   on. The arms take no part: a hand on a table or in a wall does not carry or move a body;
2. foot planting: while an ankle (or toe) is on the floor (the network's predicted contacts where it
   gives them, else low and slow), it is pinned where it stands; between two predicted stances the
   foot swings from one pin to the next, raised in an arc (a network that glides a foot still says when
   it is down: the steps are its own; where it has both feet up, the foot that stood last stands on until the
   other comes down), and the leg is re-solved with the analytic leg IK (core.data.legik), swinging from where
   it is. When and where each foot stands is core.motion.stances': a stance has one place for heel and ball,
   moved along a walking body's travel where the leg would not reach it, and while it walks one foot always
   stands (the coming one lands earlier, or the going one stays on its ball). A standing foot is on the
   floor, never in it (its ball and toes pitched up as far as that takes); the pelvis sinks a little where a
   standing foot would be out of the leg's reach, and a foot the hip has walked on from rolls onto its ball,
   heel up, as a person's does pushing off. The end frames (the anchors) keep their legs, and the change
   eases in from them.
   A foot over furniture stands on its top rather than in it, and steps off its edge (core.motion.lift_feet):
   getting up from a bed, the network sweeps the legs down through the mattress.
   After planting, a second push-out (the same, from the planted pose) takes out what the re-solved
   legs put into the scene.
3. anchor match: the differences to the anchors' poses at the first and last frames are faded in
   over a few frames, so both ends equal the anchors exactly (the last match over fewer frames than
   the first: the legs the IK re-solved must not be bent back towards the anchor's far into the
   motion, where that lifted both feet off the floor).
4. calmed arms: an arm the network flings faster than a person moves one (core.motion.calm_arms) is
   eased towards its average over the neighbouring frames, there only; and where a joint still moves faster
   than a person moves one (a foot planted and let go, swung to its next pin), those frames get more time
   (core.motion.retime, the joints' speed alone), so the motion may come out a few frames longer;
5. bend-out: a limb still inside the scene (an arm flung into a wall, a shin through a bed's side) is
   bent out of it, joint by joint (core.body.clearance); the ends stay the anchors.
6. settle: a frame that still floats (the push-out's smoothness trades it against its neighbours) is
   lowered, never further than its nearest vertex is from the scene.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import torch
from scipy import sparse
from scipy.linalg import solveh_banded
from scipy.ndimage import gaussian_filter1d, maximum_filter1d, minimum_filter1d
from scipy.spatial.transform import Rotation

from core.body.anny_body import anny_body
from core.body.clearance import ClearanceConfig, back_towards_body, clear_limbs, sdf_gradient
from core.body.rotations import axis_angle_to_matrix, matrix_to_axis_angle
from core.data.legik import Leg, flat_ankle_height, kept_above, knee_bend, leg_ik, levelled, turn_towards
from core.data.motion import Motion
from core.metrics.physical import CONTACT_TOLERANCE, FOOT_JOINTS, trunk_upright
from core.motion.calm_arms import calm_arms
from core.motion.encoding import PoseAnchor
from core.motion.heading import walking_weight
from core.motion.lift_feet import LiftConfig, lift_feet
from core.motion.limits import lipschitz_below, rate_limited
from core.motion.retime import retime
from core.motion.stances import (Reach, Stances, hand_over, horizontal_speed, let_go, one_foot_down,
                                  stance_frames)
from core.polyline import nearest_on_polyline
from core.runs import true_runs
from core.scene.sdf_grid import Field

PUSH_EVERY = 2  # every 2nd trunk and leg vertex of the scoring mesh (~430) finds what the body is inside of
BAND = 12  # diagonals of the push-out's system: 3 coordinates x frames up to 3 apart (the jerk term)
FURNITURE_PROBE = (0.15, 0.3, 0.45)  # m above the floor: inside something here, the pelvis is over furniture


@dataclass(frozen=True)
class PostOptConfig:
    blend: int = 24  # frames over which an end correction fades out (the network already ends near the anchors)
    final_blend: int = 8  # the same for the last match, after the IK (module doc, 3.)
    corridor: float = 0.15  # m the pelvis may stray from the planned path (walkable cells clear 0.22 m)
    corridor_smooth: float = 6.0  # frames: the sigma of the pull-back's smoothing
    corridor_passes: int = 4  # smoothing flattens a pull's peak: a few passes take out what is left
    corridor_clear: float = 0.3  # m: a pelvis this far from everything may stray as it likes
    push_steps: int = 8  # Gauss-Newton iterations of the push-out
    push_margin: float = 0.005  # m: vertices deeper than this inside the scene are pushed out
    push_weight: float = 1e3  # per penetrating vertex
    float_target: float = 0.005  # m: a floating body's lowest vertex is lowered to this height above its support
    float_tolerance: float = 0.02  # m: a body floating less than this is left alone
    settle_to: float = 0.01  # m: what still floats at the end is lowered to this (see settle)...
    float_limit: float = 0.025  # ...smoothly, and frame by frame where it would float more than this
    settle_passes: int = 3
    settle_speed: float = 1.0  # m/s the settle's drop may change at (a teleport is 3, a fall 2)
    float_weight: float = 1e5  # per floating frame
    push_rest: float = 1.0  # weights of the offset's size, frame-to-frame change and acceleration
    push_smooth: float = 100.0
    push_accel: float = 2000.0
    push_jerk: float = 2e4  # what lifts a body out of the floor step by step must not jolt its pelvis
    push_damping: float = 1e-3
    push_max_step: float = 0.15  # m per frame and iteration
    push_speed: float = 0.5  # m/s the push-out's offset may change at
    repush: bool = True
    push_spacing: float = 0.06  # m: half-width of the SDF's central differences
    stance_height: float = CONTACT_TOLERANCE + 0.01  # m above a flat foot's height that still counts as stance
    ease: int = 4  # frames over which a planted foot lets go of (or reaches) its pin
    drift: float = 0.25  # m a low foot may glide before it is planted afresh
    clearance: float = CONTACT_TOLERANCE + 0.01  # m a swinging foot is lifted above its flat height
    stance_speed: float = 0.035  # m per frame: a low foot slower than this stands (a swinging one is faster)
    contact_reach: float = 0.08  # m above its flat height within which a foot the network says is down is pinned
    contact_drift: float = 0.6  # m a foot the network says is down may glide before it is planted afresh
    max_swing: float = 1.0  # s: a foot off the ground longer than this is not stepping (it is left as it is)
    swing_lift: float = 0.15  # of the step's length, the height a swinging ankle rises to...
    max_lift: float = 0.1  # ...at most (m)
    # Planting moves a foot no faster than it moved already or than a swinging foot goes: a pin let go of 40 cm
    # from where the network's gliding foot had got to snapped the foot (and knee) 17 cm a frame to catch up.
    foot_swing: float = 3.0  # x the pelvis's speed (under the swing's peak, 3.7x, which the knee overshoots)
    foot_speed: float = 2.0  # m/s a foot may always move at (setting off, turning on the spot)
    # m/s a swinging foot may move at to land where it stands next on time (under the pops' 4.5; 4 and 3.5 times
    # the pelvis's speed everywhere instead made 4 pops and 1 over the sweep)
    swing_speed: float = 3.8
    drop_max: float = 0.05  # m the pelvis may sink so that its standing feet reach the floor (see plant_feet)
    reach: float = 0.97  # of the leg's length: the farthest from its hip a planted ankle is held
    # m a walking stance's place may move along the hip's travel so that the leg reaches it (core.motion.stances):
    # the network's stances span up to 0.9 m of the hip's travel (5 % of them), a leg 0.7 m at most.
    shift: float = 0.3
    # A motion's deep vertices come all the way out (what that lifts off its support the settle lowers again);
    # an anchor's keep the margin, as nothing settles it after. Twice the anchors' step: an upper arm pressed
    # into a mattress next to the shoulder, its pivot, came out too slowly to get under 3 cm. A motion's frames
    # bend from under 2 cm deep: a foot brushing a bed's side 2-2.5 cm deep was left in it. Ten times the
    # anchors' smoothness: an arm bent out of furniture the body walks past swung its wrist 20 cm a frame, and
    # still 15-24 cm a frame past a sofa's end, until what the bend adds to an arm's speed cost beyond 1.5 m/s.
    # The bend runs straight between knots three frames apart: over the 50-run sweep, a limb joint jolted more
    # than 3 cm/frame^2 by it on 12 frames where it had on 100 (bedroom seed 5), and feet more than 2 cm under
    # their support 0.059 -> 0.049 % of frames (worst 2.9 -> 2.5 cm). Two frames apart wobbled as much; a cost
    # on what the bend adds to a joint's acceleration instead left a foot 5 cm in a floor, out of reach.
    lift: LiftConfig = LiftConfig()  # feet over furniture raised onto its top (core.motion.lift_feet)
    limbs: ClearanceConfig = ClearanceConfig(trigger=0.018, margin=0.0, lr=0.04, smooth=2000.0, speed=1e6,
                                             knots=3)
    # The network flings a hand at up to 7 m/s now and then; an arm faster than this (m/s at the elbow or wrist)
    # is eased towards its average over arm_smooth frames (core.motion.calm_arms).
    arm_speed: float = 4.0
    arm_smooth: float = 3.0


def _fade(frames: int, blend: int) -> np.ndarray:
    """1 at frame 0 easing to 0 at frame `blend`."""
    x = np.clip(np.arange(frames) / max(blend, 1), 0, 1)
    return 1 - x * x * (3 - 2 * x)


def match_ends(motion: Motion, start: PoseAnchor | None, end: PoseAnchor | None, blend: int) -> Motion:
    """Fade the first frame into `start` and the last into `end` exactly (rotations composed on the left)."""
    trans = motion.trans.astype(np.float64).copy()
    rot = axis_angle_to_matrix(torch.from_numpy(motion.rotations).double())
    for anchor, frame, w in ((start, 0, _fade(len(motion), blend)), (end, -1, _fade(len(motion), blend)[::-1].copy())):
        if anchor is None:
            continue
        trans += w[:, None] * (anchor.trans - trans[frame])
        target = axis_angle_to_matrix(torch.from_numpy(np.asarray(anchor.rotations, np.float64)))
        delta = matrix_to_axis_angle(target @ rot[frame].transpose(-1, -2))  # (22, 3)
        step = axis_angle_to_matrix(delta[None] * torch.from_numpy(w)[:, None, None])
        rot = step @ rot
    out = replace(motion, trans=trans, rotations=matrix_to_axis_angle(rot).numpy())
    if start is not None:
        out.trans[0], out.rotations[0] = start.trans, start.rotations
    if end is not None:
        out.trans[-1], out.rotations[-1] = end.trans, end.rotations
    return out


def _over_furniture(sdf: Field, xy: np.ndarray) -> np.ndarray:
    k = len(FURNITURE_PROBE)
    heights = np.broadcast_to(np.array(FURNITURE_PROBE)[None, :, None], (len(xy), k, 1))
    probes = np.concatenate([np.repeat(xy[:, None], k, 1), heights], axis=-1)
    with torch.no_grad():
        return (sdf(torch.from_numpy(probes).float()) < 0).any(1).numpy()


def keep_to_path(motion: Motion, path: np.ndarray, sdf: Field | None, cfg: PostOptConfig) -> Motion:
    """Pull the pelvis back to within cfg.corridor of the (K, 2) planned path, joined to both ends,
    where it is near the scene (a pelvis clear of everything by cfg.corridor_clear harms nothing where
    it is) and not over furniture."""
    trans = motion.trans.astype(np.float64).copy()
    polyline = np.concatenate([trans[:1, :2], np.asarray(path, float).reshape(-1, 2), trans[-1:, :2]])
    for _ in range(cfg.corridor_passes):
        off = trans[:, :2] - nearest_on_polyline(trans[:, :2], polyline)[0]
        dist = np.linalg.norm(off, axis=1, keepdims=True)
        excess = np.maximum(dist - cfg.corridor, 0.0)
        if sdf is not None:
            with torch.no_grad():
                clear = sdf(torch.from_numpy(trans).float()).numpy() > cfg.corridor_clear
            excess[_over_furniture(sdf, trans[:, :2]) | clear] = 0.0
        if excess.max() < 1e-3:
            break
        pull = gaussian_filter1d(-off / np.maximum(dist, 1e-9) * excess, cfg.corridor_smooth, axis=0, mode="nearest")
        trans[:, :2] += pull
    return replace(motion, trans=trans)


def _smoothing(n: int, cfg: PostOptConfig) -> sparse.csr_matrix:
    """(3(n-2), 3(n-2)) quadratic form of the offset's size, velocity, acceleration and jerk penalties, the
    end frames fixed, per coordinate (x, y, z of a frame side by side). Sparse: a motion has hundreds of
    frames, and the form couples them three apart at most."""
    def diff(k: int) -> sparse.dia_matrix:  # (n - k, n): k-th differences
        stencil = np.diff(np.eye(k + 1), k, axis=0)[0]
        return sparse.diags(stencil, np.arange(k + 1), shape=(n - k, n))

    q = cfg.push_rest * sparse.eye(n) + sum(w * diff(k).T @ diff(k) for k, w in
                                            ((1, cfg.push_smooth), (2, cfg.push_accel), (3, cfg.push_jerk)))
    return sparse.kron(q.tocsr()[1:-1, 1:-1], sparse.eye(3)).tocsr()


def _upper_band(h: sparse.spmatrix) -> np.ndarray:
    """(BAND, N) the upper diagonals of a symmetric banded matrix in solveh_banded's layout."""
    band = np.zeros((BAND, h.shape[0]))
    for k in range(BAND):
        band[BAND - 1 - k, k:] = h.diagonal(k)
    return band


def push_out(motion: Motion, sdf: Field, cfg: PostOptConfig) -> Motion:
    """Shift the pelvis per frame (smoothly, ends fixed) until the body's vertices leave the scene, and
    lower a body that floats above everything onto its support.

    Gauss-Newton on  sum_v relu(-sdf - margin)^2  (every PUSH_EVERY-th scoring vertex) + on frames
    floating more than float_tolerance relu(min_v sdf - float_target)^2 (any other frame: relu(min_v sdf
    - float_tolerance)^2, so a push-out never lifts it clear of its support), plus a quadratic penalty
    on the offset's size, velocity and acceleration; the linearised problem of all frames at once is one
    banded solve per iteration."""
    with torch.no_grad():
        posed = anny_body().forward(motion.pose(), motion.phenotype, topology="scoring")
        # The trunk and legs carry the body: a hand on a table, in a wall or propping it up in bed does not
        # move it (bend_out bends the arm out of what it is in instead). But on furniture an arm down on it
        # does hold the body up, so there a body whose arm is on or in its support is not lowered onto it.
        arm = anny_body().arm_vertices()
        verts = posed.vertices.float()[:, np.flatnonzero(~arm)[::PUSH_EVERY]]
        arms = posed.vertices.float()[:, np.flatnonzero(arm)[::PUSH_EVERY]]
    n = len(motion)
    if n < 3:
        return motion
    on_furniture = _over_furniture(sdf, motion.trans[:, :2].astype(np.float64))
    over = torch.from_numpy(on_furniture)
    smooth = _smoothing(n, cfg)
    base = _upper_band(smooth)
    base[-1] += cfg.push_damping
    d = np.zeros((n, 3))
    rows = np.arange(n)
    best = (np.inf, d)
    for it in range(cfg.push_steps):
        with torch.no_grad():
            shift = torch.from_numpy(d).float()[:, None]
            s = sdf(verts + shift).double().numpy()
            held = np.full(n, np.inf)
            held[on_furniture] = sdf(arms[over] + shift[over]).amin(1).double().numpy()
        depth = -s - cfg.push_margin  # > 0: inside the scene by more than the margin
        active = depth > 0
        low = s.argmin(1)
        support = np.minimum(s[rows, low], held)
        if it == 0:  # a floating body is lowered onto its support; any other is not lifted off it
            floats = support > cfg.float_tolerance
            floats[[0, -1]] = False
            ceiling = np.where(floats, cfg.float_target, cfg.float_tolerance)
            if not active[1:-1].any() and not floats.any():
                return motion
        floating = support > ceiling
        floating[[0, -1]] = False
        energy = cfg.push_weight * np.square(depth * active)[1:-1].sum() + cfg.float_weight * np.square(
            (s[rows, low] - ceiling) * floating)[1:-1].sum() + d[1:-1].reshape(-1) @ smooth @ d[1:-1].reshape(-1)
        if energy < best[0]:
            best = (energy, d.copy())
        if it and not active[1:-1].any() and not floating.any():
            break  # out of everything, and no resting frame floats
        f_in, v_in = np.nonzero(active)
        # Central differences a voxel and a half wide: inside thin furniture the volume's own gradient is flat.
        g = sdf_gradient(sdf, verts[np.concatenate([f_in, rows]), np.concatenate([v_in, low])] +
                         torch.from_numpy(d[np.concatenate([f_in, rows])]).float(), cfg.push_spacing)
        to_pelvis = torch.from_numpy(motion.trans[f_in, :2]).float() - verts[f_in, v_in, :2]
        g_in = back_towards_body(g[:len(f_in)], to_pelvis, torch.from_numpy(~on_furniture[f_in])).double().numpy()
        g_low = g[len(f_in):].double().numpy() * floating[:, None]
        jtj = np.zeros((n, 3, 3))
        jtr = np.zeros((n, 3))
        np.add.at(jtj, f_in, cfg.push_weight * g_in[:, :, None] * g_in[:, None, :])
        np.add.at(jtr, f_in, cfg.push_weight * g_in * depth[f_in, v_in][:, None])
        jtj += cfg.float_weight * g_low[:, :, None] * g_low[:, None, :]
        jtr -= cfg.float_weight * g_low * (s[rows, low] - ceiling)[:, None]
        band = base.copy()
        for i, j in ((0, 0), (1, 1), (2, 2), (0, 1), (1, 2), (0, 2)):  # jtj's blocks on the diagonal
            band[BAND - 1 - (j - i), j::3] += jtj[1:-1, i, j]
        rhs = jtr[1:-1].reshape(-1) - smooth @ d[1:-1].reshape(-1)
        step = solveh_banded(band, rhs).reshape(n - 2, 3)
        norm = np.linalg.norm(step, axis=1, keepdims=True)
        step *= np.minimum(1.0, cfg.push_max_step / np.maximum(norm, 1e-12))
        d = d.copy()
        d[1:-1] += step
        if norm.max() < 1e-4:
            break
    # The offset moves the pelvis no faster than push_speed: followed frame by frame, it threw a body getting up
    # off a bed (every teleport of the quality sweep was the push-out's; the networks' own motions had none).
    d = rate_limited(best[1], np.full(n - 1, cfg.push_speed / motion.fps))
    return replace(motion, trans=motion.trans + d)


@dataclass
class _Foot:
    """One foot's joints over the motion and where (and how firmly) its ankle and toe are pinned."""
    leg: Leg
    ankle: np.ndarray  # (N, 3)
    toe: np.ndarray
    g_ankle: np.ndarray  # (N, 3, 3) the ankle's global rotation
    a_pin: np.ndarray  # (N, 2)
    a_w: np.ndarray  # (N,)
    t_pin: np.ndarray
    t_w: np.ndarray

    @property
    def stands(self) -> np.ndarray:
        return np.maximum(self.a_w, self.t_w)


def _swings(pin: np.ndarray, weight: np.ndarray, floor: float, fps: float,
            cfg: PostOptConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where a foot swings between two stances (heel or toe down) no more than cfg.max_swing apart:
    (N,) the frames, and (N, 2), (N,) its ankle's path, from where it left the ground (`pin`, (N, 2),
    the ankle's target in stance) to where it lands along a straight line (_swing_progress's pace),
    raised in an arc."""
    gap, xy, z = np.zeros(len(pin), bool), pin.copy(), np.full(len(pin), floor)
    stances = true_runs(weight >= 1.0)
    for (_, a), (b, _) in zip(stances, stances[1:]):
        if b - a > cfg.max_swing * fps:
            continue
        u = (np.arange(a, b) - (a - 1)) / (b - a + 1)
        xy[a:b] = pin[a - 1] + _swing_progress(u)[:, None] * (pin[b] - pin[a - 1])
        lift = np.clip(cfg.swing_lift * np.linalg.norm(pin[b] - pin[a - 1]), 0.02, cfg.max_lift)
        z[a:b] = floor + lift * np.sin(np.pi * u)
        gap[a:b] = True
    return gap, xy, z


def _swing_progress(u: np.ndarray, ramp: float = 0.25) -> np.ndarray:
    """How far (0..1) through its swing a foot is at time u (0..1): it speeds up over the first `ramp`,
    goes on at a steady speed and slows over the last (a trapezoid of speed, peaking 1 / (1 - ramp)
    times the mean, where an eased line peaks 1.5 times: the same step with a slower fastest moment)."""
    head = u * u / (2 * ramp)
    tail = 1 - ramp - (1 - u) ** 2 / (2 * ramp)
    return np.where(u < ramp, head, np.where(u > 1 - ramp, tail, u - ramp / 2)) / (1 - ramp)


def _turned_towards(a: np.ndarray, b: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Rotations a (N, 3, 3) turned w (N,) of the way to b."""
    delta = Rotation.from_matrix(np.swapaxes(a, -1, -2) @ b).as_rotvec() * w[:, None]
    return a @ Rotation.from_rotvec(delta).as_matrix()


def _within_reach(target: np.ndarray, hip: np.ndarray, reach: float) -> np.ndarray:
    """(N, 3) ankle targets no farther than `reach` from the (N, 3) hips: a pin the body has walked away from
    slides after it rather than straighten the leg, whose knee then snapped back (6 m/s) as it let go."""
    off = target - hip
    dist = np.linalg.norm(off, axis=1, keepdims=True)
    return hip + off * np.minimum(1.0, reach / np.maximum(dist, 1e-9))


def _rolled(ankle: np.ndarray, g_ankle: np.ndarray, hip: np.ndarray, toe: np.ndarray, reach: float,
            stands: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ankle targets (N, 3) no farther than `reach` from the (N, 3) hips, and the ankles' rotations (N, 3, 3).
    A standing foot (`stands`, (N,), how firmly) the hip has moved too far from rolls onto its ball: the heel
    lifts, the ball (the ankle's `toe` offset away) stays where it stood, as a person's does pushing off
    (held flat, the foot slid after the hip: 85 % of the walking frames without a planted foot wanted a leg
    longer than the leg). A foot whose ball is out of reach too, or that swings, slides after the hip
    (_within_reach) rather than straighten the leg, whose knee then snapped back as it let go."""
    slid = _within_reach(ankle, hip, reach)
    ball = ankle + g_ankle @ toe
    foot = float(np.linalg.norm(toe))
    off = ball - hip
    d = np.linalg.norm(off, axis=1)
    rolls = (np.linalg.norm(ankle - hip, axis=1) > reach) & (d < reach + foot) & (stands > 0)
    if not rolls.any():
        return slid, g_ankle
    # The ankle's places on the foot's circle about its ball at the leg's reach: the nearest to where it was.
    n = off[rolls] / d[rolls, None]
    along = (d[rolls] ** 2 + reach ** 2 - foot ** 2) / (2 * d[rolls])
    radius = np.sqrt(np.maximum(reach ** 2 - along ** 2, 0.0))
    centre = hip[rolls] + along[:, None] * n
    to = ankle[rolls] - centre
    to -= np.sum(to * n, axis=1, keepdims=True) * n
    rolled = centre + radius[:, None] * to / np.maximum(np.linalg.norm(to, axis=1, keepdims=True), 1e-9)
    w = stands[rolls, None]
    out, g = slid.copy(), g_ankle.copy()
    out[rolls] = w * rolled + (1 - w) * slid[rolls]
    g[rolls] = turn_towards(g_ankle[rolls], toe, ball[rolls] - out[rolls], np.ones(int(rolls.sum())))
    return out, g


def _swing_limit(trans: np.ndarray, fps: float, cfg: PostOptConfig) -> np.ndarray:
    """(N-1,) m per frame a swinging foot moves at the pelvis's speed (over a tenth of a second), or
    cfg.foot_speed, whichever is more: a planted ankle may move this fast, or as fast as it moved."""
    pelvis = gaussian_filter1d(np.linalg.norm(np.diff(trans[:, :2], axis=0), axis=1), fps / 10, mode="nearest")
    return np.maximum(cfg.foot_swing * pelvis, cfg.foot_speed / fps)


def _reaching_drop(feet: list[_Foot], joints: np.ndarray, ankle_floor: float, cfg: PostOptConfig) -> np.ndarray:
    """(N,) m the pelvis sinks so that each standing foot's ankle, pinned on the floor, is within the leg's reach
    of its hip: between two steps a person's pelvis is at its lowest and both legs reach the floor. Held at
    reach, the leading foot hovered 5-7 cm up as it landed while the trailing one rolled off its ball, and
    the body was in the air (office seed 0, frames 150-155). Smooth, at most cfg.drop_max; a foot the hip has
    walked on from still rolls onto its ball (_rolled) for what is left. The caller lets it sink only while the
    body walks: standing still, its straight legs are past the reach, and a pelvis sunk there (and back at the
    anchor) kept sits from coming to rest before the motion ended."""
    need = np.zeros(len(joints))
    for foot in feet:
        leg, hip = foot.leg, joints[:, foot.leg.hip]
        reach = cfg.reach * (np.linalg.norm(leg.thigh) + np.linalg.norm(leg.shin))
        level = np.linalg.norm(foot.a_pin - hip[:, :2], axis=1)
        want = hip[:, 2] - ankle_floor - np.sqrt(np.maximum(reach ** 2 - level ** 2, 0.0))
        need = np.maximum(need, foot.a_w * np.clip(want, 0.0, cfg.drop_max))
    return gaussian_filter1d(maximum_filter1d(need, 2 * cfg.ease + 1), cfg.ease / 2)


def plant_feet(motion: Motion, cfg: PostOptConfig) -> Motion:
    """Pin each foot while it is in stance and re-solve its leg."""
    skel = anny_body().skeleton(motion.phenotype)
    pose = motion.pose()
    rot = pose.rotations.double().numpy().copy()
    trans = motion.trans.astype(np.float64)
    joints, glob = (x.numpy() for x in skel.forward_kinematics(torch.from_numpy(trans), torch.from_numpy(rot)))
    ankle_floor = flat_ankle_height(skel, anny_body().standing_pelvis_height(motion.phenotype))
    step = 1.5 * cfg.foot_speed / motion.fps  # a mean speed: the swing over a restart's gap peaks a third higher
    busy = np.zeros(len(trans), bool)
    contacts = None if motion.contacts is None else one_foot_down(motion.contacts)
    walks = walking_weight(trans, motion.fps)
    walking = (walks > 0.5) & trunk_upright(joints)
    legs, stances = [], []
    for side in ("left", "right"):
        leg = Leg.of(skel, side)
        ankle, toe = joints[:, leg.ankle], joints[:, leg.foot]
        toe_floor = ankle_floor + (skel.offsets.double().numpy()[leg.foot][1])
        ankle_low, toe_low = (stance_frames(p, floor, contacts, FOOT_JOINTS.index(f"{side}_{joint}"),
                                            cfg.contact_reach, cfg.stance_height, cfg.stance_speed)
                              for p, floor, joint in ((ankle, ankle_floor, "ankle"), (toe, toe_floor, "foot")))
        # A stance the network says is one lasts as long as it says; guessed stances are re-planted often.
        drift = cfg.contact_drift if motion.contacts is not None else cfg.drift
        # Heel and toe let go together: one held while the other restarts kept the foot pinned, never stepping,
        # while the body glided on (bedroom seed 1: both feet dragged 3-15 cm up for 35 frames).
        gap = let_go(ankle, ankle_low | toe_low, drift, step, busy)
        busy |= gap
        farthest = cfg.reach * (np.linalg.norm(leg.thigh) + np.linalg.norm(leg.shin))
        reach = Reach(joints[:, leg.hip], (ankle_floor, toe_floor), farthest, float(np.linalg.norm(leg.toe)))
        legs.append(leg)
        stances.append(Stances.of(ankle, toe, ankle_low & ~gap, toe_low & ~gap, reach, walking, cfg.shift))
    hand_over(stances, walking)
    feet = [_Foot(leg, joints[:, leg.ankle], joints[:, leg.foot], glob[:, leg.ankle], *st.pins(cfg.ease))
            for leg, st in zip(legs, stances)]
    front = glob[:, 0, :, 2]  # the pelvis's front, whichever way the body lies
    # The end frames are the anchors: their legs stay as they are, and the change eases in from them.
    hold = np.maximum(_fade(len(trans), cfg.ease), _fade(len(trans), cfg.ease)[::-1])
    fastest = _swing_limit(trans, motion.fps, cfg)
    drop = _reaching_drop(feet, joints, ankle_floor, cfg) * walks * (1 - hold)
    trans = trans - drop[:, None] * [0.0, 0.0, 1.0]
    joints = joints - drop[:, None, None] * [0.0, 0.0, 1.0]
    for side, foot, other in (("left", feet[0], feet[1]), ("right", feet[1], feet[0])):
        leg, ankle, toe = foot.leg, foot.ankle, foot.toe
        toe_floor = ankle_floor + (skel.offsets.double().numpy()[leg.foot][1])
        target = ankle.copy()
        # A rolling foot (toe down, heel up) keeps its toe where it is: the ankle moves with it.
        roll = foot.t_w * (1 - foot.a_w)
        from_toe = np.concatenate([foot.t_pin, toe[:, 2:]], 1) - (foot.g_ankle @ leg.toe)
        target[:, :2] += roll[:, None] * (from_toe[:, :2] - target[:, :2])
        target[:, :2] += foot.a_w[:, None] * (foot.a_pin - target[:, :2])
        # A foot in stance stands on the floor: the network holds one 3-8 cm up as often as not, most of all
        # while the other lands, and a body on a hovering foot glides.
        toe_down = toe_floor - (foot.g_ankle @ leg.toe)[:, 2]
        target[:, 2] += roll * (toe_down - target[:, 2])
        target[:, 2] += foot.a_w * (ankle_floor - target[:, 2])
        limit = fastest
        if motion.contacts is not None:  # between two of its stances the foot swings from one to the next
            gap, xy, z = _swings(target[:, :2], foot.stands, ankle_floor, motion.fps, cfg)
            target[gap, :2], target[gap, 2] = xy[gap], np.maximum(target[gap, 2], z[gap])
            # A swing may go as fast as it must to land on time, up to cfg.swing_speed: held to the pelvis's
            # pace, a quarter of the landing feet were still 2-10 cm short of their place and slid onto it.
            arc = np.linalg.norm(np.diff(xy, axis=0), axis=1) * (gap[1:] | gap[:-1])
            limit = np.maximum(fastest, np.minimum(arc, cfg.swing_speed / motion.fps))
        target[:, 2] = np.maximum(target[:, 2], ankle_floor - 0.005)
        # A foot that moves fast near the floor is swinging, not standing: lift it clear of the floor, as
        # far as the other foot stands (a body whose feet both glide stays on the floor, gliding).
        swing = np.maximum(np.maximum(ankle_floor - ankle[:, 2], toe_floor - toe[:, 2]) + cfg.clearance, 0.0)
        swing *= (horizontal_speed(ankle) >= cfg.stance_speed) * (1 - foot.stands) * other.stands
        target[:, 2] += np.convolve(swing, np.ones(5) / 5, mode="same")
        # A flat foot (both down) turns so its toe points at the toe's pin, keeping both joints still.
        toe_goal = np.concatenate([foot.t_pin, toe[:, 2:] + foot.t_w[:, None] * (toe_floor - toe[:, 2:])], 1)
        g_ankle = turn_towards(foot.g_ankle, leg.toe, toe_goal - target, foot.a_w * foot.t_w * (1 - hold))
        # ...and stands on its sole: the network tips a standing foot onto an edge (7 degrees at the 75th
        # percentile of walking stances, 30 at the 95th), the edge 1-4 cm in the floor.
        g_ankle = levelled(g_ankle, leg.toe, foot.a_w * foot.t_w * (1 - hold))
        length = np.linalg.norm(leg.thigh) + np.linalg.norm(leg.shin)
        g_ankle = kept_above(target, g_ankle, leg.toe, toe_floor)
        unrolled = g_ankle
        target, g_ankle = _rolled(target, unrolled, joints[:, leg.hip], leg.toe, cfg.reach * length, foot.stands)
        target += hold[:, None] * (ankle - target)
        target = rate_limited(target, np.maximum(np.linalg.norm(np.diff(ankle, axis=0), axis=1), limit))
        # The ball too: pitching the foot (onto its ball, or up off the floor) must not flick it faster.
        ball = rate_limited(target + g_ankle @ leg.toe, np.maximum(np.linalg.norm(np.diff(toe, axis=0), axis=1),
                                                                    limit))
        g_ankle = turn_towards(g_ankle, leg.toe, ball - target, np.ones(len(target)))
        solved = leg_ik(leg, rot[:, 0], trans, target, g_ankle, knee_bend(joints, leg, front),
                        keep=(rot[:, leg.hip], rot[:, leg.knee]))
        # A rolling foot bends at its ball: the toes stay as they were, and never go into the floor.
        tip, tip_floor = anny_body().toe_tip(side, motion.phenotype)
        toes = kept_above(target + g_ankle @ leg.toe, unrolled @ rot[:, leg.foot], tip, tip_floor)
        toes = np.swapaxes(g_ankle, -1, -2) @ toes
        # The anchors' legs exactly as they are: the knee's lean to the front gives them back only nearly.
        for joint, r in zip((leg.hip, leg.knee, leg.ankle, leg.foot), (*solved, toes)):
            rot[:, joint] = _turned_towards(r, rot[:, joint], hold)
    rotations = matrix_to_axis_angle(torch.from_numpy(rot)).numpy()
    return replace(motion, trans=trans, rotations=rotations)


def postoptimise(motion: Motion, sdf: Field | None, start: PoseAnchor | None, end: PoseAnchor | None,
                 cfg: PostOptConfig = PostOptConfig(), path: np.ndarray | None = None) -> Motion:
    """The clean-up in order: the path corridor (when the planned path is given), push-out (when an
    SDF is given), foot planting, feet onto the furniture they are over (with an SDF), exact ends, calmed
    arms, more time where a joint is still too fast, bend-out and settle (with an SDF)."""
    out = match_ends(motion, start, end, cfg.blend)
    if path is not None:
        out = keep_to_path(out, path, sdf, cfg)
    if sdf is not None:
        out = push_out(out, sdf, cfg)
    out = plant_feet(out, cfg)
    if sdf is not None:
        out = lift_feet(out, sdf, cfg.lift)
    if sdf is not None and cfg.repush:
        out = push_out(out, sdf, cfg)
    out = calm_arms(match_ends(out, start, end, cfg.final_blend), cfg.arm_speed, cfg.arm_smooth)
    # After the bend-out, retiming would interpolate across its bends: a foot passing between two bent poses
    # went 6.6 cm into the floor.
    out = retime(out, limbs_only=True)
    if sdf is None:
        return out
    return settle(bend_out(out, sdf, start is not None, end is not None, cfg), sdf, cfg)


def settle(motion: Motion, sdf: Field, cfg: PostOptConfig) -> Motion:
    """Lower the frames that still float more than float_tolerance to settle_to above what is nearest,
    smoothly, the ends fixed; never further down than the nearest vertex is from the scene (a distance
    field's value is at most the vertical gap), so nothing goes in. What is nearest may be beside the body
    rather than under it, so lowering takes out less than it moves: a few passes."""
    trans = motion.trans.astype(np.float64).copy()
    for _ in range(cfg.settle_passes):
        with torch.no_grad():
            posed = anny_body().forward(replace(motion.pose(), trans=torch.from_numpy(trans)), motion.phenotype,
                                        topology="scoring")
            clear = sdf(posed.vertices.float()).amin(1).double().numpy()
        want = np.where(clear > cfg.float_tolerance, clear - cfg.settle_to, 0.0)
        want[[0, -1]] = 0.0
        if not want.any():
            break
        # Wanted drops spread over their neighbours, held under how far each frame may go (taken over the
        # same neighbours, so smoothing the capped drop keeps it under): a cap met frame by frame would
        # follow the gait's clearance from step to step, and the pelvis would jerk with it.
        reach = 2 * cfg.ease + 1
        cap = minimum_filter1d(np.maximum(clear - cfg.float_target, 0.0), reach)
        drop = gaussian_filter1d(np.minimum(gaussian_filter1d(maximum_filter1d(want, reach), cfg.ease / 2), cap),
                                 cfg.ease / 2)
        # A frame that touches down between floating ones holds the smooth drop back: what would still float
        # near the scene-fit bound then goes down on its own.
        rest = clear - drop
        drop += np.where(rest > cfg.float_limit, rest - cfg.settle_to, 0.0)
        drop[[0, -1]] = 0.0
        trans[:, 2] -= drop
    # Frame by frame, the drops above lowered a body 10 cm in one frame (a teleport, and a fall where it got
    # up): the drop changes no faster than settle_speed, and is never more than wanted. At the push-out's
    # 0.5 m/s a frame floating 3 cm between touching ones could not come down.
    lowered = lipschitz_below(motion.trans[:, 2] - trans[:, 2], cfg.settle_speed / motion.fps)
    return replace(motion, trans=np.column_stack([motion.trans[:, :2], motion.trans[:, 2] - lowered]))


def bend_out(motion: Motion, sdf: Field, fix_first: bool, fix_last: bool, cfg: PostOptConfig) -> Motion:
    """The limbs still inside the scene bent out of it (core.body.clearance); fixed ends stay as they are."""
    fixed = np.zeros(len(motion), bool)
    fixed[0], fixed[-1] = fix_first, fix_last
    rot = axis_angle_to_matrix(torch.from_numpy(motion.rotations).float()).numpy()
    standing = ~_over_furniture(sdf, motion.trans[:, :2].astype(np.float64))
    bent = clear_limbs(motion.trans, rot, motion.phenotype, sdf, standing, fixed, cfg.limbs, motion.fps)
    rotations = motion.rotations.copy()
    changed = np.flatnonzero(np.abs(bent - rot).reshape(len(motion), -1).max(1) > 0)
    rotations[changed] = matrix_to_axis_angle(torch.from_numpy(bent[changed]).double()).numpy()
    return replace(motion, rotations=rotations)

