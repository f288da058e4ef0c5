"""POSA-style placement scoring of a pose in a scene: the validity heatmap of stage 1.

A pose (resting on its support at the origin, facing +x) is tried at every floor-grid cell and 8
yaws. Its support vertices (buttocks and thighs for sit, the back or side for lie, the soles
otherwise) are lowered onto the highest surface under them (the height search), then scored:
- affordance: the support vertices must lie over surfaces of a class the action allows and touch
  them (|SDF| small); a sitter's feet must also find the floor;
- penetration: no vertex may go inside the scene (SDF < 0), measured in a dense SDF volume.
The score of a candidate is exp(-cost); a cell's heatmap value is its best yaw, NaN where no yaw is
possible at all.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import torch

from core.anchors.local_scene import ScenePoints
from core.body.anny_body import anny_body
from core.body.model import Phenotype, Pose
from core.data.actions import ACTION_TABLE
from core.data.static_poses import StaticPose, canonical_pose, pelvis_above_support
from core.scene import labels as L
from core.scene.grid import FloorGrid, HeightMap, HumanCylinder, height_map, walkable
from core.scene.queries import SceneQueries
from core.scene.scene import Scene
from core.scene.sdf_grid import SDFGrid
from core.scene.support import Support

YAWS = 8
# m above the support plane within which a vertex is a contact vertex: a lying body touches with its
# whole back, which curves, so its band is wider.
CONTACT_BAND = {"lie": 0.05}
DEFAULT_BAND = 0.02
MAX_PENETRATION = 0.05  # m: deeper than this anywhere and the candidate is impossible
# Walls are thin (0.1 m), so a limb passing right through one is never deeper than half of that: in
# a wall's cells a centimetre is the limit, and no vertex may be over a cell with no surface at all
# (outside the room).
WALL_PENETRATION = 0.01
MIN_SUPPORT_SHARE = 0.8  # of the support vertices must be over an allowed class
MIN_UNDERSIDE_SHARE = 0.95  # of a lying body's underside: a sofa or bed must carry all of it but an edge ...
MIN_OVER_SHARE = 0.9  # ... and its whole outline, raised legs included, must be over it: nothing lies half off
SEAT_REACH = 0.2  # m in front of the pelvis that a seat must carry
FLOOR_ACTIONS = ("stand", "walk", "squat")  # resting on the floor: their lowest vertex is on it
NOMINAL_BED = 0.5  # m: the support height given to a sampled lying pose before the height search
UNDERSIDE = 0.12  # m: a lying body's vertices this close to the mattress form its underside
MAX_GAP = 0.15  # m: an underside vertex farther than this above the surface below it hangs off
# A chosen anchor's deepest vertex (the whole scoring mesh, not the scored subset) is lifted to at most
# this far inside what carries it: a seat cushion gives a little, and issue 7 allows 3 cm of sinking.
SINK_LIMIT = 0.025
MAX_SETTLE_LIFT = 0.06  # m: a body needing more than this to come out is left for validity to judge


@dataclass(frozen=True)
class ScoringWeights:
    contact: float = 20.0  # per metre of mean |SDF| at contact vertices
    penetration: float = 60.0  # per metre of mean penetration depth
    off_class: float = 4.0  # per unit share of support vertices over a wrong class
    height_spread: float = 10.0  # per metre of unevenness under the support vertices


@dataclass(frozen=True)
class PlacementScene:
    """Everything scoring needs from a scene, built once and shared by all poses."""

    scene: Scene
    grid: FloorGrid
    heights: HeightMap
    walkable: np.ndarray
    sdf: SDFGrid

    @classmethod
    def build(cls, scene: Scene, cell: float = 0.1, voxel: float = 0.04) -> "PlacementScene":
        q = SceneQueries(scene)
        grid = FloorGrid.for_scene(scene, cell)
        return cls(scene, grid, height_map(q, grid), walkable(q, grid, HumanCylinder()), SDFGrid.build(q, voxel))

    @cached_property
    def support(self) -> Support:
        """The SDF with the floor seen from above, for what moves a placed body (optimisation, limb
        bend-out): under a thin floor slab the SDF alone reads "outside"."""
        return Support.of_scene(self.scene, self.sdf)

    @cached_property
    def points(self) -> ScenePoints:
        """Surface samples for the PlaceRefiner's view of the local scene."""
        return ScenePoints.sample(self.scene)

    @cached_property
    def surface(self) -> tuple[torch.Tensor, torch.Tensor]:
        """The height map as flat tensors (height, class) for lookups."""
        return (torch.from_numpy(self.heights.height.astype(np.float32)).reshape(-1),
                torch.from_numpy(self.heights.label.astype(np.int64)).reshape(-1))


@dataclass(frozen=True)
class PosedBody:
    """A pose's scoring-mesh vertices resting on its support at the origin, with its contact sets."""

    action: str
    vertices: np.ndarray  # (V, 3)
    support: np.ndarray  # indices of vertices resting on the support surface
    feet: np.ndarray  # indices of vertices on the floor (a sitter's feet), possibly empty
    support_height: float
    underside: np.ndarray  # a lying body's lower half: all of it must be over the bed, none hanging off
    pose: StaticPose  # what was scored, to pose the display mesh the same way
    phenotype: Phenotype = Phenotype()  # the body shape posed

    @cached_property
    def spread(self) -> np.ndarray:
        """The other vertices in farthest-point order: any prefix covers the whole body evenly, so a
        penetrating limb is found with far fewer vertices than a random subset would need."""
        return _farthest_order(self.vertices, np.setdiff1d(np.arange(len(self.vertices)),
                                                           np.concatenate([self.support, self.feet])),
                               ScoringDetail.exact_vertices)

    def sdf_sets(self, vertices: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(support, others, feet) vertices whose SDF is looked up: `vertices` others and, below the
        exact detail, a third as many contact vertices, all spread evenly over their sets."""
        others = np.sort(self.spread[:vertices])
        if vertices >= ScoringDetail.exact_vertices:
            return self.support, others, self.feet
        n = max(vertices // 3, 16)
        return (np.sort(_farthest_order(self.vertices, self.support, n)), others,
                np.sort(_farthest_order(self.vertices, self.feet, n)) if len(self.feet) else self.feet)

    @classmethod
    def from_samples(cls, action: str, rotations: np.ndarray, pelvis_heights: np.ndarray,
                     phenotype: Phenotype = Phenotype()) -> list["PosedBody"]:
        """PoseCVAE samples (B, 22, 3, 3) canonical rotations and (B,) pelvis heights above the support
        as scoreable bodies of `phenotype`, posed in one batch.

        The model learnt the default body, whose pelvis heights it samples; another body's are measured
        on its own mesh as the training poses' were (core.data.static_poses.settle), and so are those of
        a body on the floor, whose lowest vertex must rest on it (a sampled height a few centimetres
        short put a walking pose's trailing toes 4 cm under the floor). The model does not
        say which seat height a sitting sample was made for: its feet tell, hanging that far below the
        buttocks. Lying poses get a nominal mattress; the height search re-seats them.
        """
        rot = torch.as_tensor(np.asarray(rotations), dtype=torch.float32)
        heights = np.asarray(pelvis_heights, np.float32)
        measured = phenotype != Phenotype() or action in FLOOR_ACTIONS
        trans = torch.zeros(len(rot), 3)
        trans[:, 2] = 0.0 if measured else torch.from_numpy(heights)
        with torch.no_grad():
            verts = anny_body().forward(Pose(trans, rot), phenotype, topology="scoring").vertices.numpy()
        if measured:
            heights = np.array([pelvis_above_support(action, v) for v in verts], np.float32)
            verts[..., 2] += heights[:, None]
        out = []
        for r, h, v in zip(np.asarray(rotations, np.float64), heights, verts):
            support = {"sit": float(-v[:, 2].min()), "lie": NOMINAL_BED}.get(action, 0.0)
            pose = StaticPose(action, r, support, pelvis_height=float(h))
            out.append(cls._resting(pose, v + np.array([0.0, 0.0, support], np.float32), phenotype))
        return out

    @classmethod
    def from_sample(cls, action: str, rotations: np.ndarray, pelvis_height: float,
                    phenotype: Phenotype = Phenotype()) -> "PosedBody":
        return cls.from_samples(action, np.asarray(rotations)[None], np.array([pelvis_height]), phenotype)[0]

    @classmethod
    def of(cls, pose: StaticPose, phenotype: Phenotype = Phenotype()) -> "PosedBody":
        with torch.no_grad():
            v = anny_body().forward(canonical_pose(pose), phenotype, topology="scoring").vertices[0].numpy()
        return cls._resting(pose, v, phenotype)

    @classmethod
    def _resting(cls, pose: StaticPose, v: np.ndarray, phenotype: Phenotype = Phenotype()) -> "PosedBody":
        """The contact sets of canonical vertices v of `pose`, resting on its support."""
        h, band = pose.support_height, CONTACT_BAND.get(pose.action, DEFAULT_BAND)
        near = np.abs(v[:, 2] - h) < band
        if pose.action == "sit":  # buttocks and upper thighs carry a sitter; the knees may pass the seat's edge
            near &= v[:, 0] < SEAT_REACH
        support = np.flatnonzero(near)
        feet = np.flatnonzero(v[:, 2] < DEFAULT_BAND) if h > DEFAULT_BAND else np.zeros(0, int)
        under = np.flatnonzero(v[:, 2] < h + UNDERSIDE) if pose.action == "lie" else np.zeros(0, int)
        return cls(pose.action, v, support, feet, h, under, pose, phenotype)


def nan_best(values: np.ndarray, axis: int = 0) -> np.ndarray:
    """Maximum along `axis` ignoring NaN (impossible) entries; NaN where all are impossible."""
    possible = np.isfinite(values).any(axis=axis)
    return np.where(possible, np.nan_to_num(values, nan=-np.inf).max(axis=axis), np.nan)


def _allowed(action: str) -> torch.Tensor:
    return torch.tensor([L.ID[n] for n in ACTION_TABLE[action]["support"]])


@dataclass(frozen=True)
class Placements:
    """Scores of one pose over the grid: `score` (rows, cols, yaws) NaN where impossible."""

    score: np.ndarray
    z: np.ndarray  # (rows, cols, yaws) vertical offset that rests the body on its support
    grid: FloorGrid

    @property
    def heatmap(self) -> np.ndarray:
        """(rows, cols) best score over yaws, NaN where no yaw is possible."""
        return nan_best(self.score, axis=-1)

    def best_yaw(self) -> np.ndarray:
        return np.argmax(np.nan_to_num(self.score, nan=-1.0), axis=-1)


@dataclass(frozen=True)
class ScoringDetail:
    """How many vertices test penetration: a coarse pass over every candidate draws the heatmap, an
    exact pass re-scores the best candidates, which are the only ones an anchor is sampled from."""

    coarse_vertices: int = 96
    exact_vertices: int = 400
    exact_top: int = 256  # >= SamplingConfig.top_k, so every candidate that can be sampled is exact


def _farthest_order(points: np.ndarray, pool: np.ndarray, n: int) -> np.ndarray:
    """The first `n` indices of `pool` in farthest-point order (deterministic)."""
    if not len(pool):
        return pool
    p = points[pool]
    picked = [int(np.argmax(np.linalg.norm(p - p.mean(0), axis=1)))]
    dist = np.linalg.norm(p - p[picked[0]], axis=1)
    for _ in range(min(n, len(pool)) - 1):
        picked.append(int(np.argmax(dist)))
        dist = np.minimum(dist, np.linalg.norm(p - p[picked[-1]], axis=1))
    return pool[picked]


def _lookup(ps: PlacementScene, xy: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Height and class of the surface under world points (nearest cell), NaN / 0 off the grid."""
    (ox, oy), inv, (rows, cols) = ps.grid.origin, 1.0 / ps.grid.cell, ps.grid.shape
    j = ((xy[..., 0] - float(ox)) * inv).floor_().long()
    i = ((xy[..., 1] - float(oy)) * inv).floor_().long()
    inside = (i >= 0) & (i < rows) & (j >= 0) & (j < cols)
    flat = i.clamp_(0, rows - 1) * cols + j.clamp_(0, cols - 1)
    height, label = ps.surface
    return torch.where(inside, height[flat], torch.nan), torch.where(inside, label[flat], 0)


def _world(v: torch.Tensor, xy: torch.Tensor, yaw: torch.Tensor, dz: torch.Tensor | None = None) -> torch.Tensor:
    """(V, 3) canonical vertices -> (N, V, 3) turned by yaw about z, moved to xy and raised by dz."""
    c, s = torch.cos(yaw)[:, None], torch.sin(yaw)[:, None]
    z = v[:, 2].expand(len(xy), -1)
    return torch.stack((c * v[:, 0] - s * v[:, 1] + xy[:, :1], s * v[:, 0] + c * v[:, 1] + xy[:, 1:],
                        z if dz is None else z + dz[:, None]), -1)


def candidate_cells(ps: PlacementScene, body: PosedBody, reach: float = 0.8) -> np.ndarray:
    """(K, 2) cells worth scoring: walkable ones for floor actions, those near allowed surfaces otherwise."""
    if body.support_height <= DEFAULT_BAND:
        return np.argwhere(ps.walkable)
    from scipy import ndimage

    near = np.isin(ps.heights.label, _allowed(body.action).numpy())
    return np.argwhere(ndimage.binary_dilation(near, iterations=max(int(reach / ps.grid.cell), 1)))


@dataclass(frozen=True)
class _Anywhere:
    """Candidate placements at any positions (N, 2) and yaws (N,)."""

    ps: PlacementScene
    v: torch.Tensor  # (V, 3) canonical vertices
    xy: torch.Tensor
    yaw: torch.Tensor

    def __len__(self) -> int:
        return len(self.xy)

    def world(self, idx: np.ndarray, dz: torch.Tensor | None = None) -> torch.Tensor:
        return _world(self.v[idx], self.xy, self.yaw, dz)

    def surface(self, idx: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
        return _lookup(self.ps, self.world(idx)[..., :2])

    def take(self, keep: torch.Tensor) -> "_Anywhere":
        return _Anywhere(self.ps, self.v, self.xy[keep], self.yaw[keep])


@dataclass(frozen=True)
class _OnGrid:
    """Candidates at cell centres and the YAWS grid yaws. A vertex's offset from its cell centre is the
    same for every cell, so the cell it lands on is the candidate's cell plus an integer shift computed
    once per yaw; on a height map padded by the largest shift (NaN, no class) that is one flat index
    addition, and the support tests become integer lookups."""

    ps: PlacementScene
    rotated: torch.Tensor  # (YAWS, V, 3) canonical vertices turned by each grid yaw
    shift: torch.Tensor  # (YAWS, V) long flat-index shift from a candidate's padded cell to each vertex's
    padded: tuple[torch.Tensor, torch.Tensor]  # flat padded height and class maps
    base: torch.Tensor  # (N,) long flat padded index of each candidate's cell
    k: torch.Tensor  # (N,) long yaw indices
    xy: torch.Tensor  # (N, 2) cell centres

    @classmethod
    def build(cls, ps: PlacementScene, v: torch.Tensor, cand: np.ndarray) -> "_OnGrid":
        yaws = torch.arange(YAWS) * (2 * np.pi / YAWS)
        rotated = _world(v, torch.zeros(YAWS, 2), yaws)
        di = torch.floor(0.5 + rotated[..., 1] / ps.grid.cell).long()  # rows follow y, columns x
        dj = torch.floor(0.5 + rotated[..., 0] / ps.grid.cell).long()
        pad = int(max(di.abs().max(), dj.abs().max())) + 1
        cols = ps.grid.shape[1] + 2 * pad
        height = np.pad(ps.heights.height.astype(np.float32), pad, constant_values=np.nan)
        label = np.pad(ps.heights.label.astype(np.int64), pad, constant_values=0)
        padded = (torch.from_numpy(height).reshape(-1), torch.from_numpy(label).reshape(-1))
        base = torch.from_numpy((cand[:, 0] + pad) * cols + cand[:, 1] + pad).long()
        return cls(ps, rotated, di * cols + dj, padded, base, torch.from_numpy(cand[:, 2]).long(),
                   torch.from_numpy(ps.grid.center_of(cand[:, :2]).astype(np.float32)))

    def __len__(self) -> int:
        return len(self.k)

    def world(self, idx: np.ndarray, dz: torch.Tensor | None = None) -> torch.Tensor:
        offset = torch.cat([self.xy, torch.zeros(len(self), 1) if dz is None else dz[:, None]], -1)
        return self.rotated[:, idx][self.k] + offset[:, None]

    def surface(self, idx: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
        flat = self.shift[:, idx][self.k] + self.base[:, None]
        return self.padded[0][flat], self.padded[1][flat]

    def take(self, keep: torch.Tensor) -> "_OnGrid":
        return _OnGrid(self.ps, self.rotated, self.shift, self.padded, self.base[keep], self.k[keep], self.xy[keep])


def score_pose(ps: PlacementScene, body: PosedBody, weights: ScoringWeights = ScoringWeights(),
               detail: ScoringDetail = ScoringDetail()) -> Placements:
    """Score one pose at every candidate cell and YAWS yaws (coarse), the best `exact_top` exactly."""
    cells = candidate_cells(ps, body) if len(body.support) else np.zeros((0, 2), int)  # nothing to rest on
    cand = np.concatenate([np.repeat(cells, YAWS, axis=0), np.tile(np.arange(YAWS), len(cells))[:, None]], axis=1)
    grid = _OnGrid.build(ps, torch.from_numpy(body.vertices.astype(np.float32)), cand)
    s, z = _score_all(body, grid, weights, detail.coarse_vertices)
    top = np.argsort(-np.nan_to_num(s, nan=-1.0), kind="stable")[:detail.exact_top]
    top = top[np.isfinite(s[top])]
    s[top], z[top] = _score_all(body, grid.take(torch.from_numpy(top)), weights, detail.exact_vertices)
    score = np.full((*ps.grid.shape, YAWS), np.nan, np.float32)
    z_off = np.full((*ps.grid.shape, YAWS), np.nan, np.float32)
    score[cand[:, 0], cand[:, 1], cand[:, 2]] = s
    z_off[cand[:, 0], cand[:, 1], cand[:, 2]] = z
    return Placements(score, z_off, ps.grid)


def score_at(ps: PlacementScene, body: PosedBody, xy: torch.Tensor, yaw: torch.Tensor,
             weights: ScoringWeights = ScoringWeights(), vertices: int = ScoringDetail.exact_vertices
             ) -> tuple[np.ndarray, np.ndarray]:
    """Score and resting height offset of the body at any (N, 2) positions and (N,) yaws (NaN: impossible)."""
    v = torch.from_numpy(body.vertices.astype(np.float32))
    return _score_all(body, _Anywhere(ps, v, xy.float(), yaw.float()), weights, vertices)


def _score_all(body: PosedBody, cand, weights: ScoringWeights, vertices: int, chunk: int = 8192):
    """Scores and resting offsets of all candidates, in chunks that bound the memory."""
    sets = body.sdf_sets(vertices)
    score, dz = np.full(len(cand), np.nan, np.float32), np.full(len(cand), np.nan, np.float32)
    with torch.no_grad():
        for a in range(0, len(cand), chunk):
            sl = torch.arange(a, min(a + chunk, len(cand)))
            s, z = _score(body, cand.take(sl), sets, weights)
            score[a:a + len(sl)], dz[a:a + len(sl)] = s.numpy(), z.numpy()
    return score, dz


def _support(body: PosedBody, cand):
    """Height search and support tests, on height-map lookups only: (valid, dz, unevenness, share
    over an allowed class). Only candidates that pass pay for the SDF lookups."""
    allowed = _allowed(body.action)
    h, lab = cand.surface(body.support)
    on = torch.isin(lab, allowed)
    share = on.float().mean(1)
    held = torch.where(on, h, torch.nan)
    support_h = torch.nanmedian(held, dim=1).values  # the height search: rest on the surface under the support
    n = on.sum(1).clamp(min=1)
    mean = torch.nan_to_num(held).sum(1) / n
    spread = torch.sqrt((torch.nan_to_num(held - mean[:, None]) ** 2).sum(1) / n)
    valid = (share >= MIN_SUPPORT_SHARE) & torch.isfinite(support_h)
    dz = torch.nan_to_num(support_h - body.support_height, nan=0.0)
    if len(body.feet):  # a sitter's feet must find the floor
        valid &= (cand.surface(body.feet)[1] == L.FLOOR).float().mean(1) > 0.5
    if len(body.underside):  # a lying body's whole underside must be on the bed, none hanging off
        uh, ulab = cand.surface(body.underside)
        gap = torch.from_numpy(body.vertices[body.underside, 2].astype(np.float32)) + dz[:, None] - uh
        valid &= (torch.isin(ulab, allowed) & (gap < MAX_GAP)).float().mean(1) >= MIN_UNDERSIDE_SHARE
        _, over = cand.surface(body.spread[:ScoringDetail.coarse_vertices])
        valid &= torch.isin(over, allowed).float().mean(1) >= MIN_OVER_SHARE
    return valid, dz, spread, share


def _score(body: PosedBody, cand, sets, w: ScoringWeights):
    valid, dz, spread, share = _support(body, cand)
    score, rest = torch.full((len(cand),), torch.nan), torch.full((len(cand),), torch.nan)
    keep = torch.nonzero(valid).squeeze(1)
    if not len(keep):
        return score, rest
    support, others, feet = sets
    dz, placed, idx = dz[keep], cand.take(keep), np.concatenate([support, others, feet])
    d = cand.ps.sdf(placed.world(idx, dz))
    _, label = placed.surface(idx)
    n_sup = len(support)
    pen = torch.relu(-d)
    cost = w.contact * d[:, :n_sup].abs().mean(1) + w.penetration * pen.mean(1) + \
        w.off_class * (1 - share[keep]) + w.height_spread * spread[keep]
    if len(feet):
        cost = cost + w.contact * d[:, -len(feet):].abs().mean(1)
    ok = (pen.max(1).values < MAX_PENETRATION) & ((pen * (label == L.WALL)).max(1).values < WALL_PENETRATION) & \
        (label != L.VOID).all(1)
    score[keep] = torch.where(ok, torch.exp(-cost), torch.nan)
    rest[keep] = torch.where(ok, dz, torch.nan)
    return score, rest


def scoring_vertices_at(body: PosedBody, xy, yaw: float, z: float) -> torch.Tensor:
    """(V, 3) the body's scoring mesh (as held in `body.vertices`) where a placement (xy, yaw, resting
    offset z) puts it."""
    v = torch.from_numpy(np.asarray(body.vertices, np.float32))
    xy_t, yaw_t = torch.tensor(np.asarray(xy, np.float32)[None]), torch.tensor([yaw], dtype=torch.float32)
    return _world(v, xy_t, yaw_t, torch.tensor([z], dtype=torch.float32))[0]


def settle_height(ps: PlacementScene, body: PosedBody, xy, yaw: float, z: float) -> float:
    """The resting offset `z`, raised until no vertex of the body's whole scoring mesh is deeper than
    SINK_LIMIT in the scene (the scoring passes test a subset of the vertices; between them a thigh can
    sink a few centimetres more into a cushion). At most MAX_SETTLE_LIFT higher, and not at all where
    rising brings nothing out (a foot inside the furniture beside it, not under it: lifting would only
    make the body float)."""
    world = scoring_vertices_at(body, xy, yaw, z)
    with torch.no_grad():

        def deepest(lift: float) -> float:
            return float(ps.sdf(world + torch.tensor([0.0, 0.0, lift])).min())

        lift, depth = 0.0, deepest(0.0)
        for _ in range(3):  # a sloped surface gives back less than the lift: repeat
            if depth >= -SINK_LIMIT or lift >= MAX_SETTLE_LIFT:
                break
            higher = min(lift + (-SINK_LIMIT - depth), MAX_SETTLE_LIFT)
            deeper = deepest(higher)
            if deeper < depth + 0.25 * (higher - lift):  # a quarter of the lift at least must come back
                break
            lift, depth = higher, deeper
    return float(z + lift)


def placed_vertices(body: PosedBody, xy: np.ndarray, yaw: float, z: float, topology: str = "display") -> np.ndarray:
    """(V, 3) world vertices of the body placed at a chosen cell, yaw and height offset."""
    with torch.no_grad():
        v = anny_body().forward(canonical_pose(body.pose), body.phenotype, topology=topology).vertices[0].float()
        xy_t = torch.tensor(np.asarray(xy, np.float32)[None])
        f32 = torch.float32
        return _world(v, xy_t, torch.tensor([yaw], dtype=f32), torch.tensor([z], dtype=f32))[0].numpy()
