"""Motion segments between two interaction anchors in a room: get up, walk a path, settle in.

A segment is what stage 3 learns to complete: it starts in one anchor's pose (sitting on a chair,
lying on a bed, squatting, standing), stands up, walks a human-like path to the next anchor, turns
and sits / lies / squats there. The pieces are the procedural transitions and walk, placed in the
room and joined with a short cross-fade whose legs are re-solved, so feet stay planted across joins.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.spatial.transform import Rotation

from core.body.anny_body import anny_body
from core.body.skeleton import INDEX
from core.data.legik import Leg, leg_ik
from core.data.motion import Motion
from core.data.transitions import get_up, lie_down, rise, sit_down, squat_down, stand_up
from core.data.walk import WalkEnds, WalkStyle, walk_path
from core.scene import labels as L
from core.scene.scene import SceneObject


@dataclass(frozen=True)
class Anchor:
    """Where an action happens: the pelvis position and facing of the settled pose, and its support."""

    action: str
    xy: np.ndarray  # (2,) world
    heading: float  # radians, the direction the body faces (for lying: the direction it sat facing)
    support: float = 0.0  # seat or mattress height; 0 for the floor
    obj: str | None = None

    def as_dict(self) -> dict:
        return {"action": self.action, "xy": [float(v) for v in self.xy], "heading": float(self.heading),
                "support": float(self.support), "object": self.obj}


def seat_anchor(obj: SceneObject, action: str, rng: np.random.Generator) -> Anchor:
    """A sit anchor on a seat (pelvis a little behind its front edge) or a lie anchor on a bed's long side."""
    fwd = np.array([np.cos(obj.yaw), np.sin(obj.yaw)])
    side = np.array([-fwd[1], fwd[0]])
    size = obj.bounds[1, :2] - obj.bounds[0, :2]
    depth, width = (size[0], size[1]) if abs(fwd[0]) > 0.5 else (size[1], size[0])
    centre = obj.center[:2]
    if obj.label == L.BED:  # sit on a long side, facing away from the bed, then lie back along it
        s = rng.choice([-1.0, 1.0])
        along = rng.uniform(-0.25, 0.25) * depth
        xy = centre + side * s * (width / 2 - 0.2) + fwd * along
        return Anchor(action, xy, float(np.arctan2(*(side * s)[::-1])), float(obj.seat_height), obj.name)
    along = rng.uniform(-1, 1) * max(width / 2 - 0.35, 0.0)
    xy = centre + fwd * (depth / 2 - 0.22 if obj.label != L.STOOL else 0.0) + side * along
    heading = obj.yaw if obj.label != L.STOOL else rng.uniform(-np.pi, np.pi)
    return Anchor(action, xy, float(heading), float(obj.seat_height), obj.name)


def floor_anchor(xy: np.ndarray, action: str, rng: np.random.Generator) -> Anchor:
    return Anchor(action, np.asarray(xy, float), float(rng.uniform(-np.pi, np.pi)))


# --- placing canonical pieces -----------------------------------------------------------------


def place(m: Motion, xy: np.ndarray, heading: float) -> Motion:
    """A canonical motion (pelvis ends over (0, 0) facing +x) turned to `heading` and moved to `xy`."""
    turn = Rotation.from_rotvec([0.0, 0.0, heading]).as_matrix()
    rot = Rotation.from_rotvec(m.rotations[:, 0]).as_matrix()
    root = Rotation.from_matrix(turn[None] @ rot).as_rotvec()
    trans = m.trans @ turn.T + np.array([*xy, 0.0])
    rotations = m.rotations.copy()
    rotations[:, 0] = root
    return Motion(trans, rotations, m.fps, m.actions, m.meta)


def _enter(anchor: Anchor, rng: np.random.Generator) -> Motion | None:
    make = {"sit": lambda: sit_down(rng, anchor.support), "lie": lambda: lie_down(rng, anchor.support),
            "squat": lambda: squat_down(rng)}.get(anchor.action)
    return None if make is None else place(make(), anchor.xy, anchor.heading)


def _exit(anchor: Anchor, rng: np.random.Generator) -> Motion | None:
    make = {"sit": lambda: stand_up(rng, anchor.support), "lie": lambda: get_up(rng, anchor.support),
            "squat": lambda: rise(rng)}.get(anchor.action)
    return None if make is None else place(make(), anchor.xy, anchor.heading)


# --- joining --------------------------------------------------------------------------------


def _fk(m: Motion) -> tuple[np.ndarray, np.ndarray]:
    pose = m.pose()
    j, g = anny_body().skeleton().forward_kinematics(pose.trans.double(), pose.rotations.double())
    return j.numpy(), g.numpy()


def feet_xy(m: Motion, frame: int) -> dict:
    j, _ = _fk(Motion(m.trans[[frame]], m.rotations[[frame]], m.fps))
    return {s: j[0, INDEX[f"{s}_ankle"], :2] for s in ("left", "right")}


def join(a: Motion, b: Motion, frames: int = 12) -> Motion:
    """a then b; b's first frames cross-fade from a's last pose, with b's own feet kept where they are."""
    frames = min(frames, len(b))
    w = np.linspace(0, 1, frames + 1)[1:]
    w = w * w * (3 - 2 * w)
    last = Rotation.from_rotvec(a.rotations[-1]).as_matrix()  # (22, 3, 3)
    head = Rotation.from_rotvec(b.rotations[:frames].reshape(-1, 3)).as_matrix().reshape(frames, -1, 3, 3)
    delta = Rotation.from_matrix((np.swapaxes(last, -1, -2)[None] @ head).reshape(-1, 3, 3)).as_rotvec()
    blended = last[None] @ Rotation.from_rotvec((delta.reshape(frames, -1, 3) * w[:, None, None]).reshape(-1, 3)
                                                ).as_matrix().reshape(frames, -1, 3, 3)
    trans = a.trans[-1] + (b.trans[:frames] - a.trans[-1]) * w[:, None]
    joints, glob = _fk(Motion(b.trans[:frames], b.rotations[:frames], b.fps))
    skel = anny_body().skeleton()
    for side in ("left", "right"):
        leg = Leg.of(skel, side)
        h = _headings(blended[:, 0])
        fwd = np.stack([np.cos(h), np.sin(h), np.zeros_like(h)], axis=-1)
        r = leg_ik(leg, blended[:, 0], trans, joints[:, leg.ankle], glob[:, leg.ankle], fwd)
        blended[:, leg.hip], blended[:, leg.knee], blended[:, leg.ankle] = r
    rot_b = b.rotations.copy()
    rot_b[:frames] = Rotation.from_matrix(blended.reshape(-1, 3, 3)).as_rotvec().reshape(frames, -1, 3)
    trans_b = b.trans.copy()
    trans_b[:frames] = trans
    actions = None if a.actions is None or b.actions is None else np.concatenate([a.actions, b.actions])
    return Motion(np.concatenate([a.trans, trans_b]), np.concatenate([a.rotations, rot_b]), a.fps, actions,
                  {**a.meta, **b.meta})


def _headings(root: np.ndarray) -> np.ndarray:
    fwd = root[:, :, 2]
    return np.arctan2(fwd[:, 1], fwd[:, 0])


PathPlanner = Callable[[np.ndarray, np.ndarray], "np.ndarray | None"]


def segment(start: Anchor, goal: Anchor, plan: PathPlanner, rng: np.random.Generator,
            style: WalkStyle | None = None) -> Motion | None:
    """Motion from `start` (settled in its pose) to `goal` (settled), walking the path `plan` returns
    between where the stand-up ends and the sit-down begins; None when `plan` finds no path."""
    out, enter = _exit(start, rng), _enter(goal, rng)
    a = start.xy if out is None else out.trans[-1, :2]
    b = goal.xy if enter is None else enter.trans[0, :2]
    path = plan(a, b)
    if path is None:
        return None
    ends = WalkEnds(start_heading=start.heading, end_heading=goal.heading,
                    start_feet=None if out is None else feet_xy(out, -1),
                    end_feet=None if enter is None else feet_xy(enter, 0))
    walk = walk_path(path, style, rng, ends=ends)
    motion = walk if out is None else join(out, walk)
    motion = motion if enter is None else join(motion, enter)
    motion.meta = {"generator": "segment", "start": start.as_dict(), "goal": goal.as_dict(),
                   "path_length_m": float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()),
                   "walk": walk.meta}
    return motion
