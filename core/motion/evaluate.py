"""The paper's Table 3 on unseen rooms: how natural (FD) and diverse (APD) completed motions are.

Inputs come from the motion dataset's test split (test-seed rooms only): each segment's first and
last frames are the start and end anchors, a coarse polyline through its pelvis track is the planned
path (the dataset keeps anchors, not the planner's output), and the segment itself is the reference
motion FD compares against. Rows, each without and with the post-optimisation (core.motion.postopt):
- Procedural baseline: the data generator (core.data.segments) run again for the same anchors along
  the same path, with fresh random style;
- Ours*: the MotionSynthesizer on the planned path used directly as trajectory (no PathRefiner);
- Ours: PathRefiner + MotionSynthesizer.
FD is computed on the encoder's features of 2 s windows; "FD walk (real)" compares the windows that
lie wholly inside a walking stretch (core.metrics.motion_quality, read from the motion itself, the same
for every row) with the real retargeted walk clips, and a glide control (the procedural motions with
their legs frozen) gives the scale it is read on. APD: mean pairwise distance between the samples
of one anchor pair (pelvis position + axis-angle of every joint, resampled to a common length),
averaged over pairs. Non-collision: share of scoring-mesh vertices with SDF > -2 cm; contact: share of
frames with a vertex within 2 cm of a surface; foot skate: stance sliding of the foot joints (cm per
frame); end error: the largest joint distance at the first/last frame to the anchor poses (cm). The
motion-quality columns (core.metrics.motion_quality) count pops and spins per 1,000 frames and the
share of frames with a foot more than 2 cm under its support, and give the median over walking
stretches of step length, cadence, planted-foot share, lower-foot skate, facing p95 and pelvis jerk;
the real clips (walks unrolled, get-ups) are a reference row measured by the same code.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg
import torch

from core.body.anny_body import anny_body
from core.body.skeleton import INDEX
from core.data.motion import Motion
from core.metrics.diversity import apd, resample_frames
from core.metrics.motion_quality import MotionQuality, motion_quality
from core.metrics.physical import CONTACT_TOLERANCE, foot_report, grounded_heights, joints_of
from core.metrics.table import Table
from core.motion.complete import MotionScene, complete
from core.motion.encoder import MotionEncoder, encode, load_encoder
from core.motion.encoding import PoseAnchor, path_of_motion
from core.motion.model import MotionModel
from core.motion.postopt import postoptimise

ROWS = {"procedural": "Procedural baseline", "ours_star": "Ours*", "ours": "Ours"}
QUALITY = ("Pops /1k frames", "Spins /1k frames", "Feet under 2 cm (%)", "Floating (%)", "Step (m)",
           "Cadence (/s)", "Planted (%)", "Skate (cm/frame)", "Facing p95 (deg)", "Pelvis jerk (m/s3)")
FIGURES = ("FD", "APD", "FD walk (real)", "Non-collision", "Contact", "Foot skate (cm)", "End error (cm)", *QUALITY)
COLUMNS = [f"{c} {o}" for o in ("w/o opt", "w/ opt") for c in FIGURES]
COLLISION_TOLERANCE = 0.02  # m a vertex may be inside the scene and still count as not colliding
APD_FRAMES = 60
FRAME_STEP = 3  # physical figures look at every 3rd frame


def frechet_distance(a: np.ndarray, b: np.ndarray) -> float:
    """||mu1 - mu2||^2 + Tr(S1 + S2 - 2 sqrtm(S1 S2)); 1e-6 I is added when sqrtm is not finite.
    NaN when either set has fewer than two features (no covariance)."""
    if len(a) < 2 or len(b) < 2:
        return float("nan")
    mu1, mu2 = a.mean(0), b.mean(0)
    s1, s2 = np.cov(a, rowvar=False), np.cov(b, rowvar=False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", scipy.linalg.LinAlgWarning)
        try:
            trace_root = float(np.trace(np.real(scipy.linalg.sqrtm(s1 @ s2))))
        except np.linalg.LinAlgError:
            trace_root = float("nan")
    if not np.isfinite(trace_root):
        # Tr sqrtm(S1 S2) = Tr sqrtm(A S2 A) with A = sqrtm(S1): symmetric, so eigenvalues stay real.
        eye = 1e-6 * np.eye(len(s1))
        a_half = np.real(scipy.linalg.sqrtm(s1 + eye))
        trace_root = float(np.sqrt(np.clip(np.linalg.eigvalsh(a_half @ (s2 + eye) @ a_half), 0, None)).sum())
    return float(np.sum((mu1 - mu2) ** 2) + np.trace(s1 + s2) - 2 * trace_root)


@dataclass
class Case:
    """One test segment: its room, anchors, planned path and the reference motion."""

    scene: MotionScene
    start: PoseAnchor
    end: PoseAnchor
    path: np.ndarray
    reference: Motion


def test_cases(scenes: int, per_scene: int, seed: int) -> list[Case]:
    from core.data.datasets import motion_dataset, unpack_motions
    from core.motion.training import room_of

    arrays, _ = motion_dataset(seed, scenes * per_scene, "test", per_room=per_scene)
    rooms: dict[str, MotionScene] = {}
    cases = []
    for m in unpack_motions(arrays):
        key = str(m.meta["scene"])
        rooms.setdefault(key, MotionScene(room_of(m)))
        cases.append(Case(rooms[key], PoseAnchor.of_frame(m, 0), PoseAnchor.of_frame(m, len(m) - 1),
                          path_of_motion(m.trans[:, :2]), m))
    return cases


def procedural_samples(case: Case, samples: int, seed: int) -> list[Motion]:
    """The data generator for the same anchors, walking the same path (its ends meet its transitions)."""
    from core.data.segments import Anchor, segment

    meta = case.reference.meta
    anchors = [Anchor(d["action"], np.array(d["xy"]), d["heading"], d["support"], d["object"])
               for d in (meta["start"], meta["goal"])]
    inner = case.path[1:-1]

    def plan(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return np.concatenate([a[None], inner, b[None]])

    return [segment(anchors[0], anchors[1], plan, np.random.default_rng([seed, s, 7])) for s in range(samples)]


def _vertices_sdf(case: Case, m: Motion) -> np.ndarray:
    frames = np.arange(0, len(m), FRAME_STEP)
    with torch.no_grad():
        v = anny_body().forward(m.pose(frames), topology="scoring").vertices.float()
        return case.scene.support(v).numpy()


def walking_features(encoder: MotionEncoder, motions: list[Motion], reports: list[MotionQuality]) -> np.ndarray:
    """Features of the windows that lie wholly inside a walking stretch of their motion's quality report:
    walking as anyone reading the motion would find it. A row's own per-frame labels would let in its
    getting up and settling in wherever the pelvis drifts faster than a walk."""
    half = encoder.config.window // 2
    parts = []
    for m, q in zip(motions, reports):
        inside = np.zeros(len(m) + 1, int)
        for s in q.stretches:
            inside[s.start:s.stop] = 1
        run = np.concatenate([[0], np.cumsum(inside)])  # walking frames before each frame

        def whole(_, mid, run=run, n=len(m)):
            lo, hi = np.clip(mid - half, 0, n), np.clip(mid + half, 0, n)
            return (run[hi] - run[lo]) == hi - lo

        parts.append(encode(encoder, [m], frames=whole))
    return np.concatenate(parts) if parts else np.zeros((0, encoder.config.feature), np.float32)


def glide_control(motions: list[Motion]) -> list[Motion]:
    """The motions with their legs frozen in the first frame's pose: a glide, the scale FD walk is read on."""
    legs = [INDEX[f"{s}_{j}"] for s in ("left", "right") for j in ("hip", "knee", "ankle", "foot")]
    out = []
    for m in motions:
        rot = m.rotations.copy()
        rot[:, legs] = rot[:1, legs]
        out.append(replace(m, rotations=rot, contacts=None))
    return out


def _end_error(m: Motion, case: Case, skel) -> float:
    ends = Motion(np.stack([m.trans[0], m.trans[-1]]), np.stack([m.rotations[0], m.rotations[-1]]))
    anchors = Motion(np.stack([case.start.trans, case.end.trans]), np.stack([case.start.rotations,
                                                                             case.end.rotations]))
    return float(np.linalg.norm(joints_of(ends, skel) - joints_of(anchors, skel), axis=-1).max())


def quality_reports(samples: list[list[Motion]], cases: list[Case]) -> list[MotionQuality]:
    """The motion-quality report of every sample, on its case's scene (flattened in sample order)."""
    return [motion_quality(m, case.scene.support) for case, ms in zip(cases, samples) for m in ms]


def summarise(samples: list[list[Motion]], cases: list[Case], encoder: MotionEncoder, reference: np.ndarray,
              real_walk: np.ndarray, reports: list[MotionQuality]) -> list[float]:
    """One row's figures (FIGURES order) from its samples, per case, and their `quality_reports`."""
    skel = anny_body().skeleton()
    grounded = grounded_heights(skel, anny_body().standing_pelvis_height())
    motions = [m for ms in samples for m in ms]
    feats = encode(encoder, motions)
    walk = walking_features(encoder, motions, reports)
    apds = [apd(np.stack([np.concatenate([resample_frames(m.trans, APD_FRAMES).ravel(),
                                          resample_frames(m.rotations, APD_FRAMES).ravel()]) for m in ms]))
            for ms in samples]
    free, touch, skate, ends = [], [], [], []
    for case, ms in zip(cases, samples):
        for m in ms:
            d = _vertices_sdf(case, m)
            free.append(float((d > -COLLISION_TOLERANCE).mean()))
            touch.append(float((d.min(1) < CONTACT_TOLERANCE).mean()))
            skate.append(foot_report(joints_of(m, skel), grounded).skate_mean)
            ends.append(_end_error(m, case, skel))
    fd_walk = frechet_distance(walk, real_walk)
    quality = quality_figures(reports)
    return [frechet_distance(feats, reference), float(np.mean(apds)), fd_walk, float(np.mean(free)),
            float(np.mean(touch)), 100 * float(np.mean(skate)), 100 * float(np.max(ends)), *quality]


def quality_figures(reports: list[MotionQuality]) -> list[float]:
    """The QUALITY columns over a row's motion-quality reports."""
    frames = max(sum(len(q) for q in reports), 1)
    stretches = [s for q in reports for s in q.stretches]

    def median(values) -> float:
        values = [v for v in values if np.isfinite(v)]
        return float(np.median(values)) if values else float("nan")

    return [1000 * sum(int(q.pops.sum()) for q in reports) / frames,
            1000 * sum(int(q.spins.sum()) for q in reports) / frames,
            100 * sum(int(q.sinks.sum()) for q in reports) / frames,
            100 * sum(int(q.floats.sum()) for q in reports) / frames,
            median(s.step_length for s in stretches), median(s.cadence for s in stretches),
            100 * median(s.planted_share for s in stretches),
            100 * median(s.skate for s in stretches) / (reports[0].fps if reports else 30.0),
            median(s.facing_p95 for s in stretches), median(s.jerk for s in stretches)]


def real_walk_features(encoder: MotionEncoder) -> np.ndarray:
    """Encoder features of the real walks (the DeepMimic walks are one or two strides: unrolled)."""
    from core.data.deepmimic import MOTIONS_DIR, unrolled
    from core.data.motion import FPS, load_motion

    clips = [unrolled(load_motion(MOTIONS_DIR / f"{n}.npz"), 4 * encoder.config.window / FPS)
             for n in ("walk", "walker_walk_forward")]
    return np.concatenate([encode(encoder, [c], stride=2) for c in clips])


def real_clips_row() -> list[float]:
    """The reference row: the real clips measured by the motion-quality report, on an endless floor
    (the other figures compare generated motions with references, so they do not apply)."""
    from core.data.deepmimic import reference_clips

    quality = quality_figures([motion_quality(m) for m in reference_clips().values()])
    blank = [float("nan")] * (len(FIGURES) - len(QUALITY))
    return blank + quality + [float("nan")] * len(FIGURES)


def table3(scenes: int = 10, samples: int = 5, seed: int = 0, progress: Callable[[str], None] | None = None,
           per_scene: int = 2, model: MotionModel | None = None, encoder: MotionEncoder | None = None) -> Table:
    from core.motion.training import load_motion_model

    if samples < 2:
        raise ValueError("Table 3's APD needs at least two samples per anchor pair")
    t0 = time.perf_counter()
    model = model or load_motion_model()
    encoder = encoder or load_encoder()
    cases = test_cases(scenes, per_scene, seed)
    figures: dict[tuple[str, bool], list[list[Motion]]] = {(r, o): [] for r in ROWS for o in (False, True)}
    for k, case in enumerate(cases):
        raw = {"procedural": procedural_samples(case, samples, seed + k),
               "ours_star": complete(case.scene, case.start, case.end, case.path, model, samples, seed + k,
                                     refine=False),
               "ours": complete(case.scene, case.start, case.end, case.path, model, samples, seed + k)}
        for row, ms in raw.items():
            figures[row, False].append(ms)
            figures[row, True].append([postoptimise(m, case.scene.support, case.start, case.end, path=case.path)
                                       for m in ms])
        if progress:
            progress(f"table 3: segment {k + 1}/{len(cases)}")
    reference = encode(encoder, [c.reference for c in cases])
    real_walk = real_walk_features(encoder)
    reports = {key: quality_reports(ms, cases) for key, ms in figures.items()}
    # Frozen legs leave the pelvis, and so the walking stretches, as they were: the reports hold for the glide.
    procedural = [m for ms in figures["procedural", False] for m in ms]
    glide = frechet_distance(walking_features(encoder, glide_control(procedural), reports["procedural", False]),
                             real_walk)
    rows = {}
    for row, name in ROWS.items():
        rows[name] = [v for opt in (False, True)
                      for v in summarise(figures[row, opt], cases, encoder, reference, real_walk, reports[row, opt])]
    rows["Real clips (reference)"] = real_clips_row()
    rooms = sorted({c.scene.scene.source for c in cases})
    return Table(
        "Table 3: motion completion on unseen rooms", COLUMNS, rows,
        notes=[f"{len(cases)} segments (start/end anchors + planned path) from the motion dataset's test split in "
               f"{len(rooms)} test-seed rooms, {samples} samples each; FD on {encoder.config.feature}-d encoder "
               "features of 2 s windows against the test segments themselves; FD walk (real): windows wholly "
               "inside a walking stretch (the motion-quality report's) against the real retargeted walk clips, on "
               f"which a glide (the procedural motions with their legs frozen) reads {glide:.2f}; APD on pelvis "
               f"position + axis-angle per joint over {APD_FRAMES} resampled frames; non-collision: share of "
               f"vertices with SDF > -{COLLISION_TOLERANCE} m; contact: share of frames with a vertex within "
               f"{CONTACT_TOLERANCE} m of a surface; foot skate in cm per frame of stance; end error: worst joint "
               "distance to the anchor poses at the first/last frame.",
               f"{time.perf_counter() - t0:.0f} s on this machine."],
        setup={"scenes": rooms, "segments": len(cases), "samples": samples, "seed": seed, "per_scene": per_scene})

