"""Motions, anchors, paths and scenes as the tensors the stage-3 network reads and writes.

Everything is expressed in a *segment frame*: origin on the floor under the start anchor's pelvis,
x axis towards the end anchor, so a segment means the same wherever and however it lies in a room.
The network runs on tokens every STRIDE frames (10 per second); `upsample` brings its output back
to 30 fps. A token carries the root (pelvis position + 6D orientation, 9 numbers) and the 21 body
joints (6D each, 126 numbers). Segments of different lengths share a batch through padding masks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from core.anchors.local_scene import ScenePoints
from core.body.rotations import axis_angle_to_matrix, matrix_to_axis_angle, matrix_to_rot6d, rot6d_to_matrix, rotation_z
from core.body.skeleton import NUM_JOINTS, heading_of
from core.data.actions import ACTION_TABLE, ACTIONS
from core.data.motion import FPS, Motion
from core.scene import labels as L

STRIDE = 3  # frames per token: 10 tokens a second keeps a 12 s segment at 121 tokens
MAX_FRAMES = 360  # longest segment completed in one pass; longer paths are chained
ROOT_FEATURES = 9
BODY_FEATURES = 6 * (NUM_JOINTS - 1)
ANCHOR_FEATURES = 3 + 6 * NUM_JOINTS + 1  # pelvis position, 22 rotations, "pose known" flag
PATH_FEATURES = 4  # x, y, tangent cos, sin
POINT_FEATURES = 4  # x, y, z in the segment frame, on-a-surface-the-end-action-rests-on flag
MOTION_FEATURES = 4  # per token: forward, sideways and vertical speed in the body's frame (m/s), turn rate (rad/s)
FOOT_CONTACTS = 4  # left ankle, right ankle, left toe, right toe on the ground
PATH_SPACING = 0.4  # m between the vertices of a path derived from a motion (like a planned polyline)


@dataclass(frozen=True)
class PoseAnchor:
    """An anchor as stage 3 needs it: the action and the full world pose it is settled in."""

    action: str
    trans: np.ndarray  # (3,) pelvis, world
    rotations: np.ndarray  # (22, 3) axis-angle, [0] root_orient

    def facing(self, heading: float) -> "PoseAnchor":
        """The same pose turned about the vertical through its pelvis to face `heading` (rad)."""
        rot = axis_angle_to_matrix(torch.from_numpy(np.asarray(self.rotations, np.float64)))
        turn = rotation_z(torch.tensor(heading - float(heading_of(rot[0])), dtype=torch.float64))
        rotations = np.asarray(self.rotations, np.float64).copy()
        rotations[0] = matrix_to_axis_angle(turn @ rot[0]).numpy()
        return PoseAnchor(self.action, self.trans, rotations)

    @classmethod
    def of_frame(cls, motion: Motion, frame: int, action: str | None = None) -> "PoseAnchor":
        act = action or (str(motion.actions[frame]) if motion.actions is not None else "stand")
        return cls(act, motion.trans[frame].copy(), motion.rotations[frame].copy())


@dataclass(frozen=True)
class SegmentFrame:
    """World <-> segment frame: a rotation about z by `yaw` and a shift of the floor origin."""

    origin: np.ndarray  # (2,) world xy
    yaw: float

    @classmethod
    def between(cls, start_xy: np.ndarray, end_xy: np.ndarray, fallback_yaw: float = 0.0) -> "SegmentFrame":
        d = np.asarray(end_xy, float) - np.asarray(start_xy, float)
        yaw = float(np.arctan2(d[1], d[0])) if np.linalg.norm(d) > 1e-3 else float(fallback_yaw)
        return cls(np.asarray(start_xy, float).copy(), yaw)

    def _r(self, sign: float) -> np.ndarray:
        c, s = math.cos(self.yaw), math.sin(sign * self.yaw)
        return np.array([[c, -s], [s, c]])

    def xy_to_local(self, xy: np.ndarray) -> np.ndarray:
        return (np.asarray(xy, float) - self.origin) @ self._r(-1).T

    def xy_to_world(self, xy: np.ndarray) -> np.ndarray:
        return np.asarray(xy, float) @ self._r(1).T + self.origin

    def trans_to_local(self, trans: np.ndarray) -> np.ndarray:
        t = np.asarray(trans, float)
        return np.concatenate([self.xy_to_local(t[..., :2]), t[..., 2:]], -1)

    def trans_to_world(self, trans: np.ndarray) -> np.ndarray:
        t = np.asarray(trans, float)
        return np.concatenate([self.xy_to_world(t[..., :2]), t[..., 2:]], -1)

    def turn(self, sign: float) -> torch.Tensor:
        """Rz(sign * yaw): +1 takes segment-frame orientations to the world, -1 back."""
        return rotation_z(torch.tensor(sign * self.yaw, dtype=torch.float64))


# --- per-token features -----------------------------------------------------------------------


def token_count(frames: int) -> int:
    return max(2, math.ceil((frames - 1) / STRIDE) + 1)


def token_frames(frames: int, tokens: int) -> np.ndarray:
    """The (fractional) frame each token stands for: first and last tokens are the first and last frames."""
    return np.linspace(0.0, frames - 1, tokens)


def motion_tokens(motion: Motion, frame: SegmentFrame, tokens: int) -> tuple[np.ndarray, np.ndarray]:
    """(tokens, 9) root and (tokens, 126) body features of a world motion, sampled at the token frames."""
    idx = np.round(token_frames(len(motion), tokens)).astype(int)
    rot = axis_angle_to_matrix(torch.from_numpy(motion.rotations[idx]).double())
    root = frame.turn(-1) @ rot[:, 0]
    trans = frame.trans_to_local(motion.trans[idx])
    return (np.concatenate([trans, matrix_to_rot6d(root).numpy()], -1).astype(np.float32),
            matrix_to_rot6d(rot[:, 1:]).reshape(tokens, -1).numpy().astype(np.float32))


def decode_root(root: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(..., 9) -> pelvis position (..., 3) and root orientation (..., 3, 3)."""
    return root[..., :3], rot6d_to_matrix(root[..., 3:9])


def trajectory_motion(root: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Raw (B, N, 9) root tokens -> (B, N, MOTION_FEATURES): how fast the pelvis moves forward, sideways
    and up in the body's own frame, and how fast the body turns, at each real token (central
    differences; one-sided at the ends of each sequence)."""
    trans, orient = decode_root(root)
    heading = heading_of(orient)
    delta = torch.cat([trans[:, 1:] - trans[:, :-1],
                       torch.remainder(heading[:, 1:] - heading[:, :-1] + math.pi, 2 * math.pi)[..., None] - math.pi],
                      -1)  # (B, N-1, 4): dx, dy, dz, dheading between tokens
    pair = (mask[:, 1:] & mask[:, :-1]).to(delta)[..., None]
    delta = delta * pair
    zero, none = torch.zeros_like(delta[:, :1]), torch.zeros_like(pair[:, :1])
    ahead, behind = torch.cat([delta, zero], 1), torch.cat([zero, delta], 1)
    count = torch.cat([pair, none], 1) + torch.cat([none, pair], 1)
    d = (ahead + behind) / count.clamp_min(1.0) * (FPS / STRIDE)  # per second
    c, s = torch.cos(heading), torch.sin(heading)
    return torch.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1], d[..., 2], d[..., 3]], -1)


def decode_body(body: torch.Tensor) -> torch.Tensor:
    """(..., 126) -> (..., 21, 3, 3) local joint rotations."""
    return rot6d_to_matrix(body.unflatten(-1, (NUM_JOINTS - 1, 6)))


def anchor_features(anchor: PoseAnchor, frame: SegmentFrame, known: bool = True) -> np.ndarray:
    """(ANCHOR_FEATURES,) pelvis position and pose in the segment frame; zeros and flag 0 when unknown
    (the far end of a chained piece, reached in mid-walk)."""
    if not known:
        return np.zeros(ANCHOR_FEATURES, np.float32)
    rot = axis_angle_to_matrix(torch.from_numpy(np.asarray(anchor.rotations, np.float64)))
    rot[0] = frame.turn(-1) @ rot[0]
    return np.concatenate([frame.trans_to_local(anchor.trans), matrix_to_rot6d(rot).reshape(-1).numpy(),
                           [1.0]]).astype(np.float32)


def action_index(action: str) -> int:
    return ACTIONS.index(action)


# --- paths ------------------------------------------------------------------------------------


def _arc(path: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])


def path_length(path: np.ndarray) -> float:
    return float(_arc(np.asarray(path, float))[-1])


def resample_polyline(path: np.ndarray, n: int) -> np.ndarray:
    """(K, 2) polyline -> (n, 2) points evenly spaced by arc length (ends kept)."""
    path = np.asarray(path, float)
    s = _arc(path)
    if s[-1] < 1e-9:
        return np.repeat(path[:1], n, 0)
    u = np.linspace(0.0, s[-1], n)
    return np.stack([np.interp(u, s, path[:, 0]), np.interp(u, s, path[:, 1])], -1)


def path_features(path_local: np.ndarray, tokens: int) -> np.ndarray:
    """(tokens, 4): the planned path resampled to one point per token, with its tangent direction."""
    p = resample_polyline(path_local, tokens)
    d = np.gradient(p, axis=0) if tokens > 1 else np.zeros_like(p)
    norm = np.linalg.norm(d, axis=1, keepdims=True)
    d = np.where(norm > 1e-9, d / np.maximum(norm, 1e-9), [1.0, 0.0])
    return np.concatenate([p, d], -1).astype(np.float32)


def path_of_motion(xy: np.ndarray, rng: np.random.Generator | None = None, jitter: float = 0.0) -> np.ndarray:
    """A coarse polyline through a motion's pelvis track (vertices every PATH_SPACING m, interior ones
    jittered), standing in for the planned path a motion was made from."""
    length = path_length(xy)
    n = max(2, int(round(length / PATH_SPACING)) + 1)
    p = resample_polyline(xy, n)
    if rng is not None and jitter > 0 and n > 2:
        p[1:-1] += rng.normal(0.0, jitter, (n - 2, 2))
    return p


def straight_trajectory(path_local: np.ndarray, tokens: int, start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """(tokens, 9) the planned path used directly as the root trajectory ("Ours*", no PathRefiner):
    even progress along the path, the pelvis upright facing along it at standing height, easing from
    the start anchor's pelvis and into the end anchor's over the first and last fifth."""
    from core.body.anny_body import anny_body
    from core.body.skeleton import standing_root

    p = path_features(path_local, tokens)
    heading = torch.from_numpy(np.arctan2(p[:, 3], p[:, 2]).astype(np.float64))
    upright = matrix_to_rot6d(standing_root(heading)).numpy()
    z = np.full(tokens, anny_body().standing_pelvis_height())
    six = upright.copy()
    ramp = max(1, tokens // 5)
    w = np.clip(np.arange(tokens) / ramp, 0, 1)
    w = np.minimum(w, np.clip((tokens - 1 - np.arange(tokens)) / ramp, 0, 1))
    w = w * w * (3 - 2 * w)
    head_w, tail = np.arange(tokens) < tokens / 2, np.arange(tokens) >= tokens / 2
    for mask, anchor in ((head_w, start), (tail, end)):
        z[mask] = w[mask] * z[mask] + (1 - w[mask]) * anchor[2]
        six[mask] = w[mask, None] * upright[mask] + (1 - w[mask, None]) * anchor[3:9]
    return np.concatenate([p[:, :2], z[:, None], six], -1).astype(np.float32)


# --- scene ------------------------------------------------------------------------------------


def scene_points(sp: ScenePoints, path_world: np.ndarray, frame: SegmentFrame, end_action: str, n: int,
                 radius: float, rng: np.random.Generator) -> np.ndarray:
    """(n, 4) furniture points within `radius` of the path, in the segment frame (zeros in an empty corridor)."""
    probe = resample_polyline(path_world, max(2, int(path_length(path_world) / 0.2) + 1))
    near = np.unique(np.concatenate([np.asarray(i, int) for i in sp.tree.query_ball_point(probe, radius)]
                                    + [np.zeros(0, int)]))
    near = near[sp.labels[near] != L.FLOOR]
    out = np.zeros((n, POINT_FEATURES), np.float32)
    if len(near):
        pick = near[rng.choice(len(near), size=n, replace=len(near) < n)]
        allowed = np.isin(sp.labels[pick], [L.ID[c] for c in ACTION_TABLE[end_action]["support"]])
        out[:, :2] = frame.xy_to_local(sp.points[pick, :2])
        out[:, 2] = sp.points[pick, 2]
        out[:, 3] = allowed
    return out


# --- batching ---------------------------------------------------------------------------------


def sinusoidal(tokens: int, width: int) -> torch.Tensor:
    """(tokens, width) the Transformer's sinusoidal time encoding."""
    pos = torch.arange(tokens, dtype=torch.float32)[:, None]
    div = torch.exp(torch.arange(0, width, 2, dtype=torch.float32) * (-math.log(10_000.0) / width))
    pe = torch.zeros(tokens, width)
    pe[:, 0::2], pe[:, 1::2] = torch.sin(pos * div), torch.cos(pos * div)
    return pe


def pad(sequences: list[np.ndarray], length: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Ragged (n_i, ...) arrays -> (B, N, ...) zero-padded and a (B, N) mask, True on real tokens."""
    n = length or max(len(s) for s in sequences)
    out = np.zeros((len(sequences), n, *sequences[0].shape[1:]), np.float32)
    mask = np.zeros((len(sequences), n), bool)
    for i, s in enumerate(sequences):
        out[i, :len(s)], mask[i, :len(s)] = s, True
    return out, mask


def _between_tokens(frames: int, tokens: int) -> tuple[torch.Tensor, torch.Tensor]:
    """For each output frame, the token before it and how far (0..1) it is on to the next one."""
    t = torch.from_numpy(token_frames(frames, tokens).astype(np.float32))
    f = torch.arange(frames, dtype=torch.float32)
    hi = torch.searchsorted(t, f).clamp(1, tokens - 1)
    w = ((f - t[hi - 1]) / (t[hi] - t[hi - 1]).clamp_min(1e-6)).clamp(0, 1)
    return hi - 1, w


def upsample(tokens: torch.Tensor, frames: int) -> torch.Tensor:
    """(n, F) token features -> (frames, F) on a cubic through every token (Catmull-Rom, one-sided at
    the ends): the speed changes smoothly from token to token, where straight lines between them would
    change it in a jolt at each one, ten times a second."""
    lo, w = _between_tokens(frames, len(tokens))
    w = w[:, None].to(tokens)
    if len(tokens) < 3:
        return tokens[lo] * (1 - w) + tokens[lo + 1] * w
    ends = torch.cat([2 * tokens[:1] - tokens[1:2], tokens, 2 * tokens[-1:] - tokens[-2:-1]])
    tangent = (ends[2:] - ends[:-2]) / 2  # per token interval
    w2, w3 = w * w, w * w * w
    return ((2 * w3 - 3 * w2 + 1) * tokens[lo] + (w3 - 2 * w2 + w) * tangent[lo]
            + (3 * w2 - 2 * w3) * tokens[lo + 1] + (w3 - w2) * tangent[lo + 1])


def upsample_rotations(tokens: torch.Tensor, frames: int) -> torch.Tensor:
    """(n, J, 3, 3) rotations -> (frames, J, 3, 3), each between its two tokens along the shortest arc
    (a blend of 6D features would cut through the middle of a large turn and snap at the end of it)."""
    lo, w = _between_tokens(frames, len(tokens))
    a, b = tokens[lo], tokens[lo + 1]
    step = matrix_to_axis_angle(a.transpose(-1, -2) @ b) * w.to(tokens)[:, None, None]
    return a @ axis_angle_to_matrix(step)
