"""The whole method as one object: scene -> anchors -> paths -> motions -> one continuous motion.

`Pipeline(scene).run(request)` computes what the request asks for and caches every stage's result
under a key made of its own inputs and the keys of what it depends on, so a changed input (a seed,
an anchor dragged, a mask painted, another alternative chosen) recomputes only the stages downstream
of it; everything upstream is handed back bit-identical. Each stage holds K alternatives and a per-item
choice among them (`StageSettings.choice`). Progress goes to a callback per unit of work and a
`threading.Event` cancels a run between units. The CLI (`scenemotion synth`) and the studio both drive
exactly this API and nothing else of the method.
"""

from __future__ import annotations

import hashlib
import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Hashable
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np
import torch

from core.anchors.optimise import OptimiseConfig
from core.anchors.placement import PlacementScene, score_at, settle_height
from core.anchors.stage import PlacedAnchor, parse_actions, place_anchors
from core.body.anny_body import anny_body
from core.body.model import Phenotype
from core.body.rotations import matrix_to_axis_angle, rotation_z
from core.data.motion import FPS, Motion
from core.errors import UserError
from core.planning.constraints import Constraint
from core.parallel import Pool
from core.planning.planner import PlannedPath, PlanningScene, plan_paths
from core.scene.scene import Scene

STAGES = ("anchors", "paths", "motion")
HOLD_SECONDS = 1.0  # a single action has no path: its motion holds the anchor pose this long
REST_SECONDS = 0.5  # a motion sitting, lying or squatting down rests there this long before it goes on or ends
RESTS = ("sit", "lie", "squat")
REVERSAL = np.radians(60.0)  # a walk anchor where the route turns further than this is a stop
TURNED_DEPTH = 0.02  # m a walk anchor turned to face its way may be inside the scene
SPOT_REACH = 1.0  # m from an anchor's standing spot to the walkable floor its paths start from ...
BED_REACH = 1.8  # ... and from a lying pelvis, which may be in the middle of a wide bed


class Cancelled(Exception):
    """A run was cancelled through its event; nothing of the unfinished stage was cached."""


@dataclass(frozen=True)
class StageSettings:
    seed: int = 0
    samples: int = 1  # K alternatives computed and held
    choice: tuple[int, ...] = ()  # per item (anchor / pair / segment), which alternative goes downstream; 0 if absent

    def chosen(self, item: int) -> int:
        k = self.choice[item] if item < len(self.choice) else 0
        if not 0 <= k < self.samples:
            raise UserError(f"alternative {k} was chosen for item {item}, but only {self.samples} are held.")
        return k


@dataclass(frozen=True)
class AnchorEdit:
    """The user moved anchor `index` to `xy` facing `yaw` (the pose stays)."""

    index: int
    xy: tuple[float, float]
    yaw: float


@dataclass(frozen=True)
class Request:
    actions: tuple[str, ...]
    anchors: StageSettings = StageSettings()
    paths: StageSettings = StageSettings()
    motion: StageSettings = StageSettings()
    edits: tuple[AnchorEdit, ...] = ()
    constraints: tuple[Constraint, ...] = ()
    refine_anchors: bool = True
    optimise_anchors: bool = False
    refine_paths: bool = True  # stage 3's PathRefiner (False: the planned path is the trajectory)
    optimise_motion: bool = False
    body: Phenotype = Phenotype()  # the Anny body shape every stage poses

    @classmethod
    def of(cls, actions: str | tuple[str, ...], seed: int = 0, samples: int = 1, **kw) -> "Request":
        """Every stage with the same seed and K, e.g. Request.of("lie,sit,stand", seed=3)."""
        names = tuple(parse_actions(actions) if isinstance(actions, str) else actions)
        s = StageSettings(seed, samples)
        return cls(names, s, s, s, **kw)


@dataclass(frozen=True)
class Progress:
    stage: str
    done: int
    total: int
    note: str = ""


@dataclass
class Result:
    anchors: list[list[PlacedAnchor]]  # [anchor][alternative]
    chosen_anchors: list[PlacedAnchor]  # after the choice and the edits
    anchor_valid: list[bool]  # False where an edit put an anchor somewhere its pose does not fit
    paths: list[list[PlannedPath]]  # [pair][alternative]
    chosen_paths: list[PlannedPath]
    segments: list[list[Motion]]  # [segment][alternative]
    motion: Motion  # the chosen segments joined
    seconds: dict[str, float] = field(default_factory=dict)  # per stage, 0 where the cache answered
    recomputed: tuple[str, ...] = ()


@dataclass
class Models:
    """The trained checkpoints, loaded on first use (a missing one is a UserError saying how to train it)."""

    @cached_property
    def pose(self):
        from core.anchors.pose_cvae import load_pose_cvae

        return load_pose_cvae()

    @cached_property
    def refiner(self):
        from core.anchors.refiner import load_refiner

        return load_refiner()

    @cached_property
    def mapper(self):
        from core.planning.mapper import load_mapper

        return load_mapper()

    @cached_property
    def motion(self):
        from core.motion.training import load_motion_model

        return load_motion_model()


class _Cache:
    """Stage results by key, the last few per stage (an undo goes back to a cached result)."""

    def __init__(self, per_stage: int = 8) -> None:
        self.per_stage = per_stage
        self.stages: dict[str, OrderedDict] = {s: OrderedDict() for s in STAGES}

    def get(self, stage: str, key: Hashable):
        entries = self.stages[stage]
        if key in entries:
            entries.move_to_end(key)
        return entries.get(key)

    def clear(self) -> None:
        for entries in self.stages.values():
            entries.clear()

    def put(self, stage: str, key: Hashable, value) -> None:
        entries = self.stages[stage]
        entries[key] = value
        while len(entries) > self.per_stage:
            entries.popitem(last=False)


def _digest(constraints: tuple[Constraint, ...]) -> str:
    h = hashlib.sha256()
    for c in constraints:
        h.update(c.mode.encode())
        h.update(np.packbits(np.asarray(c.mask, bool)).tobytes())
        h.update(str(np.shape(c.mask)).encode())
    return h.hexdigest()


def world_pose(anchor: PlacedAnchor):
    """The anchor as stage 3 reads it: action, world pelvis and axis-angle rotations, root turned by yaw."""
    from core.motion.encoding import PoseAnchor

    body, c = anchor.body, anchor.choice
    rot = np.array(body.pose.rotations, np.float64)
    root = rotation_z(torch.tensor(c.yaw, dtype=torch.float64)) @ torch.from_numpy(rot[0])
    aa = matrix_to_axis_angle(torch.from_numpy(rot)).numpy()
    aa[0] = matrix_to_axis_angle(root).numpy()
    z = body.support_height + body.pose.pelvis_height + c.z
    return PoseAnchor(c.action, np.array([c.xy[0], c.xy[1], z]), aa)


def walking_through(poses: list, paths: list[np.ndarray], depth: Callable[[object], float]) -> list:
    """Walk anchors face along the way the body walks through them (the path arriving at them, or for
    a first anchor the one leaving it): a walking pose's own facing means nothing, and meeting it
    would make the body turn on the spot at full walking speed. Where the way on turns back by more
    than REVERSAL, the body stops there (the anchor becomes a stand) and turns before it goes on. A
    turned pose that would be deeper in the scene (`depth`, m) than the placed one keeps its facing."""
    out = list(poses)
    for i, pose in enumerate(poses):
        if pose.action != "walk" or not paths:
            continue
        here = pose.trans[:2]
        before = np.vstack([np.asarray(paths[i - 1], float).reshape(-1, 2), here])[::-1] if i > 0 else None
        after = np.vstack([here, np.asarray(paths[i], float).reshape(-1, 2)]) if i < len(paths) else None
        back = None if before is None else _direction(before)  # the way it came, looking back from here
        arriving = None if back is None else -back
        leaving = None if after is None else _direction(after)
        way = arriving if arriving is not None else leaving
        if way is None:
            continue
        turned = pose.facing(float(np.arctan2(way[1], way[0])))
        if depth(turned) <= max(depth(pose), TURNED_DEPTH):
            out[i] = turned
        if arriving is not None and leaving is not None and np.dot(arriving, leaving) < np.cos(REVERSAL):
            out[i] = replace(out[i], action="stand")
    return out


def _direction(path: np.ndarray, reach: float = 0.5) -> np.ndarray | None:
    """The unit direction a (K, 2) path leaves its first point in, towards its point `reach` m on (the
    path a body walks is joined to the anchor's pelvis, which may lie off the planned path's end)."""
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    if s[-1] < 1e-3:
        return None
    u = min(reach, s[-1])
    d = np.array([np.interp(u, s, path[:, 0]), np.interp(u, s, path[:, 1])]) - path[0]
    n = np.linalg.norm(d)
    return d / n if n > 1e-3 else None


def standing_spot(floor: np.ndarray, grid, anchor: PlacedAnchor) -> np.ndarray:
    """Where paths to and from this anchor meet the floor: the walkable cell of `floor` (the scene's
    main walkable region) nearest to the pelvis for floor actions, to the point in front of a seat, to
    the pelvis of a lying body. A UserError when none is within reach."""
    c = anchor.choice
    target, reach = np.asarray(c.xy, float), SPOT_REACH
    if c.action == "lie":
        reach = BED_REACH
    elif anchor.body.support_height > 0.02:  # a sitter stands up in front of the seat
        target = target + 0.35 * np.array([np.cos(c.yaw), np.sin(c.yaw)])
    cells = np.argwhere(floor)
    if not len(cells):
        raise UserError("the scene has no walkable floor to walk on.")
    centres = grid.center_of(cells)
    d = np.linalg.norm(centres - target, axis=1)
    k = int(np.argmin(d))
    if d[k] > reach:
        raise UserError(f"the '{c.action}' anchor at ({c.xy[0]:.2f}, {c.xy[1]:.2f}) m cannot be reached: no floor "
                        f"joined to the rest of the room within {reach:g} m of it.")
    return centres[k]


class Pipeline:
    def __init__(self, scene: Scene, models: Models | None = None,
                 progress: Callable[[Progress], None] | None = None) -> None:
        self.scene, self.models, self.progress = scene, models or Models(), progress
        self.cache = _Cache()

    @cached_property
    def placement(self) -> PlacementScene:
        return PlacementScene.build(self.scene)

    @cached_property
    def planning(self) -> PlanningScene:
        return PlanningScene.build(self.scene)

    @cached_property
    def floor(self) -> np.ndarray:
        """The largest connected walkable region: every path runs in it, so any two anchors are joined."""
        from core.data.paths import main_component

        return main_component(self.planning.walkable)

    @cached_property
    def mapper_scene(self):
        from core.planning.mapper import MapperScene

        return MapperScene.build(self.planning.walkable, self.planning.grid)

    @cached_property
    def motion_scene(self):
        from core.motion.complete import MotionScene

        return MotionScene(self.scene, self.placement.sdf)

    def anchor_fit(self, anchor: PlacedAnchor, xy: tuple[float, float], yaw: float) -> float:
        """The placement score of `anchor`'s pose moved to xy, yaw (NaN: it does not fit there), for
        live feedback while an anchor is dragged."""
        return self._fit(anchor, xy, yaw)[0]

    def _fit(self, anchor: PlacedAnchor, xy, yaw: float) -> tuple[float, float]:
        """(score, resting height offset) of `anchor`'s pose at xy, yaw; NaN both where it does not fit."""
        score, z = score_at(self.placement, anchor.body, torch.tensor([xy], dtype=torch.float32),
                            torch.tensor([yaw], dtype=torch.float32))
        return float(score[0]), float(z[0])

    # --- the run ---------------------------------------------------------------------------------

    def run(self, request: Request, cancel: threading.Event | None = None) -> Result:
        if not request.actions:
            raise UserError("give at least one action.")
        seconds: dict[str, float] = {}
        recomputed: list[str] = []

        def stage(name: str, key: Hashable, compute: Callable[[], object]):
            got = self.cache.get(name, key)
            t0 = time.perf_counter()
            if got is None:
                got = compute()
                self.cache.put(name, key, got)
                recomputed.append(name)
            seconds[name] = time.perf_counter() - t0
            return got

        check = (lambda: cancel is not None and cancel.is_set())
        a_key = ("anchors", request.actions, request.anchors.seed, request.anchors.samples, request.refine_anchors,
                 request.optimise_anchors, request.body)
        alternatives = stage("anchors", a_key, lambda: self._anchors(request, check))
        chosen, valid = self._chosen_anchors(request, alternatives)
        spots = [standing_spot(self.floor, self.planning.grid, a) for a in chosen]
        p_key = (a_key, request.anchors.choice, request.edits, _digest(request.constraints), request.paths.seed,
                 request.paths.samples)
        paths = stage("paths", p_key, lambda: self._paths(request, spots, check))
        chosen_paths = [alts[request.paths.chosen(i)] for i, alts in enumerate(paths)]
        m_key = (p_key, request.paths.choice, request.motion.seed, request.motion.samples, request.refine_paths,
                 request.optimise_motion)
        segments = stage("motion", m_key, lambda: self._motions(request, chosen, chosen_paths, check))
        motion = self._joined(request, chosen, segments)
        return Result(alternatives, chosen, valid, paths, chosen_paths, segments, motion, seconds, tuple(recomputed))

    def _report(self, stage: str, done: int, total: int, note: str = "") -> None:
        if self.progress:
            self.progress(Progress(stage, done, total, note))

    def _guard(self, check: Callable[[], bool]) -> None:
        if check():
            raise Cancelled()

    # --- stage 1 ---------------------------------------------------------------------------------

    def _anchors(self, request: Request, check) -> list[list[PlacedAnchor]]:
        s = request.anchors
        self._guard(check)
        self._load_for_anchors(request)
        with Pool(self) as pool:
            jobs = [pool.submit(_anchor_set, request, s.seed + k) for k in range(s.samples)]
            sets = []
            for k, job in enumerate(jobs):
                self._guard(check)
                self._report("anchors", k, s.samples, f"alternative {k + 1} of {s.samples}")
                sets.append(job.result())
        self._report("anchors", s.samples, s.samples)
        return [list(per_anchor) for per_anchor in zip(*sets)]

    def _load_for_anchors(self, request: Request) -> None:
        """What place_anchors reads, built here: the workers forked on the first job then start with it, and a
        missing checkpoint is said once."""
        _ = self.placement, self.models.pose
        if request.refine_anchors:
            _ = self.models.refiner

    def _chosen_anchors(self, request: Request, alternatives) -> tuple[list[PlacedAnchor], list[bool]]:
        chosen = [alts[request.anchors.chosen(i)] for i, alts in enumerate(alternatives)]
        valid = [True] * len(chosen)
        for e in request.edits:
            if not 0 <= e.index < len(chosen):
                raise UserError(f"anchor {e.index} was moved, but there are {len(chosen)} anchors.")
            a = chosen[e.index]
            score, z = self._fit(a, e.xy, e.yaw)
            valid[e.index] = bool(np.isfinite(score))
            # An unfitting spot keeps the old resting height; a fitting one settles as a sampled anchor does.
            rest = settle_height(self.placement, a.body, e.xy, e.yaw, z) if valid[e.index] else a.choice.z
            choice = replace(a.choice, xy=np.asarray(e.xy, float), yaw=float(e.yaw), z=rest,
                             cell=tuple(int(v) for v in self.placement.grid.cell_of(np.asarray(e.xy))), score=score)
            chosen[e.index] = PlacedAnchor(choice, a.body, ())
        return chosen, valid

    # --- stage 2 ---------------------------------------------------------------------------------

    def _paths(self, request: Request, spots: list[np.ndarray], check) -> list[list[PlannedPath]]:
        from core.planning.mapper import sample_maps

        s, mapper, out = request.paths, self.models.mapper, []
        cells = [tuple(int(v) for v in self.planning.grid.cell_of(p)) for p in spots]
        for i in range(len(spots) - 1):
            self._guard(check)
            self._report("paths", i, len(spots) - 1, f"anchor {i + 1} -> {i + 2}")
            maps = sample_maps(mapper, self.mapper_scene, cells[i], cells[i + 1], s.samples,
                               torch.Generator().manual_seed(s.seed + i))
            out.append(plan_paths(self.planning, spots[i], spots[i + 1], list(maps), mapper.config.weight,
                                  request.constraints))
        self._report("paths", len(spots) - 1, len(spots) - 1)
        return out

    # --- stage 3 ---------------------------------------------------------------------------------

    def _motions(self, request: Request, anchors: list[PlacedAnchor], paths: list[PlannedPath],
                 check) -> list[list[Motion]]:
        from core.motion.complete import complete

        s, out = request.motion, []
        poses = walking_through([world_pose(a) for a in anchors], [p.points for p in paths],
                                lambda pose: self._depth(pose, request.body))
        # Each motion's clean-up is its own job, on the other cores while the network completes the next segment.
        with Pool(self) as pool:
            for i, path in enumerate(paths):
                self._guard(check)
                self._report("motion", i, len(paths), f"segment {i + 1} of {len(paths)}")
                motions = complete(self.motion_scene, poses[i], poses[i + 1], path.points, self.models.motion,
                                   samples=s.samples, seed=s.seed + i, refine=request.refine_paths,
                                   phenotype=request.body)
                out.append([pool.submit(_cleaned_up, m, poses[i], poses[i + 1], path.points) for m in motions]
                           if request.optimise_motion else motions)
            if request.optimise_motion:
                for i, jobs in enumerate(out):
                    self._guard(check)
                    self._report("motion", i, len(paths), f"cleaning up segment {i + 1} of {len(paths)}")
                    out[i] = [job.result() for job in jobs]
        self._report("motion", len(paths), len(paths))
        return out

    def _depth(self, pose, body: Phenotype) -> float:
        """m, how deep a posed anchor's scoring mesh is in the scene at its deepest (floor seen from above)."""
        with torch.no_grad():
            m = Motion(pose.trans[None], pose.rotations[None], FPS)
            v = anny_body().forward(m.pose(), body, topology="scoring").vertices
            return max(-float(self.motion_scene.support(v.float()).min()), 0.0)

    def _joined(self, request: Request, anchors: list[PlacedAnchor], segments: list[list[Motion]]) -> Motion:
        """The chosen segments as one motion; consecutive segments share their boundary frame."""
        if not segments:
            p = world_pose(anchors[0])
            n = int(HOLD_SECONDS * FPS)
            m = Motion(np.repeat(p.trans[None], n, 0), np.repeat(p.rotations[None], n, 0), FPS)
            m.actions = np.array([p.action] * n)
            m.meta = {"generator": "core.pipeline", "actions": list(request.actions), "segments": 0,
                      "body": request.body.as_meta()}
            return m
        parts = [alts[request.motion.chosen(i)] for i, alts in enumerate(segments)]
        # Settled into an anchor, a body rests a moment before it gets up again (or the clip ends) rather
        # than rising as it lands.
        frames = [np.arange(len(p)) if i == 0 else np.arange(1, len(p)) for i, p in enumerate(parts)]
        frames = [np.concatenate([f, np.full(int(REST_SECONDS * FPS) if a in RESTS else 0, len(p) - 1)])
                  for f, p, a in zip(frames, parts, request.actions[1:])]
        m = Motion(np.concatenate([p.trans[f] for p, f in zip(parts, frames)]),
                   np.concatenate([p.rotations[f] for p, f in zip(parts, frames)]), FPS)
        if all(p.actions is not None for p in parts):
            m.actions = np.concatenate([p.actions[f] for p, f in zip(parts, frames)])
        m.meta = {"generator": "core.pipeline", "actions": list(request.actions), "segments": len(parts),
                  "body": request.body.as_meta()}
        return m


def _anchor_set(pipe: Pipeline, request: Request, seed: int) -> list[PlacedAnchor]:
    """One alternative set of anchors for the request's actions (a core.parallel.Pool job)."""
    return place_anchors(pipe.placement, list(request.actions), pipe.models.pose, seed,
                         refiner=pipe.models.refiner if request.refine_anchors else None,
                         optimise=OptimiseConfig() if request.optimise_anchors else None, phenotype=request.body)


def _cleaned_up(pipe: Pipeline, motion: Motion, start, end, path: np.ndarray) -> Motion:
    """One motion post-optimised (a core.parallel.Pool job)."""
    from core.motion.postopt import postoptimise

    return postoptimise(motion, pipe.motion_scene.support, start, end, path=path)
