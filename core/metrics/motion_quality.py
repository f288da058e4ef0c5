"""How natural a motion is, read the way any reader of its exported files would: from its joints
(forward kinematics of the SMPL-22 skeleton, what a BVH holds) and its skinned mesh.

Per frame: the largest joint displacement (a *pop*), the root's turn (a *spin*), the pelvis's
displacement (a *teleport*), how far the feet and the body are *under what supports them*, and how high
the trunk and legs are over what is under them (a body *floating*: a hand on a sofa's back does not hold up
a body lying flat in the air). That depth is measured from above: the floor's top surface as a height
field (so a point under a floor slab of any thickness is under the floor, which a signed distance cannot
see once it is past the slab's middle) plus the scene's signed distance for everything thick (seats,
mattresses, walls).

Per walking stretch (the pelvis faster than WALK_SPEED for at least STRETCH_SECONDS): speed, step
length, cadence, the share of frames with a planted foot, how fast the lower foot slides while it is
on the ground (skating), foot lifts per second, pelvis jerk, and how far the body faces away from
where it goes. Per transition (getting up from, or settling into, a sit, lie or squat): how long it
takes, how fast the pelvis drops, and whether it settles at all before the motion ends.

Every threshold is a speed (m/s, degrees/s), so a clip at another frame rate is judged the same.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np
import torch
from scipy.ndimage import gaussian_filter1d, uniform_filter1d
from scipy.spatial.transform import Rotation

from core.body.anny_body import anny_body
from core.body.skeleton import INDEX, heading_of
from core.data.motion import Motion
from core.metrics.physical import FOOT_JOINTS, grounded_heights, joints_of, trunk_upright
from core.runs import run_flags, true_runs
from core.scene.support import Support


@dataclass(frozen=True)
class QualityBounds:
    """What a natural motion stays within (speeds, so any frame rate reads the same)."""

    pop_speed: float = 4.5  # m/s of any joint: 15 cm in one frame at 30 fps
    spin_speed: float = 900.0  # degrees/s of the root: 30 degrees in one frame at 30 fps
    teleport_speed: float = 3.0  # m/s of the pelvis: 10 cm in one frame at 30 fps, faster than any walk
    feet_under: float = 0.02  # m a foot vertex may be under what supports it on a few frames...
    feet_under_max: float = 0.03  # ...and on none beyond this
    # m the trunk and legs may all be over what is under them: nobody here jumps, and hands hold a body up only
    # low over the floor (the real face-down get-up's trunk and legs are up to 10 cm over it on its hands)
    float_max: float = 0.15
    fall_speed: float = 2.0  # m/s the pelvis may drop at (the real get-ups reach 1.6): faster is a fall
    step_length: tuple[float, float] = (0.5, 0.8)  # m, real walking
    cadence: tuple[float, float] = (1.5, 2.1)  # steps/s
    planted_share: float = 0.95  # share of walking frames with a planted foot
    skate: float = 0.01  # m/frame at 30 fps: the lower foot's mean slide while on the ground
    facing_p95: float = 25.0  # degrees between facing and travel, 95th percentile
    sit_seconds: tuple[float, float] = (0.6, 2.5)  # sitting or squatting down, standing up
    getup_seconds: tuple[float, float] = (2.0, 6.0)  # lying down, getting up from lying


WALK_SPEED = 0.3  # m/s of pelvis speed (smoothed) above which a body walks
STRETCH_SECONDS = 2.0  # walking this long or longer is a walking stretch
FACING_SPEED = 0.5  # m/s: slower than this, facing against travel is not judged (turns on the spot)
CONTACT = 0.03  # m: a foot joint this close to its flat-standing height over the floor is on the ground
PLANT_SPEED = 0.7  # m/s: a foot joint on the ground and slower than this is planted (2.3 cm/frame at 30 fps: a heel
# landing in the real clips slides up to 2 cm)
LIFT = 0.05  # m above its flat-standing height: a foot this high has been lifted clear
ON_FLOOR = 0.1  # m above its flat-standing height over the floor: a foot this low stands on the floor (not a bed)
UPRIGHT_MARGIN = 0.03  # m under its walking height (or highest) nearby that a pelvis is still upright
# s before settling in (after getting up) in which the pelvis's highest is looked for: longer than the slowest
# get-up (a body on its side may lie higher than it sits on the edge of the bed)
UPRIGHT_SECONDS = 8.0
TOP_SECONDS = 1.0  # s next to the upright frame at which a sit-down starts (a stand-up ends) searched for its top
REST_SECONDS = 0.2  # s a settled body rests before its motion ends (else it is cut off mid-way)
STILL = 0.05  # m every joint stays within of its rest position while a body has not started to get up
# m/s: a joint still moving faster than this is not at rest yet (easing into a shallow squat, the last 5 cm of a
# 20 cm descent are within STILL of the rest pose)
STILL_SPEED = 0.1
FEET = {"left": ("left_ankle", "left_foot"), "right": ("right_ankle", "right_foot")}  # ankle, then ball
SWING_JOINTS = [INDEX[j] for side in FEET.values() for j in side]
DOWN = {"sit": "sit-down", "squat": "squat-down", "lie": "lie-down"}
UP = {"sit": "stand-up", "squat": "rise", "lie": "get-up"}


# --- the report ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class WalkStretch:
    start: int  # first frame
    stop: int  # one past the last
    seconds: float
    speed: float  # m/s, mean pelvis speed over the floor
    step_length: float  # m between successive footfalls along the travel direction (median); NaN without two
    cadence: float  # steps (footfalls of alternating feet) per second
    planted_share: float  # share of frames in which at least one foot is planted
    skate: float  # m/s, mean horizontal speed of the lower foot while it is on the ground
    lifts_per_second: float  # times a foot rises LIFT clear of the ground, per second
    jerk: float  # m/s^3, mean magnitude of the pelvis's third derivative
    facing_p95: float  # degrees between facing and travel, 95th percentile (frames faster than FACING_SPEED)
    height: float  # the pelvis's median height over the floor, as a share of its standing height


@dataclass(frozen=True)
class Transition:
    kind: str  # stand-up, sit-down, get-up, lie-down, rise, squat-down
    start: int
    stop: int  # the frame it was upright (up) or came to rest (down); the last frame when it did not
    seconds: float
    fall_speed: float  # m/s, the fastest the pelvis drops in it
    settled: bool  # it came to rest (down) or got upright (up) before the motion ended


@dataclass
class MotionQuality:
    fps: float
    joint_step: np.ndarray  # (T,) m, the largest joint displacement from the previous frame (0 at frame 0)
    fastest: np.ndarray  # (T,) index of the joint that moved it
    root_turn: np.ndarray  # (T,) degrees the root turns from the previous frame
    pelvis_step: np.ndarray  # (T,) m
    feet_under: np.ndarray  # (T,) m the deepest foot vertex is under what supports it
    body_under: np.ndarray  # (T,) m the same over every vertex
    body_over: np.ndarray  # (T,) m the lowest of the trunk and legs is over what is straight under it (to 1 m)
    planted: np.ndarray  # (T, 2) left and right foot planted
    stretches: list[WalkStretch]
    transitions: list[Transition]
    bounds: QualityBounds = field(default_factory=QualityBounds)

    def __len__(self) -> int:
        return len(self.joint_step)

    # --- per-frame events ---------------------------------------------------------------------

    @property
    def pops(self) -> np.ndarray:
        return self.joint_step * self.fps > self.bounds.pop_speed

    @property
    def stride_pops(self) -> np.ndarray:
        """The pops of a swinging foot in a walking stretch whose pelvis does not jump: a brisk walk's swing
        outruns the pop bound (the real walks at 0.93 m/s swing a foot at 3.5-3.8 m/s, four times the
        pelvis)."""
        walking = run_flags([(s.start, s.stop) for s in self.stretches], len(self))
        return self.pops & walking & np.isin(self.fastest, SWING_JOINTS) & ~self.teleports

    @property
    def spins(self) -> np.ndarray:
        return self.root_turn * self.fps > self.bounds.spin_speed

    @property
    def teleports(self) -> np.ndarray:
        return self.pelvis_step * self.fps > self.bounds.teleport_speed

    @property
    def sinks(self) -> np.ndarray:
        return self.feet_under > self.bounds.feet_under

    @property
    def floats(self) -> np.ndarray:
        return self.body_over > self.bounds.float_max

    def failures(self) -> list[str]:
        """One sentence per bound this motion breaks (empty: natural by every measure here)."""
        b, out = self.bounds, []
        for name, flags in (("pop", self.pops), ("spin", self.spins), ("teleport", self.teleports)):
            if flags.any():
                out.append(f"{int(flags.sum())} {name}(s), first at frame {int(np.argmax(flags))}")
        if self.sinks.mean() > 0.005 or self.feet_under.max(initial=0.0) > b.feet_under_max:
            out.append(f"feet under their support on {100 * self.sinks.mean():.1f} % of frames, "
                       f"{100 * self.feet_under.max(initial=0.0):.1f} cm at worst")
        if self.floats.any():
            out.append(f"the trunk and legs held up by nothing on {int(self.floats.sum())} frames, first at frame "
                       f"{int(np.argmax(self.floats))}, {100 * self.body_over.max():.0f} cm up at worst")
        for s in self.stretches:
            checks = (("step length", s.step_length, b.step_length, "m"), ("cadence", s.cadence, b.cadence, "steps/s"))
            for name, v, (lo, hi), unit in checks:
                if not lo <= v <= hi:  # NaN fails too
                    out.append(f"walk at frames {s.start}-{s.stop}: {name} {v:.2f} {unit} outside {lo}-{hi}")
            if s.planted_share < b.planted_share:
                share = math.floor(1000 * s.planted_share) / 10  # rounded down: 94.96 % is not 95 %
                out.append(f"walk at frames {s.start}-{s.stop}: a foot planted in {share:.1f} % of frames, "
                           f"under {100 * b.planted_share:.0f} %")
            if s.skate / self.fps > b.skate:
                out.append(f"walk at frames {s.start}-{s.stop}: feet skate {100 * s.skate / self.fps:.1f} cm/frame")
            if s.facing_p95 > b.facing_p95:
                out.append(f"walk at frames {s.start}-{s.stop}: facing {s.facing_p95:.0f} degrees off travel")
        for t in self.transitions:
            lo, hi = b.getup_seconds if t.kind in ("get-up", "lie-down") else b.sit_seconds
            if not t.settled:
                out.append(f"{t.kind} from frame {t.start} does not settle before the motion ends")
            elif not lo <= t.seconds <= hi:
                out.append(f"{t.kind} at frames {t.start}-{t.stop} takes {t.seconds:.2f} s, outside {lo}-{hi} s")
            if t.fall_speed > b.fall_speed:
                out.append(f"{t.kind} at frames {t.start}-{t.stop}: the pelvis drops at {t.fall_speed:.1f} m/s")
        return out

    def summary(self) -> dict:
        """JSON-able figures: worst cases and percentiles, per stretch and per transition."""
        def pct(x: np.ndarray, q: float) -> float:
            return round(float(np.percentile(x, q)), 4) if len(x) else 0.0

        def clean(d: dict) -> dict:
            return {k: (None if isinstance(v, float) and not math.isfinite(v) else round(v, 4) if isinstance(v, float)
                        else v) for k, v in d.items()}

        return {
            "frames": len(self),
            "pops": int(self.pops.sum()), "pops_of_swinging_feet": int(self.stride_pops.sum()),
            "spins": int(self.spins.sum()), "teleports": int(self.teleports.sum()),
            "joint_step_max_m": pct(self.joint_step, 100), "root_turn_max_deg": pct(self.root_turn, 100),
            "pelvis_step_max_m": pct(self.pelvis_step, 100),
            "feet_under_m": {"p50": pct(self.feet_under, 50), "p99": pct(self.feet_under, 99),
                             "max": pct(self.feet_under, 100)},
            "frames_feet_under_2cm": int(self.sinks.sum()),
            "body_under_max_m": pct(self.body_under, 100),
            "floating_frames": int(self.floats.sum()), "body_over_max_m": pct(self.body_over, 100),
            "walking": [clean(asdict(s)) for s in self.stretches],
            "transitions": [clean(asdict(t)) for t in self.transitions],
            "failures": self.failures(),
        }


# --- measuring ----------------------------------------------------------------------------------


def _foot_vertices() -> np.ndarray:
    return np.flatnonzero(anny_body().foot_vertices("scoring"))


def _under(motion: Motion, support: Support, batch: int = 128) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(T,) each: how deep the feet and the body are under what supports them, and how high the lowest of
    the trunk and legs is over what is under it (every vertex: one in four missed those that touched, and read
    apartment seed 7's body, getting up from its bed, 35 cm up)."""
    feet = _foot_vertices()
    carried = ~anny_body().arm_vertices("scoring")
    out_feet, out_body, out_over = [], [], []
    with torch.no_grad():
        for a in range(0, len(motion), batch):
            frames = np.arange(a, min(a + batch, len(motion)))
            v = anny_body().forward(motion.pose(frames), motion.phenotype, topology="scoring").vertices.numpy()
            d = support.depth(v)
            out_feet.append(d[:, feet].max(1))
            out_body.append(d.max(1))
            out_over.append(support.height_over(v[:, carried]).min(1))
    return np.concatenate(out_feet), np.concatenate(out_body), np.concatenate(out_over)


def _root_turn(motion: Motion) -> np.ndarray:
    r = Rotation.from_rotvec(motion.rotations[:, 0].astype(np.float64))
    turn = np.zeros(len(motion))
    if len(motion) > 1:
        turn[1:] = np.degrees((r[1:] * r[:-1].inv()).magnitude())
    return turn


def _steps(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(T,) the largest displacement from the previous frame over x's (T, K, 3) points (or (T, 3)), and
    (T,) which point made it."""
    out, which = np.zeros(len(x)), np.zeros(len(x), int)
    if len(x) > 1:
        d = np.linalg.norm(np.diff(x, axis=0), axis=-1).reshape(len(x) - 1, -1)
        out[1:], which[1:] = d.max(1), d.argmax(1)
    return out, which


def _feet(joints: np.ndarray, grounded: dict[str, float], support: Support, fps: float):
    """Per foot (left, right): height over the ground of its lower joint (T,), its planted flag (T,)
    and the horizontal speed of its slowest joint on the ground (T,)."""
    height, planted, speed = [], [], []
    for side in ("left", "right"):
        h, v = [], []
        for name in FEET[side]:
            p = joints[:, INDEX[name]]
            ground = np.nan_to_num(support.floor_at(p[:, :2]), nan=0.0)
            h.append(p[:, 2] - ground - grounded[name])
            v.append(np.linalg.norm(np.gradient(p[:, :2], axis=0), axis=1) * fps if len(p) > 1 else np.zeros(len(p)))
        h, v = np.stack(h, 1), np.stack(v, 1)
        low = h < CONTACT
        height.append(h.min(1))
        planted.append((low & (v < PLANT_SPEED)).any(1))
        speed.append(np.where(low, v, np.inf).min(1))
    return np.stack(height, 1), np.stack(planted, 1), np.stack(speed, 1)


def _footfalls(planted: np.ndarray, joints: np.ndarray) -> list[tuple[int, int, np.ndarray]]:
    """(frame, foot, xy) at the start of each step: planted runs of 3 frames or more (gaps of one or two
    frames inside a run closed first), in time order, a foot planted again before the other was (a
    shuffle, not a step) kept as its first planting."""
    falls = []
    for foot, side in enumerate(("left", "right")):
        flags = planted[:, foot].copy()
        for a, b in true_runs(~flags):
            if 0 < a and b < len(flags) and b - a <= 2:
                flags[a:b] = True
        xy = joints[:, [INDEX[n] for n in FEET[side]], :2].mean(1)
        for a, b in true_runs(flags):
            if b - a >= 3 and a > 1:  # a foot already down when the stretch begins did not step there
                falls.append((int(a), foot, np.median(xy[a:b], axis=0)))
    steps = []
    for fall in sorted(falls, key=lambda f: f[0]):
        if not steps or steps[-1][1] != fall[1]:
            steps.append(fall)
    return steps


def _stretch(motion: Motion, joints: np.ndarray, a: int, b: int, feet_h: np.ndarray, planted: np.ndarray,
             feet_v: np.ndarray, pelvis_z: np.ndarray, stand: float) -> WalkStretch:
    fps = motion.fps
    pelvis = motion.trans[a:b].astype(np.float64)
    vel = np.gradient(pelvis[:, :2], axis=0) * fps
    speed = np.linalg.norm(vel, axis=1)
    falls = _footfalls(planted[a:b], joints[a:b])
    lengths = []
    for (f0, _, p0), (f1, _, p1) in zip(falls, falls[1:]):
        d = pelvis[f1, :2] - pelvis[f0, :2]
        lengths.append(abs(float(np.dot(p1 - p0, d / max(np.linalg.norm(d), 1e-9)))))
    # Two footfalls a frame apart (both feet set down together) say nothing of a rhythm: three or more do.
    span = (falls[-1][0] - falls[0][0]) / fps if len(falls) > 2 else 0.0
    cadence = (len(falls) - 1) / span if span > 0 else 0.0
    lower = feet_h[a:b].argmin(1)
    on_ground = feet_h[a:b][np.arange(b - a), lower] < CONTACT
    slide = feet_v[a:b][np.arange(b - a), lower][on_ground]
    lifts = sum(int(np.sum(np.diff((feet_h[a:b, k] > LIFT).astype(int)) == 1)) for k in range(2))
    jerk = np.linalg.norm(np.diff(pelvis, 3, axis=0), axis=1) * fps ** 3 if b - a > 3 else np.zeros(1)
    # Travel direction over half a second, so the sway of each step does not count as turning away.
    travel = gaussian_filter1d(vel, fps / 6, axis=0, mode="nearest")
    heading = heading_of(torch.from_numpy(_root_matrices(motion.rotations[a:b, 0]))).numpy()
    off = np.degrees(np.abs(np.angle(np.exp(1j * (np.arctan2(travel[:, 1], travel[:, 0]) - heading)))))
    judged = np.linalg.norm(travel, axis=1) > FACING_SPEED
    return WalkStretch(a, b, (b - a) / fps, float(speed.mean()), float(np.median(lengths)) if lengths else math.nan,
                       float(cadence), float(planted[a:b].any(1).mean()),
                       float(slide.mean()) if len(slide) else 0.0, lifts / ((b - a) / fps), float(jerk.mean()),
                       float(np.percentile(off[judged], 95)) if judged.any() else 0.0,
                       float(np.median(pelvis_z[a:b])) / stand)


def _root_matrices(rotvecs: np.ndarray) -> np.ndarray:
    return Rotation.from_rotvec(np.asarray(rotvecs, np.float64)).as_matrix()


def _walking(motion: Motion) -> np.ndarray:
    if len(motion) < 2:
        return np.zeros(len(motion), bool)
    speed = np.linalg.norm(np.gradient(motion.trans[:, :2].astype(np.float64), axis=0), axis=1) * motion.fps
    return gaussian_filter1d(speed, motion.fps / 10, mode="nearest") > WALK_SPEED


def _walks(motion: Motion) -> list[tuple[int, int]]:
    """The walking stretches' frames: walking for STRETCH_SECONDS or longer (a shorter run is a body
    moving over as it sits or gets up, or a shuffle)."""
    return [(a, b) for a, b in true_runs(_walking(motion)) if (b - a) / motion.fps >= STRETCH_SECONDS]


def _upright(z: np.ndarray, joints: np.ndarray, walking: np.ndarray, grounded: np.ndarray, rest: tuple[int, int],
             frames: slice) -> np.ndarray:
    """(len of `frames`,) a body stands or walks: its trunk upright (core.metrics.physical), its pelvis
    above the rest's lowest and within UPRIGHT_MARGIN of the height it walks at (the median over the
    `walking` stretches' frames among `frames`; its highest there when it does not walk). The trunk
    matters: a body on its side on a high bed has its pelvis as high as standing. The walk's height, not
    the highest: a body that stands tall at an anchor and walks 7 cm lower would otherwise be sitting
    down from the moment it set off. And on its feet (`grounded` (T,): a foot on the floor): a body
    kneeling up on a bed has its trunk upright and its pelvis as high as it walks, and has not got up. Above
    the rest's lowest only after a rest sitting up: lying on a high bed, the pelvis may be higher than it
    stands (apartment seed 9: 0.87-0.95 m lying, 0.84 m standing, and its get-up never ended)."""
    tall = trunk_upright(joints[frames]) & grounded[frames]
    zf = z[frames]
    if trunk_upright(joints[rest[0]:rest[1]]).mean() > 0.5:  # a body that sat (on a stool as high as it walks)
        tall &= zf > z[rest[0]:rest[1]].min() + UPRIGHT_MARGIN
    walks = tall & walking[frames]
    level = np.median(zf[walks]) if walks.any() else zf[tall].max() if tall.any() else np.inf
    return tall & (zf >= level - UPRIGHT_MARGIN)


def _transitions(motion: Motion, joints: np.ndarray, step: np.ndarray, z: np.ndarray, walking: np.ndarray,
                 grounded: np.ndarray) -> list[Transition]:
    """Up and down transitions at the anchors the motion's per-frame actions name (sit, lie, squat).

    A run of frames labelled with such actions (a lie may pass through sitting on the bed's edge) is one
    rest, a lie if it has one; it holds its anchor at the motion's first or last frame, or else where the
    body is stillest (to the millimetre a frame; of those, where the pelvis is lowest). Settling in runs
    from the last frame the body is upright (`_upright`, in the UPRIGHT_SECONDS before, or the top it
    lowers from just before that, `_at_the_top`) to the whole body coming to rest (every joint within STILL
    of the anchor's pose and slower than STILL_SPEED, and staying so REST_SECONDS at least, or it was cut
    off: a body lying back onto a bed has long reached the mattress's height with its pelvis); getting up
    runs the other way, from the last frame the whole body is still so (a body sits up before its pelvis
    rises) to the first it is upright in the UPRIGHT_SECONDS after (or the top it rises to just after). `step`
    (T,) is the largest joint displacement from the frame before, `z` (T,) the pelvis's height over the
    floor, `walking` (T,) the walking stretches' frames, `grounded` (T,) the frames with a foot on the floor."""
    if motion.actions is None or len(motion) < 2:
        return []
    fps = motion.fps
    drop = np.zeros(len(z))
    drop[1:] = -np.diff(z) * fps
    window = int(UPRIGHT_SECONDS * fps)
    labels = np.asarray(motion.actions).astype(str)
    # A rest's anchor is where the body is stillest (its largest joint step over REST_SECONDS), then lowest: a
    # body that rests on a seat and then settles deeper into it as it leans to stand up rested at its rest.
    quiet = np.round(uniform_filter1d(step, max(1, int(REST_SECONDS * fps)), mode="nearest"), 3) + 1e-6 * z
    last, out = len(z) - 1, []
    for a, b in _label_runs(np.where(np.isin(labels, list(DOWN)), "rest", labels)):
        if labels[a] not in DOWN:
            continue
        action = "lie" if "lie" in labels[a:b] else labels[a]
        anchor = 0 if a == 0 else last if b == len(z) else a + int(np.argmin(quiet[a:b]))
        still = (np.linalg.norm(joints - joints[anchor], axis=-1).max(1) <= STILL) & (step * fps <= STILL_SPEED)
        if a > 0:
            lo = max(0, anchor - window)
            upright = np.flatnonzero(_upright(z, joints, walking, grounded, (a, b), slice(lo, anchor + 1)))
            t0 = _at_the_top(z, lo + (int(upright[-1]) if len(upright) else 0), -int(TOP_SECONDS * fps))
            away = np.flatnonzero(~still[t0:anchor + 1])
            t1 = t0 + (int(away[-1]) + 1 if len(away) else 0)
            gone = np.flatnonzero(~still[t1:b])
            rest = (int(gone[0]) if len(gone) else b - t1) - 1
            out.append(Transition(DOWN[action], t0, t1, (t1 - t0) / fps, float(drop[t0:t1 + 1].max(initial=0.0)),
                                  bool(rest >= REST_SECONDS * fps)))
        if b < len(z):
            moved = ~still[anchor:b]
            t0 = anchor + (int(np.argmax(moved)) - 1 if moved.any() else b - 1 - anchor)
            up = np.flatnonzero(_upright(z, joints, walking, grounded, (a, b), slice(t0, t0 + window + 1)))
            t1 = _at_the_top(z, t0 + int(up[0]), int(TOP_SECONDS * fps)) if len(up) else last
            out.append(Transition(UP[action], t0, t1, (t1 - t0) / fps, float(drop[t0:t1 + 1].max(initial=0.0)),
                                  bool(len(up))))
    return out


def _at_the_top(z: np.ndarray, t: int, reach: int) -> int:
    """The frame nearest `t`, going `reach` frames back (negative) or on from it, at which the pelvis is
    within UPRIGHT_MARGIN of the highest it is over those frames: a body upright at its walking height may
    stand taller still before it sits down (or after it stands up), and lowering from there (or rising
    to there) is part of the movement."""
    lo, hi = (max(0, t + reach), t + 1) if reach < 0 else (t, min(len(z), t + reach + 1))
    near = np.flatnonzero(z[lo:hi] >= z[lo:hi].max() - UPRIGHT_MARGIN) + lo
    return int(near[-1] if reach < 0 else near[0])


def _label_runs(labels: np.ndarray) -> list[tuple[int, int]]:
    edges = np.flatnonzero(labels[1:] != labels[:-1]) + 1
    bounds = np.concatenate([[0], edges, [len(labels)]])
    return list(zip(bounds[:-1].tolist(), bounds[1:].tolist()))


def motion_quality(motion: Motion, support: Support | None = None,
                   bounds: QualityBounds = QualityBounds()) -> MotionQuality:
    """The report of one motion on `support` (an endless floor at z = 0 when None)."""
    support = support or Support.flat()
    skeleton = anny_body().skeleton(motion.phenotype)
    stand = anny_body().standing_pelvis_height(motion.phenotype)
    joints = joints_of(motion, skeleton)
    grounded = dict(zip(FOOT_JOINTS, grounded_heights(skeleton, stand)))
    feet_h, planted, feet_v = _feet(joints, grounded, support, motion.fps)
    feet_under, body_under, body_over = _under(motion, support)
    pelvis_z = motion.trans[:, 2].astype(np.float64) - np.nan_to_num(support.floor_at(motion.trans[:, :2]), nan=0.0)
    walks = _walks(motion)
    stretches = [_stretch(motion, joints, a, b, feet_h, planted, feet_v, pelvis_z, stand) for a, b in walks]
    step, fastest = _steps(joints)
    return MotionQuality(motion.fps, step, fastest, _root_turn(motion), _steps(motion.trans.astype(np.float64))[0],
                         feet_under, body_under, body_over, planted, stretches,
                         _transitions(motion, joints, step, pelvis_z, run_flags(walks, len(motion)),
                                      feet_h.min(1) < ON_FLOOR), bounds)
