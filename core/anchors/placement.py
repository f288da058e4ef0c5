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

import warnings
from dataclasses import dataclass

import numpy as np
import torch

from core.body.anny_body import anny_body
from core.data.actions import ACTION_TABLE
from core.data.static_poses import StaticPose, canonical_pose
from core.scene import labels as L
from core.scene.grid import FloorGrid, HeightMap, HumanCylinder, height_map, walkable
from core.scene.queries import SceneQueries
from core.scene.scene import Scene
from core.scene.sdf_grid import SDFGrid

YAWS = 8
# m above the support plane within which a vertex is a contact vertex: a lying body touches with its
# whole back, which curves, so its band is wider.
CONTACT_BAND = {"lie": 0.05}
DEFAULT_BAND = 0.02
MAX_PENETRATION = 0.05  # m: deeper than this anywhere and the candidate is impossible
MIN_SUPPORT_SHARE = 0.8  # of the support vertices must be over an allowed class
SEAT_REACH = 0.2  # m in front of the pelvis that a seat must carry
NOMINAL_BED = 0.5  # m: the support height given to a sampled lying pose before the height search
UNDERSIDE = 0.12  # m: a lying body's vertices this close to the mattress form its underside
MAX_GAP = 0.15  # m: an underside vertex farther than this above the surface below it hangs off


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

    @classmethod
    def from_sample(cls, action: str, rotations: np.ndarray, pelvis_height: float) -> "PosedBody":
        """A PoseCVAE sample (canonical rotations, pelvis above its support) as a scoreable body.

        The model does not say which seat height a sitting sample was made for: its feet tell, hanging
        that far below the buttocks. Lying poses get a nominal mattress; the height search re-seats them.
        """
        flat = StaticPose(action, rotations, 0.0, pelvis_height=float(pelvis_height))
        with torch.no_grad():
            v = anny_body().forward(canonical_pose(flat), topology="scoring").vertices[0].numpy()
        support = {"sit": float(-v[:, 2].min()), "lie": NOMINAL_BED}.get(action, 0.0)
        return cls.of(StaticPose(action, rotations, support, pelvis_height=float(pelvis_height)))

    @classmethod
    def of(cls, pose: StaticPose) -> "PosedBody":
        with torch.no_grad():
            v = anny_body().forward(canonical_pose(pose), topology="scoring").vertices[0].numpy()
        h, band = pose.support_height, CONTACT_BAND.get(pose.action, DEFAULT_BAND)
        near = np.abs(v[:, 2] - h) < band
        if pose.action == "sit":  # buttocks and upper thighs carry a sitter; the knees may pass the seat's edge
            near &= v[:, 0] < SEAT_REACH
        support = np.flatnonzero(near)
        feet = np.flatnonzero(v[:, 2] < DEFAULT_BAND) if h > DEFAULT_BAND else np.zeros(0, int)
        under = np.flatnonzero(v[:, 2] < h + UNDERSIDE) if pose.action == "lie" else np.zeros(0, int)
        return cls(pose.action, v, support, feet, h, under, pose)


def nan_best(values: np.ndarray, axis: int = 0) -> np.ndarray:
    """Maximum along `axis` ignoring NaN (impossible) entries; NaN where all are impossible."""
    possible = np.isfinite(values).any(axis=axis)
    return np.where(possible, np.nan_to_num(values, nan=-np.inf).max(axis=axis), np.nan)


def _allowed(action: str) -> np.ndarray:
    names = ACTION_TABLE[action]["support"]
    return np.array([L.ID[n] for n in names])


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


def _lookup(ps: PlacementScene, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Height and class of the surface under world points (nearest cell), NaN / 0 off the grid."""
    ij = np.floor((xy[..., ::-1] - ps.grid.origin[::-1]) / ps.grid.cell).astype(int)
    inside = np.all((ij >= 0) & (ij < np.array(ps.grid.shape)), axis=-1)
    ij = np.clip(ij, 0, np.array(ps.grid.shape) - 1)
    h = np.where(inside, ps.heights.height[ij[..., 0], ij[..., 1]], np.nan)
    lab = np.where(inside, ps.heights.label[ij[..., 0], ij[..., 1]], 0)
    return h, lab


def candidate_cells(ps: PlacementScene, body: PosedBody, reach: float = 0.8) -> np.ndarray:
    """(K, 2) cells worth scoring: walkable ones for floor actions, those near allowed surfaces otherwise."""
    allowed = _allowed(body.action)
    if body.support_height <= DEFAULT_BAND:
        return np.argwhere(ps.walkable)
    near = np.isin(ps.heights.label, allowed)
    from scipy import ndimage

    grown = ndimage.binary_dilation(near, iterations=max(int(reach / ps.grid.cell), 1))
    return np.argwhere(grown)


def score_pose(ps: PlacementScene, body: PosedBody, weights: ScoringWeights = ScoringWeights(),
               max_vertices: int = 400, chunk: int = 4096) -> Placements:
    """Score one pose at every candidate cell and YAWS yaws."""
    rng = np.random.default_rng(0)  # a fixed vertex subset keeps scores reproducible
    others = np.setdiff1d(np.arange(len(body.vertices)), np.concatenate([body.support, body.feet]))
    others = np.sort(rng.choice(others, size=min(max_vertices, len(others)), replace=False))
    cells = candidate_cells(ps, body)
    yaws = 2 * np.pi * np.arange(YAWS) / YAWS
    score = np.full((*ps.grid.shape, YAWS), np.nan, np.float32)
    z_off = np.full((*ps.grid.shape, YAWS), np.nan, np.float32)
    allowed = _allowed(body.action)
    cand = np.array([(i, j, k) for i, j in cells for k in range(YAWS)]) if len(cells) else np.zeros((0, 3), int)
    for start in range(0, len(cand), chunk):
        c = cand[start:start + chunk]
        s, z = _score_chunk(ps, body, others, allowed, ps.grid.center_of(c[:, :2]), yaws[c[:, 2]], weights)
        score[c[:, 0], c[:, 1], c[:, 2]] = s
        z_off[c[:, 0], c[:, 1], c[:, 2]] = z
    return Placements(score, z_off, ps.grid)


def _place(vertices: np.ndarray, xy: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """(V,3) canonical vertices -> (N, V, 3) turned by yaw about z and moved to xy (no height yet)."""
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    x, y, z = vertices[:, 0], vertices[:, 1], vertices[:, 2]
    return np.stack([c * x - s * y + xy[:, :1], s * x + c * y + xy[:, 1:], np.broadcast_to(z, (len(xy), len(z)))], -1)


def _score_chunk(ps, body, others, allowed, xy, yaw, w):
    sup = _place(body.vertices[body.support], xy, yaw)  # (N, S, 3)
    h, lab = _lookup(ps, sup[..., :2])
    on_class = np.isin(lab, allowed)
    share = on_class.mean(axis=1)
    with warnings.catch_warnings():  # candidates with no allowed surface under them give all-NaN rows
        warnings.simplefilter("ignore", RuntimeWarning)
        support_h = np.nanmedian(np.where(on_class, h, np.nan), axis=1)  # the height search
        spread = np.nanstd(np.where(on_class, h, np.nan), axis=1)
    dz = np.nan_to_num(support_h - body.support_height, nan=0.0)
    pts = np.concatenate([sup, _place(body.vertices[others], xy, yaw)], axis=1)
    feet = _place(body.vertices[body.feet], xy, yaw) if len(body.feet) else None
    if feet is not None:
        pts = np.concatenate([pts, feet], axis=1)
    pts[..., 2] += dz[:, None]
    with torch.no_grad():
        d = ps.sdf(torch.from_numpy(pts.astype(np.float32))).numpy()
    n_sup = sup.shape[1]
    contact = np.abs(d[:, :n_sup]).mean(axis=1)
    pen = np.maximum(-d, 0.0)
    cost = w.contact * contact + w.penetration * pen.mean(axis=1) + w.off_class * (1 - share) + \
        w.height_spread * np.nan_to_num(spread, nan=1.0)
    valid = (share >= MIN_SUPPORT_SHARE) & (pen.max(axis=1) < MAX_PENETRATION) & np.isfinite(support_h)
    if feet is not None:
        fh, flab = _lookup(ps, feet[..., :2])
        valid &= (np.isin(flab, [L.FLOOR]).mean(axis=1) > 0.5)
        cost = cost + w.contact * np.abs(d[:, -feet.shape[1]:]).mean(axis=1)
    if len(body.underside):
        under = _place(body.vertices[body.underside], xy, yaw)
        uh, ulab = _lookup(ps, under[..., :2])
        gap = under[..., 2] + dz[:, None] - uh
        held = np.isin(ulab, allowed) & (gap < MAX_GAP)
        valid &= held.mean(axis=1) >= MIN_SUPPORT_SHARE
    return np.where(valid, np.exp(-cost), np.nan), np.where(valid, dz, np.nan)


def placed_vertices(body: PosedBody, xy: np.ndarray, yaw: float, z: float, topology: str = "display") -> np.ndarray:
    """(V, 3) world vertices of the body placed at a chosen cell, yaw and height offset."""
    with torch.no_grad():
        v = anny_body().forward(canonical_pose(body.pose), topology=topology).vertices[0].numpy()
    out = _place(v, np.asarray(xy, float)[None], np.array([yaw]))[0]
    out[:, 2] += z
    return out
