"""Complete the motion between two anchors along a planned path: the public call of stage 3.

`complete(ms, start, end, path, model, samples=K, seed=s)` returns K `Motion`s (30 fps, world
frame) that start in the start anchor's pose, follow the path and end in the end anchor's pose. The
number of frames follows the path length and the walking speed the model learned (or `frames`); where
a sample would have to walk faster than anyone in the data to arrive in time, the segment is
completed again with the time that walk needs, and where it moves faster than a person it is slowed
down there (core.motion.retime), unless `frames` says how long it is.
A path too long for one pass (MAX_FRAMES) is cut into pieces completed one after another: each
piece ends in mid-walk, with no pose given, and the next one starts from the pose it reached.

The motion CVAE learnt the default Anny body. Another body shape runs through it at the default
body's size: heights are divided by the ratio of the two bodies' standing pelvis heights on the way
in and multiplied by it on the way out (a leg-length retarget; the rotations are kept), and the
motion says which body it was made for (`Motion.phenotype`), for the clean-up, scoring and export.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import torch

from core.anchors.local_scene import ScenePoints
from core.body.anny_body import anny_body
from core.body.model import Phenotype
from core.body.rotations import axis_angle_to_matrix, matrix_to_axis_angle, matrix_to_rot6d
from core.body.skeleton import heading_of, standing_root
from core.data.motion import FPS, Motion
from core.metrics.physical import joints_of, trunk_upright
from core.motion.heading import steady_heading
from core.motion.encoding import (MAX_FRAMES, PoseAnchor, SegmentFrame, action_index, anchor_features, decode_body,
                                  decode_root, path_features, path_length, resample_polyline, scene_points,
                                  straight_trajectory, token_count, upsample, upsample_rotations)
from core.motion.model import MotionModel
from core.motion.postopt import match_ends
from core.motion.retime import retime
from core.polyline import nearest_on_polyline
from core.scene.scene import Scene
from core.scene.sdf_grid import SDFGrid
from core.scene.support import Support

WALKING = 0.3  # m/s of pelvis speed above which a frame of an upright body is labelled "walk"...
UPRIGHT_DROP = 0.15  # ...(its trunk upright and its pelvis at most this far under its highest in the motion)
JOIN_BLEND = 15  # frames over which a chained piece eases onto the pose the previous one ended in
MAX_STRETCH = 1.5  # a sample past the model's max_walk had to run: it is completed again, this much longer at most


@dataclass
class MotionScene:
    """What stage 3 reads from a scene: surface points for the PointNets, the SDF and floor for the clean-up."""

    scene: Scene
    sdf_grid: SDFGrid | None = None

    @cached_property
    def points(self) -> ScenePoints:
        return ScenePoints.sample(self.scene)

    @property
    def sdf(self) -> SDFGrid:
        if self.sdf_grid is None:
            from core.scene.queries import SceneQueries

            self.sdf_grid = SDFGrid.build(SceneQueries(self.scene))
        return self.sdf_grid

    @cached_property
    def support(self) -> Support:
        """The SDF with the floor seen from above: what the clean-up and every quality figure read."""
        return Support.of_scene(self.scene, self.sdf)


def _heading(anchor: PoseAnchor) -> float:
    return float(heading_of(axis_angle_to_matrix(torch.from_numpy(np.asarray(anchor.rotations[0], np.float64)))))


def _with_ends(path: np.ndarray, start: PoseAnchor, end: PoseAnchor) -> np.ndarray:
    """The path from the start pelvis to the end pelvis (a planner may have snapped its ends to the grid)."""
    path = np.asarray(path, float).reshape(-1, 2)
    a, b = start.trans[:2].astype(float), end.trans[:2].astype(float)
    if not len(path):
        return np.stack([a, b])
    head = [a[None]] if np.linalg.norm(path[0] - a) > 0.05 else []
    tail = [b[None]] if np.linalg.norm(path[-1] - b) > 0.05 else []
    path = np.concatenate(head + [path] + tail)
    path[0], path[-1] = a, b
    return path


def condition(ms: MotionScene, start: PoseAnchor, end: PoseAnchor, path_world: np.ndarray, frames: int,
              model: MotionModel, rng: np.random.Generator, end_known: bool = True) -> dict[str, np.ndarray]:
    """The network's inputs for one piece (unbatched arrays) and the segment frame they are in."""
    cfg = model.config
    frame = SegmentFrame.between(start.trans[:2], end.trans[:2], _heading(start))
    n = token_count(frames)
    local = frame.xy_to_local(path_world)
    start_f, end_f = anchor_features(start, frame), anchor_features(end, frame, known=end_known)
    return {"path": path_features(local, n),
            "points": scene_points(ms.points, path_world, frame, end.action, cfg.points, cfg.scene_radius, rng),
            "start": start_f, "end": end_f, "start_action": np.int64(action_index(start.action)),
            "end_action": np.int64(action_index(end.action)), "mask": np.ones(n, bool),
            "straight": straight_trajectory(local, n, start_f, end_f if end_known else _walking_end(local, end_f)),
            "frame": frame}


def _walking_end(local_path: np.ndarray, end_f: np.ndarray) -> np.ndarray:
    """An upright standing-height stand-in for an unknown mid-walk end, for the Ours* trajectory."""
    from core.body.anny_body import anny_body

    d = local_path[-1] - local_path[-2]
    root = standing_root(torch.tensor(math.atan2(d[1], d[0]), dtype=torch.float64))
    out = end_f.copy()
    out[:2], out[2] = local_path[-1], anny_body().standing_pelvis_height()
    out[3:9] = matrix_to_rot6d(root).numpy()
    return out


def _batch(conds: list[dict]) -> dict[str, torch.Tensor]:
    return {k: torch.from_numpy(np.stack([c[k] for c in conds])) for k in conds[0] if k != "frame"}


def _to_motions(root: torch.Tensor, body: torch.Tensor, frames: int, segment: SegmentFrame | list,
                contacts: torch.Tensor | None = None) -> list[Motion]:
    """Raw token features (S, N, 9/126) and contact probabilities (S, N, 4) -> S world motions of
    `frames` frames."""
    out = []
    for s in range(len(root)):
        f = segment[s] if isinstance(segment, list) else segment
        r, b = root[s].double(), body[s].double()
        trans, orient = decode_root(r)
        rot = upsample_rotations(torch.cat([(f.turn(1) @ orient)[:, None], decode_body(b)], 1), frames)
        out.append(Motion(f.trans_to_world(upsample(trans, frames).numpy()), matrix_to_axis_angle(rot).numpy(), FPS,
                          contacts=None if contacts is None else upsample(contacts[s], frames).clamp(0, 1).numpy()))
    return out


def _label(motion: Motion, start: str, end: str) -> np.ndarray:
    """Per-frame actions: `start` until the body walks (up on its feet and moving), `end` after it last
    does. A pelvis drifting as the body gets up or sits down is still that action, not walking."""
    speed = np.linalg.norm(np.gradient(motion.trans[:, :2], axis=0), axis=1) * motion.fps
    upright = trunk_upright(joints_of(motion, anny_body().skeleton(motion.phenotype)))
    upright &= motion.trans[:, 2] > motion.trans[:, 2].max() - UPRIGHT_DROP
    moving = np.flatnonzero((speed > WALKING) & upright)
    actions = np.full(len(motion), start, dtype=object)
    if len(moving):
        actions[moving[0]:moving[-1] + 1] = "walk"
        actions[moving[-1] + 1:] = end
    else:
        actions[len(motion) // 2:] = end
    return actions.astype(str)


def _pieces(model: MotionModel, start: PoseAnchor, end: PoseAnchor, path: np.ndarray,
            frames: int) -> list[tuple[np.ndarray, int]]:
    """Cut a long segment into pieces of at most MAX_FRAMES frames: (path part, frames) each.
    Cuts fall at even times; where the body is on the path at a cut time follows the learned timing."""
    k = math.ceil((frames - 1) / (MAX_FRAMES - 1))
    if k == 1:
        return [(path, frames)]
    c = model.config
    length = path_length(path)
    lead, tail = c.start_frames[c.actions.index(start.action)], c.end_frames[c.actions.index(end.action)]
    walking = max(frames - 1 - lead - tail, 1.0)
    cuts = [length * float(np.clip((j * (frames - 1) / k - lead) / walking, 0.0, 1.0)) for j in range(k + 1)]
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    out = []
    for j in range(k):
        inner = (s > cuts[j]) & (s < cuts[j + 1])
        ends = [np.array([np.interp(v, s, path[:, 0]), np.interp(v, s, path[:, 1])]) for v in cuts[j:j + 2]]
        out.append((np.concatenate([ends[0][None], path[inner], ends[1][None]]),
                    int(round((j + 1) * (frames - 1) / k)) - int(round(j * (frames - 1) / k)) + 1))
    return out


def _from_where_it_is(piece: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """The rest of a (K, 2) piece of path from the point on it nearest to `xy`, starting at `xy`."""
    xy = np.asarray(xy, float)
    k = int(nearest_on_polyline(xy[None], piece)[1][0])
    return np.concatenate([xy[None], piece[k + 1:]])


def height_ratio(phenotype: Phenotype) -> float:
    """How much taller than the default body `phenotype` stands, pelvis over floor (1 for the default)."""
    body = anny_body()
    return 1.0 if phenotype == Phenotype() else body.standing_pelvis_height(phenotype) / body.standing_pelvis_height()


def _scaled_height(anchor: PoseAnchor, factor: float) -> PoseAnchor:
    return PoseAnchor(anchor.action, anchor.trans * np.array([1.0, 1.0, factor]), anchor.rotations)


def _top_speed(trans: np.ndarray) -> float:
    """m/s, the fastest the pelvis moves over the floor (over a third of a second)."""
    step = np.linalg.norm(trans[10:, :2] - trans[:-10, :2], axis=1) * FPS / 10
    return float(step.max(initial=0.0))


def _complete(ms: MotionScene, start: PoseAnchor, end: PoseAnchor, path: np.ndarray, model: MotionModel,
              samples: int, seed: int, refine: bool, total: int) -> tuple[list[list[Motion]], list]:
    """Each sample's pieces of `total` frames, completed one pass per piece."""
    rng = np.random.default_rng(seed)
    generator = torch.Generator().manual_seed(seed)
    pieces = _pieces(model, start, end, path, total)
    starts = [start] * samples
    parts: list[list[Motion]] = [[] for _ in range(samples)]
    for j, (piece, n) in enumerate(pieces):
        last = j == len(pieces) - 1
        target = end if last else PoseAnchor("walk", np.array([*piece[-1], 0.0]), end.rotations)
        # A piece goes on from where each sample's body got to, which the learned timing only estimated:
        # from the planned cut it would walk back to it first.
        conds = [condition(ms, a, target, _from_where_it_is(piece, a.trans[:2]) if j else piece, n, model, rng,
                           end_known=last) for a in starts]
        root, body, contacts = model.sample(_batch(conds), generator, refine=refine)
        motions = _to_motions(root, body, n, [c["frame"] for c in conds], contacts)
        for s, m in enumerate(motions):
            if j:  # continue exactly where the previous piece stopped (its last frame is this one's first)
                m = match_ends(m, starts[s], None, JOIN_BLEND)
                m = Motion(m.trans[1:], m.rotations[1:], m.fps, contacts=None if m.contacts is None else m.contacts[1:])
            parts[s].append(m)
        starts = [PoseAnchor.of_frame(p[-1], len(p[-1]) - 1, "walk") for p in parts]
    return parts, pieces


def complete(ms: MotionScene, start: PoseAnchor, end: PoseAnchor, path: np.ndarray, model: MotionModel,
             samples: int = 1, seed: int = 0, refine: bool = True, frames: int | None = None,
             phenotype: Phenotype = Phenotype()) -> list[Motion]:
    """`samples` motions of the `phenotype` body from `start` to `end` along `path` ((K, 2) world
    polyline), one batched pass per piece. `refine=False` uses the planned path directly as the
    trajectory (the paper's "Ours*")."""
    ratio = height_ratio(phenotype)
    start, end = _scaled_height(start, 1.0 / ratio), _scaled_height(end, 1.0 / ratio)
    path = _with_ends(path, start, end)
    total = frames or model.frames_for(path_length(path), start.action, end.action)
    parts, pieces = _complete(ms, start, end, path, model, samples, seed, refine, total)
    rush = max(_top_speed(np.concatenate([p.trans for p in ps])) for ps in parts) / model.config.max_walk
    if frames is None and rush > 1.0:  # a sample had to run to get there in time: all of them get longer
        total = int(round(total * min(rush, MAX_STRETCH)))
        parts, pieces = _complete(ms, start, end, path, model, samples, seed, refine, total)
    out = []
    for s in range(samples):
        known = all(p.contacts is not None for p in parts[s])
        m = Motion(np.concatenate([p.trans for p in parts[s]]), np.concatenate([p.rotations for p in parts[s]]), FPS,
                   contacts=np.concatenate([p.contacts for p in parts[s]]) if known else None)
        m = steady_heading(m if frames else retime(m))
        m.actions = _label(m, start.action, end.action)
        m.trans[:, 2] *= ratio
        m.meta = {"generator": "core.motion.complete", "refined": refine, "seed": seed, "sample": s,
                  "pieces": len(pieces), "start": start.action, "end": end.action,
                  "path": resample_polyline(path, max(2, len(path))).tolist(), "body": phenotype.as_meta()}
        out.append(m)
    return out
