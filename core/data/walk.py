"""Procedural walking along any 2D path, with planted feet.

The pelvis travels the path by arc length σ with an ease-in/ease-out speed profile. Footprints are
laid along the path and every gait event is defined in σ, not in time, so feet stay still when
the body slows or stops. Each foot is either flat on its print, rolling over its toe (heel off, the
toe joint fixed) or swinging to its next print; the leg IK then turns those targets into joint
rotations. Arms swing against the legs, proportional to the feet's separation.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import torch
from scipy.ndimage import gaussian_filter1d
from scipy.spatial.transform import Rotation

from core.body.anny_body import anny_body
from core.body.skeleton import INDEX, NUM_JOINTS, Skeleton, standing_root
from core.data.legik import Leg, flat_ankle_height, leg_ik
from core.data.motion import FPS, Motion


# Between furniture, not along a street: people walk 0.8-1.2 m/s indoors (the real walk clips 0.9). Faster, a
# swinging foot passes 4.5 m/s (it peaks near 3.8x the pelvis speed, in the clips too).
WALK_SPEEDS = (0.8, 1.2)  # m/s


@dataclass(frozen=True)
class WalkStyle:
    """Per-sample variation of one walk."""

    speed: float = 1.2  # m/s cruising
    step: float = 0.65  # m between consecutive footprints
    width: float = 0.18  # m between left and right prints
    lift: float = 0.09  # m swing-foot clearance
    arm_swing: float = 0.16  # rad of shoulder swing per 0.3 m of foot separation (about 20 degrees each way)
    lean: float = 0.06  # rad forward trunk lean
    ramp: float = 0.8  # s to speed up / slow down

    @classmethod
    def sample(cls, rng: np.random.Generator) -> "WalkStyle":
        speed = rng.uniform(*WALK_SPEEDS)
        # Step length grows with speed (cadence 1.55-1.85 steps/s over 0.8-1.2 m/s, as people walk).
        step = 0.52 + 0.2 * (speed - 0.8) / 0.6 + rng.normal(0, 0.02)
        return cls(speed, float(step), rng.uniform(0.14, 0.22), rng.uniform(0.06, 0.12),
                   rng.uniform(0.11, 0.21), rng.uniform(0.02, 0.1), rng.uniform(0.6, 1.0))


def _arc(path: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    keep = np.concatenate([[True], seg > 1e-6])
    path = path[keep]
    return path, np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])


def _at(path: np.ndarray, s: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    return np.stack([np.interp(sigma, s, path[:, 0]), np.interp(sigma, s, path[:, 1])], axis=-1)


def _headings(path: np.ndarray, s: np.ndarray, sigma: np.ndarray, smooth: float) -> np.ndarray:
    """Tangent heading at σ, looking a little ahead and smoothed so the body turns before a corner."""
    ahead = _at(path, s, np.clip(sigma + smooth, 0, s[-1])) - _at(path, s, np.clip(sigma - smooth, 0, s[-1]))
    h = np.unwrap(np.arctan2(ahead[:, 1], ahead[:, 0]))
    return h


def _speed_profile(length: float, style: WalkStyle, fps: float, hold: float = 0.3) -> np.ndarray:
    """σ per frame: stand `hold` s, ease in, cruise, ease out, stand."""
    v, ramp = style.speed, style.ramp
    if v * ramp > length:  # too short to reach cruising speed
        v = length / ramp
    cruise = (length - v * ramp) / v
    t = np.arange(0, hold + 2 * ramp + cruise + hold, 1 / fps)
    u = t - hold
    # Smoothstep speed ramps: distance covered during a ramp is v * ramp / 2.
    def ramp_dist(x):
        x = np.clip(x / ramp, 0, 1)
        return v * ramp * (x ** 3 - x ** 4 / 2)
    braking = ramp - np.clip(u - ramp - cruise, 0, ramp)
    sigma = ramp_dist(u) + v * np.clip(u - ramp, 0, cruise) + (v * ramp / 2 - ramp_dist(braking))
    return np.clip(sigma, 0, length)


@dataclass
class _Steps:
    side: np.ndarray  # (K,) 0 left, 1 right
    at: np.ndarray  # (K,) arc length of each print
    land: np.ndarray  # (K,) σ at which the swing onto it ends (-inf for the initial prints)
    lift: np.ndarray  # (K,) σ at which the foot leaves this print (inf for the final prints)


def _plan_steps(length: float, step: float) -> _Steps:
    """Both feet start side by side at σ=0; the right foot steps first, half a step (a person setting off
    from standing does: a full first step left the other foot a step behind the pelvis, where the leg cannot
    reach down to it, so it rose off the floor before the first one landed); both end side by side at
    σ=length."""
    double, swing = 0.1 * step, 0.9 * step
    side, at, land = [0, 1], [0.0, 0.0], [-np.inf, -np.inf]
    end = -double - 0.5 * step  # σ where the last swing ended: the first (as the pelvis sets off) is half a step
    foot = 1
    while end + 1.45 * step <= length:  # a print short of the end point: the two closing steps bring the feet to it
        end += step
        side.append(foot)
        at.append(end + 0.45 * step)  # a foot lands ahead of the pelvis
        land.append(end)
        foot = 1 - foot
    # Closing steps: this foot, then the other, come beside the end point within the σ that is left, shared
    # by how far each foot has to go (the rear foot's is the longer: an equal share swung it half as fast
    # again as a stride).
    last = {f: max(a for a, sd in zip(at, side) if sd == f) for f in (0, 1)}
    gaps = np.array([length - last[foot], length - last[1 - foot]]) + 1e-6
    shares = (length - max(end, 0.0)) * gaps / gaps.sum()
    for f, share in zip((foot, 1 - foot), shares):
        end = max(end, 0.0) + share
        side.append(f)
        at.append(length)
        land.append(end)
    side, at, land = np.array(side), np.array(at), np.array(land)
    lift = np.full(len(side), np.inf)
    for i in range(len(side)):
        nxt = np.flatnonzero((side == side[i]) & (np.arange(len(side)) > i))
        if len(nxt):
            gap = land[nxt[0]] - max(land[i], 0.0)
            lift[i] = land[nxt[0]] - min(swing, 0.9 * gap)
            # Never both feet in the air: a foot leaves only once the other has landed (the closing steps
            # are short, and a swing sized by its own gap left before the other foot was down).
            other = land[(side != side[i]) & (land < land[nxt[0]])]
            if len(other):
                lift[i] = max(lift[i], min(other.max() + 0.05 * step, land[nxt[0]] - 0.05 * step))
    return _Steps(side, at, land, lift)


def _foot_rotation(heading: np.ndarray, pitch: np.ndarray) -> np.ndarray:
    """Global rotation of an ankle joint for a foot facing `heading` with its heel raised by `pitch`."""
    upright = standing_root(torch.as_tensor(heading, dtype=torch.float64)).numpy()
    # In SMPL body axes a heel-up toe-down pitch is a rotation about the lateral x axis.
    return upright @ Rotation.from_rotvec(np.outer(pitch, [1.0, 0.0, 0.0])).as_matrix()


@dataclass(frozen=True)
class WalkEnds:
    """How the walk starts and ends: facing and feet of the standing poses it joins (None: the path's)."""

    start_heading: float | None = None
    end_heading: float | None = None
    start_feet: dict | None = None  # {"left": (x, y), "right": (x, y)} world ankle positions
    end_feet: dict | None = None


SCUFF = 0.05  # share of a swing at each end spent lifting / lowering the foot without travelling
TURN_DISTANCE = 0.8  # m of path over which the body turns from a given start/end facing to the path's...
TURN_FIRST = np.radians(30)  # ...unless it faces this far off the path: then it turns on the spot first (last)
END_CHORD = 0.4  # m of path whose chord is the direction a walk sets off in (arrives in)


def _wrap(a: np.ndarray | float) -> np.ndarray:
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def _with_ends(h: np.ndarray, sigma: np.ndarray, length: float, ends: WalkEnds) -> np.ndarray:
    """Blend the path heading into the given start and end facings near the two ends."""
    out = h.copy()
    near = min(TURN_DISTANCE, length / 2)
    if ends.start_heading is not None:
        w = 1 - np.clip(sigma / near, 0, 1) ** 2 * (3 - 2 * np.clip(sigma / near, 0, 1))
        out += w * _wrap(ends.start_heading - h[0])
    if ends.end_heading is not None:
        u = np.clip((sigma - (length - near)) / near, 0, 1)
        out += u * u * (3 - 2 * u) * _wrap(ends.end_heading - h[-1])
    return out


def walk_motion(path: np.ndarray, style: WalkStyle | None = None, rng: np.random.Generator | None = None,
                skeleton: Skeleton | None = None, fps: float = FPS, ends: WalkEnds = WalkEnds()) -> Motion:
    """A person standing at path[0] walks the (N, 2) polyline and stops at its end."""
    rng = rng or np.random.default_rng(0)
    style = style or WalkStyle.sample(rng)
    skeleton = skeleton or anny_body().skeleton()
    path, s = _arc(np.asarray(path, np.float64))
    length = s[-1]
    sigma = _speed_profile(length, style, fps)
    heading = _with_ends(_headings(path, s, sigma, 0.25), sigma, length, ends)
    pelvis_xy = _at(path, s, sigma)
    steps = _plan_steps(length, style.step)

    legs = {side: Leg.of(skeleton, side) for side in ("left", "right")}
    stand_h = anny_body().standing_pelvis_height()
    ankle_h = flat_ankle_height(skeleton, stand_h)

    # Footprints in the world: lateral offset from the path, facing the path there.
    print_xy = _at(path, s, steps.at)
    print_head = _with_ends(_headings(path, s, steps.at, 0.25), steps.at, length, ends)
    normal = np.stack([-np.sin(print_head), np.cos(print_head)], axis=-1)
    print_xy = print_xy + normal * (np.where(steps.side == 0, 0.5, -0.5) * style.width)[:, None]
    for feet, index in ((ends.start_feet, (0, 1)), (ends.end_feet, (-2, -1))):
        if feet is not None:  # the joined standing pose's own footprints
            for i in index:
                print_xy[i] = feet["left" if steps.side[i] == 0 else "right"]

    targets = {}
    for side_i, side in enumerate(("left", "right")):
        targets[side] = _foot_track(steps, side_i, sigma, print_xy, print_head, legs[side], ankle_h, style)

    # Pelvis: lowered so the leg reaches both prints in double support, leaning into the walk.
    speed = np.gradient(sigma) * fps
    z = stand_h - (REST_DROP + 0.04 * np.clip(speed / 1.6, 0, 1))
    lean = style.lean * np.clip(speed / style.speed, 0, 1)
    trans, rot = _pose_body(pelvis_xy, z, heading, lean, targets, style, skeleton)
    actions = np.where(speed < 0.1, "stand", "walk")  # standing still before setting off and after
    meta = {"generator": "walk", "speed": style.speed, "step": style.step, "length_m": float(length)}
    return Motion.from_matrices(trans, rot, fps=fps, actions=actions, meta=meta)


REST_DROP = 0.015  # m the pelvis of a person standing ready to walk sits below full height


def _pose_body(xy: np.ndarray, z: np.ndarray, heading: np.ndarray, lean: np.ndarray, targets: dict,
               style: WalkStyle, skeleton: Skeleton) -> tuple[np.ndarray, np.ndarray]:
    """Pelvis, legs solved onto the feet `targets` (side -> (ankle (N,3), foot rotation (N,3,3))), arms."""
    n = len(xy)
    yaw_sway = 0.06 * _separation(targets, heading)  # pelvis turns with the forward leg
    root = standing_root(torch.as_tensor(heading + yaw_sway)).numpy()
    root = root @ Rotation.from_rotvec(np.outer(lean, [1.0, 0.0, 0.0])).as_matrix()
    trans = np.column_stack([xy, z])
    rot = np.tile(np.eye(3), (n, NUM_JOINTS, 1, 1))
    rot[:, 0] = root
    forward = np.stack([np.cos(heading), np.sin(heading), np.zeros(n)], axis=-1)
    for side in ("left", "right"):
        leg = Leg.of(skeleton, side)
        ankle, foot_rot = targets[side]
        rot[:, leg.hip], rot[:, leg.knee], rot[:, leg.ankle] = leg_ik(leg, root, trans, ankle, foot_rot, forward)
    _upper_body(rot, targets, heading, style, yaw_sway)
    return trans, rot


TURN_STEP = np.pi / 3  # the most a person turns with one step on the spot
SHARP = np.radians(75)  # a path corner this sharp is taken by stopping and turning on the spot


def turn_in_place(xy: np.ndarray, heading_from: float, heading_to: float, feet: dict,
                  style: WalkStyle = WalkStyle(), skeleton: Skeleton | None = None, fps: float = FPS,
                  step_time: float = 0.45, end_feet: dict | None = None) -> Motion:
    """Turn on the spot at `xy`: alternate steps re-place the feet around the pelvis, the leading foot
    being the one on the side of the turn; `feet` are the starting ankle positions (side -> (x, y)),
    `end_feet` where each foot's last step puts it (around the pelvis when None)."""
    skeleton = skeleton or anny_body().skeleton()
    turn = float(_wrap(heading_to - heading_from))
    k = max(int(np.ceil(abs(turn) / TURN_STEP)), 1)
    order = ["left", "right"] if turn > 0 else ["right", "left"]
    sides = [order[i % 2] for i in range(k)] + [order[k % 2]]  # a closing step brings the other foot round
    stand_h = anny_body().standing_pelvis_height()
    ankle_h = flat_ankle_height(skeleton, stand_h)
    m = int(round(step_time * fps))
    n = m * len(sides) + 1
    t = np.arange(n) / m  # steps done
    head = heading_from + turn * np.clip(t / k, 0, 1)
    pos = {sd: np.tile([*feet[sd], ankle_h], (n, 1)) for sd in ("left", "right")}
    foot_head = {sd: np.full(n, heading_from) for sd in ("left", "right")}
    for i, sd in enumerate(sides):
        h_new = heading_from + turn * min((i + 1) / k, 1.0)
        lateral = 0.5 * style.width * (1 if sd == "left" else -1)
        goal = np.array([*(xy + lateral * np.array([-np.sin(h_new), np.cos(h_new)])), ankle_h])
        if end_feet is not None and sd not in sides[i + 1:]:  # this foot's last step
            goal[:2] = end_feet[sd]
        u = np.clip(t - i, 0, 1)
        v = np.clip((u - SCUFF) / (1 - 2 * SCUFF), 0, 1)
        travel = v * v * (3 - 2 * v)
        start, h0 = pos[sd][m * i].copy(), foot_head[sd][m * i]
        moving = t >= i
        pos[sd][moving] = start + (goal - start) * travel[moving, None]
        pos[sd][moving, 2] += 0.6 * style.lift * np.sin(np.pi * u[moving])
        foot_head[sd][moving] = h0 + (h_new - h0) * travel[moving]
    targets = {sd: (pos[sd], _foot_rotation(foot_head[sd], np.zeros(n))) for sd in ("left", "right")}
    z = np.full(n, stand_h - REST_DROP)
    trans, rot = _pose_body(np.tile(xy, (n, 1)), z, head, np.zeros(n), targets, style, skeleton)
    return Motion.from_matrices(trans, rot, fps=fps, actions=np.full(n, "stand"),
                                meta={"generator": "turn_in_place", "turn_deg": float(np.degrees(turn))})


def _corners(path: np.ndarray, window: float = 0.3) -> list[int]:
    """Indices of path vertices where the heading turns by more than SHARP within `window` metres."""
    path, s = _arc(path)
    idx = []
    for i in range(1, len(path) - 1):
        a = _at(path, s, np.array([max(s[i] - window, 0.0)]))[0]
        b = _at(path, s, np.array([min(s[i] + window, s[-1])]))[0]
        h_in, h_out = np.arctan2(*(path[i] - a)[::-1]), np.arctan2(*(b - path[i])[::-1])
        if abs(_wrap(h_out - h_in)) > SHARP and (not idx or s[i] - s[idx[-1]] > 2 * window):
            idx.append(i)
    return idx


def walk_path(path: np.ndarray, style: WalkStyle | None = None, rng: np.random.Generator | None = None,
              fps: float = FPS, ends: WalkEnds = WalkEnds()) -> Motion:
    """Walk any polyline: smooth bends are walked through, corners sharper than SHARP are taken by
    stopping, turning on the spot and walking on, and a start or end facing more than TURN_FIRST off
    the path is turned from (to) on the spot rather than walked off sideways."""
    from core.data.segments import feet_xy, join  # segments composes walks; import here, not at load

    rng = rng or np.random.default_rng(0)
    style = style or WalkStyle.sample(rng)
    path, s = _arc(np.asarray(path, np.float64))
    # The directions the body sets off and arrives in, over END_CHORD of path: a planned path's first or
    # last vertex can sit a few centimetres aside (snapped onto its anchor), and that kink's own direction
    # had the body walk its last steps sideways to face it.
    chord = min(END_CHORD, s[-1] / 2)
    ends_xy = _at(path, s, np.array([0.0, chord, s[-1] - chord, s[-1]]))
    first, last = (float(np.arctan2(*(b - a)[::-1])) for a, b in (ends_xy[:2], ends_xy[2:]))
    before = after = None
    if ends.start_heading is not None and abs(_wrap(ends.start_heading - first)) > TURN_FIRST:
        feet = ends.start_feet or _stance(path[0], ends.start_heading, style)
        before = turn_in_place(path[0], ends.start_heading, first, feet, style, fps=fps)
        ends = replace(ends, start_heading=first, start_feet=feet_xy(before, -1))
    if ends.end_heading is not None and abs(_wrap(ends.end_heading - last)) > TURN_FIRST:
        after = (ends.end_heading, ends.end_feet)
        ends = replace(ends, end_heading=last, end_feet=None)
    walk = _walk_legs(path, style, rng, fps, ends)
    if after is not None:
        turn = turn_in_place(walk.trans[-1, :2], last, after[0], feet_xy(walk, -1), style, fps=fps, end_feet=after[1])
        walk = join(walk, turn)
    return walk if before is None else join(before, walk)


def _stance(xy: np.ndarray, heading: float, style: WalkStyle) -> dict:
    """Where a person standing at `xy` facing `heading` has their feet."""
    normal = np.array([-np.sin(heading), np.cos(heading)])
    return {"left": xy + 0.5 * style.width * normal, "right": xy - 0.5 * style.width * normal}


def _walk_legs(path: np.ndarray, style: WalkStyle, rng: np.random.Generator, fps: float, ends: WalkEnds) -> Motion:
    """The path walked leg by leg between its sharp corners, turning on the spot at each."""
    from core.data.segments import feet_xy, join

    cuts = _corners(path)
    if not cuts:
        return walk_motion(path, style, rng, fps=fps, ends=ends)
    legs = [path[: cuts[0] + 1]] + [path[a:b + 1] for a, b in zip(cuts, cuts[1:] + [len(path) - 1])]
    motion, start = None, ends
    for j, leg in enumerate(legs):
        last = j == len(legs) - 1
        leg_ends = WalkEnds(start.start_heading, ends.end_heading if last else None, start.start_feet,
                            ends.end_feet if last else None)
        piece = walk_motion(leg, style, rng, fps=fps, ends=leg_ends)
        motion = piece if motion is None else join(motion, piece)
        if last:
            break
        h_in = float(np.arctan2(*(leg[-1] - leg[-2])[::-1]))
        h_out = float(np.arctan2(*(legs[j + 1][1] - legs[j + 1][0])[::-1]))
        turn = turn_in_place(leg[-1], h_in, h_out, feet_xy(motion, -1), style, fps=fps)
        motion = join(motion, turn)
        start = WalkEnds(start_heading=h_out, start_feet=feet_xy(motion, -1))
    motion.meta = {"generator": "walk", "speed": style.speed, "step": style.step, "turns_on_the_spot": len(cuts),
                   "length_m": float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())}
    return motion


def _foot_track(steps: _Steps, side: int, sigma: np.ndarray, print_xy: np.ndarray, print_head: np.ndarray,
                leg: Leg, ankle_h: float, style: WalkStyle) -> tuple[np.ndarray, np.ndarray]:
    """Ankle position and ankle-joint rotation of one foot for every frame."""
    mine = np.flatnonzero(steps.side == side)
    n = len(sigma)
    ankle, pitch, head = np.zeros((n, 3)), np.zeros(n), np.zeros(n)
    roll = 0.3 * style.step  # σ over which the heel rises before toe-off
    max_pitch = 0.5
    for a, b in zip(mine[:-1], mine[1:]):
        lift, land = steps.lift[a], steps.land[b]
        # Stance on print a (flat, then rolling over the toe), then swing to print b.
        on = (sigma >= (steps.land[a] if np.isfinite(steps.land[a]) else -np.inf)) & (sigma < lift)
        flat_xyz = np.array([*print_xy[a], ankle_h])
        u_roll = np.clip((sigma - (lift - roll)) / roll, 0, 1)
        rot_a = _foot_rotation(np.full(n, print_head[a]), max_pitch * u_roll)
        toe_world = flat_xyz + _foot_rotation(np.array([print_head[a]]), np.zeros(1))[0] @ leg.toe
        rolled = toe_world - np.einsum("nij,j->ni", rot_a, leg.toe)
        ankle[on], pitch[on], head[on] = rolled[on], (max_pitch * u_roll)[on], print_head[a]
        sw = (sigma >= lift) & (sigma < land)
        u = np.clip((sigma - lift) / max(land - lift, 1e-6), 0, 1)
        e = u * u * (3 - 2 * u)
        # The foot rises before it travels and comes down after, so the toe leaves and meets the floor
        # vertically (no scuffing at toe-off or touch-down).
        v = np.clip((u - SCUFF) / (1 - 2 * SCUFF), 0, 1)
        travel = v * v * (3 - 2 * v)
        start = toe_world - _foot_rotation(np.array([print_head[a]]), np.array([max_pitch]))[0] @ leg.toe
        end = np.array([*print_xy[b], ankle_h])
        pos = start + (end - start) * travel[:, None]
        # A closing step that only brings a foot beside the other lifts it less (down to half).
        lift_h = style.lift * np.clip(np.linalg.norm(end[:2] - start[:2]) / (0.5 * style.step), 0.5, 1.0)
        pos[:, 2] += lift_h * np.sin(np.pi * u)
        ankle[sw], pitch[sw] = pos[sw], (max_pitch * (1 - e) ** 2)[sw]
        head[sw] = (print_head[a] + (print_head[b] - print_head[a]) * e)[sw]
    last = mine[-1]
    done = sigma >= steps.land[last]
    ankle[done] = [*print_xy[last], ankle_h]
    pitch[done], head[done] = 0.0, print_head[last]
    return ankle, _foot_rotation(head, pitch)


def _separation(targets: dict, heading: np.ndarray) -> np.ndarray:
    """Left ankle ahead of the right, along the heading, in metres (signed)."""
    fwd = np.stack([np.cos(heading), np.sin(heading)], axis=-1)
    return np.sum((targets["left"][0][:, :2] - targets["right"][0][:, :2]) * fwd, axis=-1)


def _upper_body(rot: np.ndarray, targets: dict, heading: np.ndarray, style: WalkStyle, yaw_sway: np.ndarray) -> None:
    sep = gaussian_filter1d(_separation(targets, heading), 2.0)
    swing = style.arm_swing * sep / 0.3  # rad; the left arm swings forward when the right leg does
    for side, sign in (("left", 1.0), ("right", -1.0)):
        lower = Rotation.from_rotvec([0.0, 0.0, -sign * np.radians(75)]).as_matrix()
        # +x rotation swings a hanging arm back: the left arm goes back as the left foot goes ahead.
        fwd_swing = Rotation.from_rotvec(np.outer(sign * swing, [1.0, 0.0, 0.0])).as_matrix()
        rot[:, INDEX[f"{side}_shoulder"]] = fwd_swing @ lower
        bend = np.radians(12) + np.clip(sign * -swing, 0, None) * 0.6
        rot[:, INDEX[f"{side}_elbow"]] = Rotation.from_rotvec(np.outer(-sign * bend, [0.0, 1.0, 0.0])).as_matrix()
    # The trunk turns against the pelvis so the shoulders stay square to the path.
    counter = Rotation.from_rotvec(np.outer(-yaw_sway / 2, [0.0, 1.0, 0.0])).as_matrix()
    rot[:, INDEX["spine2"]] = counter
    rot[:, INDEX["spine3"]] = counter
