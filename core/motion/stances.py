"""When and where each foot stands, for the clean-up's foot planting (core.motion.postopt.plant_feet).

A foot joint stands where the network says it is on the ground and it is within reach of the floor (in a
motion that says nothing, where it is low and slow). A stance the network lets glide too far is let go of
and planted afresh. Each stance has one place for its heel and its ball. While a body walks upright, that
place moves along the hip's travel where the leg would not otherwise reach it, and the frames in which
neither foot stands are closed from the stances either side: a walker always has a foot on the floor.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.metrics.physical import FOOT_JOINTS
from core.runs import true_runs

SIDES = {side: [FOOT_JOINTS.index(f"{side}_ankle"), FOOT_JOINTS.index(f"{side}_foot")] for side in ("left", "right")}
SHIFT_STEP = 0.01  # m between the places a stance's shift is chosen from


def horizontal_speed(points: np.ndarray) -> np.ndarray:
    """(N,) horizontal distance per frame of (N, 3) points (central differences)."""
    return np.linalg.norm(np.gradient(points[:, :2], axis=0), axis=1)


def one_foot_down(contacts: np.ndarray) -> np.ndarray:
    """(T, 4) the network's foot contacts with no frame where both feet are up: there, the foot that stood
    last stands on (as it did in the frame before) until the other comes down. Nobody in these motions
    runs or jumps, yet the network lifts both feet for a third of a second now and then, and a body whose
    feet are both in the air glides (apartment seed 1 frames 441-452: the stance foot let go, the swinging
    toe slid along the floor at 2 m/s)."""
    out = np.asarray(contacts, np.float64).copy()
    left, right = SIDES["left"], SIDES["right"]
    for t in range(1, len(out)):
        up = out[t, left].max() <= 0.5 and out[t, right].max() <= 0.5
        if not up:
            continue
        last = left if out[t - 1, left].max() >= out[t - 1, right].max() else right
        if out[t - 1, last].max() > 0.5:
            out[t, last] = out[t - 1, last]
    return out


def stance_frames(points: np.ndarray, floor: float, contacts: np.ndarray | None, joint: int, contact_reach: float,
                  low: float, slow: float) -> np.ndarray:
    """(N,) frames in which a foot joint ((N, 3) `points`) stands: where the network says it is on the ground
    (column `joint` of `contacts`) and it is within `contact_reach` of the `floor` height, or, for a motion
    that says nothing, where it is within `low` of it and slower than `slow` (m a frame)."""
    if contacts is not None:
        return (contacts[:, joint] > 0.5) & (points[:, 2] < floor + contact_reach)
    return (points[:, 2] < floor + low) & (horizontal_speed(points) < slow)


def let_go(points: np.ndarray, low: np.ndarray, drift: float, step: float, busy: np.ndarray) -> np.ndarray:
    """(N,) the frames a foot is let go of to be planted afresh: wherever a run of its `low` frames has
    drifted `drift` from where its piece began (`points`, (N, 3), its ankle), a gap of about `drift` at
    `step` m a frame, rather than a pin that jumps (a foot the network glides along the floor is otherwise
    dragged back). Never while the other foot is let go (`busy`, (N,)): it waits until that one is down,
    or a body gliding on both feet would be let go of both at once and fly."""
    out = np.zeros(len(low), bool)
    n = max(3, int(np.ceil(drift / step)))
    for a, b in true_runs(low):
        first = a
        for f in range(a + 1, b):
            lo, hi = max(f - n // 2, a + 1), min(f + n - n // 2, b - 1)
            gone = np.linalg.norm(points[f, :2] - points[first, :2])
            if gone > drift and not busy[lo:hi].any():
                # A foot that waited has further to go: its gap lasts longer, up to the other's next let-go.
                end = min(lo + max(n, int(np.ceil(gone / step))), b - 1)
                end = lo + int(np.argmax(busy[lo:end])) if busy[lo:end].any() else end
                out[lo:end] = True
                first = f
    return out


@dataclass(frozen=True)
class Reach:
    """What a foot's places are measured against: its hip over the motion and how far the leg reaches."""
    hip: np.ndarray  # (N, 3)
    floors: tuple[float, float]  # the ankle's and the ball's height when the foot stands flat
    leg: float  # m from the hip to the ankle, at most
    foot: float  # m from the ankle to the ball


@dataclass
class Stances:
    """One foot's stance flags (heel and ball) and the place (N, 2) each joint is pinned at in its stances."""
    ankle_low: np.ndarray
    toe_low: np.ndarray
    a_at: np.ndarray
    t_at: np.ndarray
    reach: Reach

    @classmethod
    def of(cls, ankle: np.ndarray, toe: np.ndarray, ankle_low: np.ndarray, toe_low: np.ndarray, reach: Reach,
           walking: np.ndarray, shift: float) -> Stances:
        """The stances of a foot whose (N, 3) `ankle` and `toe` stand in `ankle_low` and `toe_low`. A stance has
        one place: where the foot lies flat in it (where it never does, where each joint is down); pinned
        apart, the heel's place and the ball's were up to 15 cm out of line, and the foot slid from one to the
        other as the heel came up. A stance that holds the first or last frame stays where the anchor there put
        the foot. A stance mostly `walking` moves up to `shift` along the hip's travel where fewer of its frames
        are then out of reach (_reachable)."""
        a_at, t_at = ankle[:, :2].copy(), toe[:, :2].copy()
        for a, b in true_runs(ankle_low | toe_low):
            held = 0 if a == 0 else len(ankle) - 1 if b == len(ankle) else None
            if held is not None:
                a_at[a:b], t_at[a:b] = ankle[held, :2], toe[held, :2]
                continue
            frames = np.arange(a, b)
            flat = frames[ankle_low[a:b] & toe_low[a:b]]
            for at, points, low in ((a_at, ankle, ankle_low), (t_at, toe, toe_low)):
                on = flat if len(flat) else frames[low[a:b]]
                if len(on):
                    at[a:b] = np.median(points[on, :2], axis=0)
            if shift > 0 and walking[a:b].mean() >= 0.5:
                moved = _reachable(a_at[a], t_at[a], reach, slice(a, b), shift)
                a_at[a:b] += moved
                t_at[a:b] += moved
        return cls(ankle_low.copy(), toe_low.copy(), a_at, t_at, reach)

    @property
    def down(self) -> np.ndarray:
        return self.ankle_low | self.toe_low

    def reaches(self, t: int, place: int, heel: bool) -> bool:
        """Whether the leg at frame t reaches the foot's place of frame `place`: its heel there, or (not `heel`)
        at least its ball, rolled onto."""
        r = self.reach
        ankle = np.array([*self.a_at[place], r.floors[0]])
        if np.linalg.norm(ankle - r.hip[t]) <= r.leg:
            return True
        ball = np.array([*self.t_at[place], r.floors[1]])
        return not heel and bool(np.linalg.norm(ball - r.hip[t]) <= r.leg + r.foot)

    def extend(self, t: int, place: int) -> None:
        """Frame t stands as frame `place` does, where it does."""
        self.ankle_low[t], self.toe_low[t] = self.ankle_low[place], self.toe_low[place]
        self.a_at[t], self.t_at[t] = self.a_at[place], self.t_at[place]

    def pins(self, ease: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Per-frame pinned xy of the ankle and the ball and how strongly each is pinned (1 in stance, held
        a little before and after, fading over `ease` frames)."""
        return (*_pins(self.ankle_low, self.a_at, ease), *_pins(self.toe_low, self.t_at, ease))


def hand_over(feet: list[Stances], walking: np.ndarray) -> None:
    """Close the `walking` frames in which neither foot stands (the network lifts one foot a few frames before
    it sets the other down, and a body on no foot glides): the coming foot lands earlier where the leg reaches
    its heel's place, else the going foot stays, on its ball, where the leg reaches that."""
    def neither(t: int) -> bool:
        return walking[t] and not any(f.down[t] for f in feet)

    for t in range(len(walking) - 2, 0, -1):  # the coming foot, back from where it lands
        for f in feet:
            if neither(t) and f.down[t + 1] and f.reaches(t, t + 1, heel=True):
                f.extend(t, t + 1)
    for t in range(1, len(walking)):  # the going foot, on from its last frame
        for f in feet:
            if neither(t) and f.down[t - 1] and f.reaches(t, t - 1, heel=False):
                f.extend(t, t - 1)


def _reachable(a_at: np.ndarray, t_at: np.ndarray, reach: Reach, frames: slice, most: float) -> np.ndarray:
    """(2,) the shift, along the hip's travel over `frames`, of a stance's ankle and ball places ((2,) each)
    that leaves the fewest of its frames with the foot out of the leg's reach (its ball farther than reach +
    foot: not even rolled onto it does the leg get there); the smallest such shift, at most `most`. The
    network lets a standing foot glide with the body: the middle of the glide may be farther behind the hip at
    the stance's end, or ahead of it at its start, than a leg reaches."""
    hip = reach.hip[frames]
    travel = hip[-1, :2] - hip[0, :2]
    if np.linalg.norm(travel) < 2 * SHIFT_STEP:
        return np.zeros(2)
    u = travel / np.linalg.norm(travel)
    shifts = np.linspace(-most, most, 2 * int(round(most / SHIFT_STEP)) + 1)
    far = []
    for at, z, most_far in ((a_at, reach.floors[0], reach.leg), (t_at, reach.floors[1], reach.leg + reach.foot)):
        places = np.concatenate([at[None] + shifts[:, None] * u, np.full((len(shifts), 1), z)], 1)
        far.append(np.linalg.norm(places[:, None] - hip[None], axis=-1) > most_far)
    out = (far[0] & far[1]).sum(1)
    best = np.flatnonzero(out == out.min())
    return shifts[best[np.argmin(np.abs(shifts[best]))]] * u


def _pins(low: np.ndarray, at: np.ndarray, ease: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-frame pinned xy of one foot joint (`at`, (N, 2), its place in each run of `low`) and how
    strongly it is pinned: 1 in stance, held a little before and after, fading."""
    pin = at.copy()
    weight = np.zeros(len(at))
    for a, b in true_runs(low):
        weight[a:b] = 1.0
        for k in range(1, ease + 1):
            for f in (a - k, b - 1 + k):
                if 0 <= f < len(at) and weight[f] < 1 - k / (ease + 1):
                    pin[f], weight[f] = at[a] if f < a else at[b - 1], 1 - k / (ease + 1)
    return pin, weight
