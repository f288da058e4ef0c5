"""Procedural static poses for the five actions, with wide per-sample variety.

Each sampler draws interpretable style parameters (seat height, lean, leg and arm variants) and
builds an SMPL-22 pose in a canonical frame: upright poses face +x; lying poses lie along +x, head
towards +x. Legs that must touch the floor are solved with the leg IK, so sitting feet reach the
floor whatever the seat height. `pelvis_height` is the pelvis above the support surface (floor,
seat or mattress), measured on the body mesh.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from core.body.anny_body import anny_body
from core.body.model import Pose
from core.body.skeleton import INDEX, NUM_JOINTS, standing_root
from core.data.actions import ACTIONS
from core.data.legik import flat_ankle_height, plant_feet

SEAT_RANGE = (0.35, 0.65)
SIT_CUSHION = 0.09  # pelvis joint above the seat surface for a seated Anny (measured on the mesh)


@dataclass
class StaticPose:
    action: str
    rotations: np.ndarray  # (22, 3, 3): [0] root in the canonical frame, [1:] local
    support_height: float  # floor 0, seat or mattress top
    params: dict = field(default_factory=dict)
    pelvis_height: float = float("nan")  # above the support, filled in by `settle`


def _rv(x=0.0, y=0.0, z=0.0) -> np.ndarray:
    return Rotation.from_rotvec([x, y, z]).as_matrix()


def _d(deg: float) -> float:
    return np.radians(deg)


def _arms(rot: np.ndarray, rng: np.random.Generator, style: str) -> None:
    """Arm variants in SMPL body axes (the left arm rests along +x; mirror y and z for the right)."""
    for side, s in (("left", 1.0), ("right", -1.0)):
        if style == "down":
            sh = _rv(x=_d(rng.uniform(-15, 10))) @ _rv(z=-s * _d(rng.uniform(65, 82)))
            el = _rv(y=-s * _d(rng.uniform(5, 30)))
        elif style == "lap":
            sh = _rv(x=_d(rng.uniform(-45, -25))) @ _rv(z=-s * _d(rng.uniform(60, 75)))
            el = _rv(y=-s * _d(rng.uniform(50, 90)))
        elif style == "armrest":
            sh = _rv(x=_d(rng.uniform(-25, -10))) @ _rv(z=-s * _d(rng.uniform(45, 60)))
            el = _rv(y=-s * _d(rng.uniform(70, 95)))
        elif style == "behind_head":
            # Arm out and up, turned so the elbow bends the hand back behind the head.
            sh = _rv(y=s * _d(rng.uniform(10, 25))) @ _rv(z=s * _d(rng.uniform(25, 45))) @ _rv(x=_d(-90))
            el = _rv(y=-s * _d(rng.uniform(135, 150)))
        elif style == "forward":  # reaching ahead for balance (squat)
            sh = _rv(x=_d(rng.uniform(-90, -60))) @ _rv(z=-s * _d(rng.uniform(70, 85)))
            el = _rv(y=-s * _d(rng.uniform(0, 25)))
        else:
            raise ValueError(style)
        rot[INDEX[f"{side}_shoulder"]], rot[INDEX[f"{side}_elbow"]] = sh, el


def _spine(rot: np.ndarray, flex: float, twist: float = 0.0, side: float = 0.0) -> None:
    """Bend the trunk forward (flex > 0), turn it (twist) and tilt it sideways, spread over 3 joints."""
    for j in ("spine1", "spine2", "spine3"):
        rot[INDEX[j]] = _rv(x=flex / 3, y=twist / 3, z=side / 3)


def _legs_to_floor(rot: np.ndarray, pelvis: np.ndarray, feet_xy: dict, heading: float = 0.0) -> None:
    """Solve both legs so the ankles stand flat on the floor at the given (x, y)."""
    skel = anny_body().skeleton()
    ankle_h = flat_ankle_height(skel, anny_body().standing_pelvis_height())
    plant_feet(rot[None], pelvis[None], feet_xy, skel, ankle_h, heading)


def _upright(pitch: float = 0.0, yaw: float = 0.0) -> np.ndarray:
    rot = np.tile(np.eye(3), (NUM_JOINTS, 1, 1))
    rot[0] = standing_root(torch.tensor(yaw, dtype=torch.float64)).numpy() @ _rv(x=pitch)
    return rot


SIT_LEGS = ("together", "apart", "stretched", "crossed")


def sample_sit(rng: np.random.Generator, seat: float | None = None, legs: tuple[str, ...] = SIT_LEGS) -> StaticPose:
    """`legs` restricts the leg variants, e.g. to those with both feet on the floor for a transition."""
    seat = float(seat if seat is not None else rng.uniform(*SEAT_RANGE))
    lean = _d(rng.uniform(-20, 15))  # negative leans back
    rot = _upright(pitch=lean)
    legs = str(rng.choice(list(legs)))
    reach = {"together": (0.30, 0.45), "apart": (0.30, 0.5), "stretched": (0.6, 0.85), "crossed": (0.3, 0.45)}[legs]
    half = {"together": (0.06, 0.12), "apart": (0.15, 0.3), "stretched": (0.06, 0.2), "crossed": (0.06, 0.12)}[legs]
    x, y = rng.uniform(*reach), rng.uniform(*half)
    pelvis = np.array([0.0, 0.0, seat + SIT_CUSHION])
    feet = {"left": (x, y), "right": (x, -y)}
    _legs_to_floor(rot, pelvis, feet)
    if legs == "crossed":  # one thigh over the other: more hip flexion, adducted, knee bent
        s = rng.choice([1.0, -1.0])
        side = "left" if s > 0 else "right"
        rot[INDEX[f"{side}_hip"]] = _rv(x=_d(-rng.uniform(95, 110)), z=-s * _d(rng.uniform(15, 25)))
        rot[INDEX[f"{side}_knee"]] = _rv(x=_d(rng.uniform(80, 100)))
        rot[INDEX[f"{side}_ankle"]] = np.eye(3)
    _spine(rot, _d(rng.uniform(-5, 15)), _d(rng.uniform(-15, 15)))
    rot[INDEX["neck"]] = _rv(x=-lean * 0.5 + _d(rng.uniform(-10, 10)), y=_d(rng.uniform(-25, 25)))
    arms = str(rng.choice(["lap", "armrest", "behind_head", "down"], p=[0.4, 0.25, 0.15, 0.2]))
    _arms(rot, rng, arms)
    return StaticPose("sit", rot, seat, {"seat": seat, "legs": legs, "arms": arms, "lean_deg": float(np.degrees(lean)),
                                         "feet": {k: list(v) for k, v in feet.items()}})


_LIE_ROOT = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # on the back, head to +x


LIE_SIDES = {"back": 0.45, "left_side": 0.2, "right_side": 0.2, "front": 0.15}  # and how often


def sample_lie(rng: np.random.Generator, bed: float = 0.5, sides: tuple[str, ...] = tuple(LIE_SIDES)) -> StaticPose:
    weights = np.array([LIE_SIDES[s] for s in sides])
    side = str(rng.choice(list(sides), p=weights / weights.sum()))
    roll = {"back": 0.0, "left_side": -np.pi / 2, "right_side": np.pi / 2, "front": np.pi}[side]
    rot = np.tile(np.eye(3), (NUM_JOINTS, 1, 1))
    # Roll about the body's long (SMPL y) axis, which lies along +x.
    rot[0] = _LIE_ROOT @ _rv(y=roll + _d(rng.uniform(-8, 8)))
    knees = str(rng.choice(["straight", "bent"]))
    for leg_side in ("left", "right"):
        if knees == "straight":
            hip, knee = rng.uniform(-5, 10), rng.uniform(0, 15)
        elif side == "back":  # knees up, feet flat on the mattress
            hip, knee = rng.uniform(40, 70), 0.0
            knee = 2 * hip * rng.uniform(0.9, 1.05)
        elif side == "front":  # face down: thighs stay on the mattress, lower legs may lift
            hip, knee = rng.uniform(-5, 5), rng.uniform(20, 90)
        else:  # on a side: drawn up, one more than the other
            hip, knee = rng.uniform(20, 80), rng.uniform(30, 100)
        rot[INDEX[f"{leg_side}_hip"]] = _rv(x=-_d(hip), z=(1 if leg_side == "left" else -1) * _d(rng.uniform(0, 8)))
        rot[INDEX[f"{leg_side}_knee"]] = _rv(x=_d(knee))
    # Arms that would reach into the mattress are left out: face down they stay by the sides.
    arms = "down" if side == "front" else str(rng.choice(["down", "lap", "behind_head"], p=[0.5, 0.3, 0.2]))
    _arms(rot, rng, arms)
    _spine(rot, _d(rng.uniform(-5, 10)), _d(rng.uniform(-10, 10)))
    rot[INDEX["neck"]] = _rv(x=_d(rng.uniform(-20, 5)), y=_d(rng.uniform(-20, 20)))
    return StaticPose("lie", rot, bed, {"side": side, "knees": knees, "arms": arms})


def sample_stand(rng: np.random.Generator) -> StaticPose:
    rot = _upright(pitch=_d(rng.uniform(-3, 5)))
    w = rng.uniform(0.08, 0.2)
    shift = rng.uniform(-0.04, 0.04)  # weight on one leg
    stand_h = anny_body().standing_pelvis_height() - rng.uniform(0.0, 0.02)
    stagger = rng.uniform(-0.1, 0.1)
    feet = {"left": (stagger, w - shift), "right": (-stagger, -w - shift)}  # relative to the pelvis
    _legs_to_floor(rot, np.array([0.0, 0.0, stand_h]), feet)
    _spine(rot, _d(rng.uniform(-5, 8)), _d(rng.uniform(-15, 15)), _d(rng.uniform(-5, 5)))
    rot[INDEX["neck"]] = _rv(x=_d(rng.uniform(-15, 15)), y=_d(rng.uniform(-35, 35)))
    arms = str(rng.choice(["down", "lap", "behind_head"], p=[0.6, 0.25, 0.15]))
    _arms(rot, rng, arms)
    return StaticPose("stand", rot, 0.0, {"arms": arms, "stance_m": float(2 * w),
                                           "feet": {k: list(v) for k, v in feet.items()}})


def sample_squat(rng: np.random.Generator) -> StaticPose:
    depth = rng.uniform(0.3, 1.0)  # 0 standing, 1 deepest
    lean = _d(20 + 35 * depth + rng.uniform(-8, 8))
    rot = _upright(pitch=lean)
    stand_h = anny_body().standing_pelvis_height()
    h = stand_h - depth * (stand_h - 0.38)
    w = rng.uniform(0.12, 0.25)
    back = -0.12 - 0.18 * depth  # the pelvis sits back over the heels to keep balance
    feet = {"left": (0.02 - back, w), "right": (0.02 - back, -w)}  # relative to the pelvis
    _legs_to_floor(rot, np.array([0.0, 0.0, h]), feet)
    rot[INDEX["neck"]] = _rv(x=-lean * 0.6)
    _arms(rot, rng, str(rng.choice(["forward", "lap"])))
    return StaticPose("squat", rot, 0.0, {"depth": float(depth), "feet": {k: list(v) for k, v in feet.items()}})


def sample_walk(rng: np.random.Generator) -> StaticPose:
    """A mid-stride frame of the procedural walk, so walking anchors match walking motions."""
    from core.data.walk import WalkStyle, walk_motion

    m = walk_motion(np.array([[0.0, 0.0], [4.0, 0.0]]), WalkStyle.sample(rng), rng)
    cruise = np.flatnonzero(np.gradient(m.trans[:, 0]) * m.fps > 0.6)
    f = int(rng.choice(cruise))
    rot = m.pose([f]).rotations[0].double().numpy()
    return StaticPose("walk", rot, 0.0, {"frame": f, **m.meta})


SAMPLERS = {"sit": sample_sit, "lie": sample_lie, "stand": sample_stand, "walk": sample_walk, "squat": sample_squat}


def pelvis_above_support(action: str, verts: np.ndarray) -> float:
    """The pelvis height above its support of a canonical pose whose scoring-mesh vertices, posed with
    the pelvis at z = 0, are `verts` (V, 3)."""
    if action == "sit":
        # The seat supports what lies behind the knees: thighs and buttocks, not the hanging feet.
        # Canonical sitters face +x; hands hanging beside the seat (|y| > 0.18) are not supported.
        under = (verts[:, 0] < 0.12) & (np.abs(verts[:, 1]) < 0.18)
        return float(-verts[under, 2].min())
    return float(-verts[:, 2].min())


def settle(poses: list[StaticPose]) -> None:
    """Measure each pose's pelvis height above its support on the scoring mesh (in place)."""
    rot = torch.tensor(np.stack([p.rotations for p in poses]), dtype=torch.float32)
    with torch.no_grad():
        v = anny_body().forward(Pose(torch.zeros(len(poses), 3), rot), topology="scoring").vertices.numpy()
    for p, verts in zip(poses, v):
        p.pelvis_height = pelvis_above_support(p.action, verts)


def sample_poses(action: str, count: int, rng: np.random.Generator) -> list[StaticPose]:
    if action not in SAMPLERS:
        raise ValueError(f"unknown action {action!r}; choose one of {', '.join(ACTIONS)}")
    poses = [SAMPLERS[action](rng) for _ in range(count)]
    settle(poses)
    return poses


def canonical_pose(p: StaticPose) -> Pose:
    """The pose resting on its support at the origin (pelvis over (0, 0))."""
    trans = torch.tensor([[0.0, 0.0, p.support_height + p.pelvis_height]], dtype=torch.float32)
    return Pose(trans, torch.tensor(p.rotations[None], dtype=torch.float32))

