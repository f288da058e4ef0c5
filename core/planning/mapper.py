"""Stage 2's Neural Mapper (paper §3.3, Fig. 4b): a CVAE that turns one latent per path into a
feasibility map m(p, q) in [0, 1] for every walkable cell p and each of its 8 neighbours q, which
A* then follows through the edge cost step + w (1 - m).

Context of a cell (`MapperScene.context`, all on the shared floor grid):
* the local scene: the walkable-edge clearance (`core.data.paths.distance_field`, capped at 1 m)
  on a fine 7x7 patch (0.1 m steps) and a coarse 5x5 patch (0.4 m steps) around the cell;
* the start/goal pair, because one cell alone cannot tell where a walk is going: geodesic progress
  towards the goal and away from the start for each of the 8 moves, the cell's geodesic detour
  share (g_s + g_t - D) / D, its share of the way, the goal's direction, and its place (a, o) in the
  frame of the pair's *spine* (the shortest grid path, smoothed): arc fraction a of the nearest
  spine point and signed offset o from it (left positive).

Decoder, per cell: context -> MLP feature, plus a projection of the latent z (drawn once per path,
shared by every cell), plus a projection of where the cell lies relative to the route z stands for,
-> MLP -> 8 logits in `NEIGHBOURS` order. That route is decoded from z by a small MLP as offsets
(a_k, o_k) from the spine at 16 knots (a "route profile"): a per-cell decoder given only z would
have to rediscover the route's whole geometry in every cell, and so learns a blur; given its signed
distance to the decoded route and how each move runs along / across it, it only has to learn the
local question (how feasible is this move here, next to that furniture). The context part does not
depend on z, so maps for K latents cost one context pass over the walkable cells and one batched
pass over K x cells.

Encoder (training only): a human-like route's own profile -> q(z | route). Loss: soft map targets
(`route_targets`: a move is as feasible as its destination lies close to the route, times how well
it follows the route's heading) as BCE, plus the route profile's L2 reconstruction, plus a KL to
N(0, I) warmed up over the first part of training. At test time z ~ N(0, I). After training, the
latent direction that best predicts which side of the spine a route keeps is stored (`side_axis`),
so `sample_latents(..., side=+1 / -1)` restricts z to one half-space: paths of that character.

Trained by `train_mapper` on the human-like path dataset (`core.data.datasets.path_dataset`, train
rooms only); `scenemotion train mapper` rebuilds `assets/models/neural_mapper.pt`.
"""

from __future__ import annotations

import hashlib
import io
import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from scipy import ndimage
from scipy.spatial import cKDTree
from torch import nn

from core.data.paths import GridGraph, at_fractions, distance_field, polyline_length, resample
from core.models.train import (
    MODELS,
    publish,
    TrainConfig,
    TrainResult,
    TrainState,
    load_checkpoint,
    train,
)
from core.planning.astar import NEIGHBOURS
from core.scene.grid import FloorGrid

CHECKPOINT_NAME = "neural_mapper.pt"
DEFAULT_CHECKPOINT = MODELS / CHECKPOINT_NAME
REBUILD = "scenemotion train mapper"

STEPS = np.asarray(NEIGHBOURS, np.int64)  # (8, 2) (di, dj)
STEP_LEN = np.hypot(STEPS[:, 0], STEPS[:, 1])
MOVES_XY = (STEPS[:, ::-1] / STEP_LEN[:, None]).astype(np.float32)  # (8, 2) unit (dx, dy) of each move
CLEAR_CAP = 1.0  # metres: clearance beyond this tells a walker nothing more
FINE = [(di, dj) for di in range(-3, 4) for dj in range(-3, 4)]
COARSE = [(4 * di, 4 * dj) for di in range(-2, 3) for dj in range(-2, 3)]
PAD = 8  # cells: the widest patch offset
EXCESS_CAP = 1.5  # detour share beyond which a cell is simply "far off any natural route"
REGION = 0.8  # cells with a larger detour share are never on a natural route (the data's max_ratio is 1.6):
# training samples cells only below it, and maps give m = 0 above it without evaluating the network
OFFSET_SCALE = 1.0  # metres: offsets from the spine are given in this unit...
OFFSET_CAP = 3.0  # ...clipped here
SPINE_POINTS = 64  # the spine, resampled uniformly by arc length
CONTEXT_DIM = len(FINE) + len(COARSE) + 2 * len(STEPS) + 7
ROUTE_FRACTIONS = np.linspace(0.0, 1.0, 18)[1:-1]
PROFILE_DIM = 2 * len(ROUTE_FRACTIONS)
# Decoded routes are sums of a few sine modes over the route's length (zero at both ends), so no
# sample can zigzag: the arc fraction a(f) = f + sum_j alpha_j sin(j pi f), the offset likewise.
MODES = 4
SINES = torch.from_numpy(np.sin(np.pi * np.arange(1, MODES + 1)[:, None] * ROUTE_FRACTIONS[None]).astype(np.float32))
ROUTE_DIM = PROFILE_DIM + 2
RELATION_DIM = 2 + 2 * len(STEPS)


# ------------------------------------------------------------------------------------------------
# Context


def _pair_scalars(shortest: float) -> np.ndarray:
    return np.array([min(shortest / 5.0, 3.0)], np.float32)


def spine_frame(spine: np.ndarray, normals: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """(..., 2) world points -> (..., 2) (a, o): arc fraction of the nearest spine point and the
    signed offset from it along the spine's left normal, in OFFSET_SCALE units, clipped."""
    xy = np.asarray(xy, np.float64)
    _, idx = cKDTree(spine).query(xy.reshape(-1, 2))
    off = np.einsum("nd,nd->n", xy.reshape(-1, 2) - spine[idx], normals[idx]) / OFFSET_SCALE
    out = np.stack([idx / (len(spine) - 1), np.clip(off, -OFFSET_CAP, OFFSET_CAP)], axis=-1)
    return out.reshape(*xy.shape[:-1], 2)


@dataclass(frozen=True)
class PairContext:
    features: np.ndarray  # (R, C, CONTEXT_DIM) float32
    excess: np.ndarray  # (R, C) geodesic detour share through each cell; EXCESS_CAP where unreachable
    shortest: float  # metres: geodesic start -> goal
    spine: np.ndarray  # (SPINE_POINTS, 2) world points of the smoothed shortest grid path
    normals: np.ndarray  # (SPINE_POINTS, 2) its unit left normals
    start_xy: np.ndarray
    goal_xy: np.ndarray
    grid: FloorGrid


@dataclass
class MapperScene:
    """What every start/goal pair of one walkable grid shares: the graph and the clearance patches."""

    grid: FloorGrid
    walkable: np.ndarray
    graph: GridGraph
    patches: np.ndarray  # (R, C, len(FINE) + len(COARSE)) float32

    @classmethod
    def build(cls, walkable: np.ndarray, grid: FloorGrid) -> "MapperScene":
        mask = np.asarray(walkable, bool)
        if mask.shape != tuple(grid.shape):
            raise ValueError(f"walkable mask {mask.shape} does not match the grid {tuple(grid.shape)}")
        clear = np.pad(np.minimum(distance_field(mask, grid), CLEAR_CAP) / CLEAR_CAP, PAD)
        rows, cols = mask.shape
        patches = np.stack([clear[PAD + di:PAD + di + rows, PAD + dj:PAD + dj + cols] for di, dj in FINE + COARSE],
                           axis=-1).astype(np.float32)
        return cls(grid, mask, GridGraph(mask), patches)

    def context(self, start_ij, goal_ij) -> PairContext:
        """Per-cell context for walks from `start_ij` to `goal_ij` (walkable, connected cells)."""
        g = self.graph
        s, t = g.node_of(start_ij), g.node_of(goal_ij)
        dist, pred = g.search([s, t])
        cell = self.grid.cell
        field = np.full((2, *self.walkable.shape), np.inf)
        field[:, self.walkable] = dist * cell
        shortest = float(field[0][tuple(goal_ij)])
        if not np.isfinite(shortest):
            raise ValueError(f"cell {tuple(goal_ij)} cannot be reached from {tuple(start_ij)} on walkable floor")
        rows, cols = self.walkable.shape
        padded = np.pad(field, ((0, 0), (1, 1), (1, 1)), constant_values=np.inf)
        moves = []
        for which, sign in ((1, -1.0), (0, 1.0)):  # towards the goal, away from the start
            here = field[which]
            for (di, dj), step in zip(STEPS, STEP_LEN):
                there = padded[which, 1 + di:1 + di + rows, 1 + dj:1 + dj + cols]
                with np.errstate(invalid="ignore"):
                    gain = sign * (here - there) / (step * cell)
                moves.append(np.where(np.isfinite(gain), np.clip(gain, -1.0, 1.0), -1.0))
        total = field[0] + field[1]
        with np.errstate(invalid="ignore"):
            excess = np.where(np.isfinite(total), np.clip((total - shortest) / max(shortest, 0.5), 0, EXCESS_CAP),
                              EXCESS_CAP)
            share = np.where(np.isfinite(total) & (total > 0), field[0] / np.maximum(total, 1e-9), 0.5)
        start_xy, goal_xy = self.grid.center_of(np.asarray(start_ij)), self.grid.center_of(np.asarray(goal_ij))
        spine, normals = self._spine(g.cells[GridGraph.trace(pred[0], s, t)])
        xy = self.grid.centers()
        to_goal = goal_xy - xy
        to_goal /= np.maximum(np.linalg.norm(to_goal, axis=-1, keepdims=True), 1e-9)
        scalars = np.broadcast_to(_pair_scalars(shortest), (rows, cols, 1))
        feats = np.concatenate([self.patches, np.stack(moves, -1), excess[..., None] / EXCESS_CAP, share[..., None],
                                spine_frame(spine, normals, xy), to_goal, scalars], axis=-1)
        return PairContext(feats.astype(np.float32), excess, shortest, spine, normals, start_xy, goal_xy, self.grid)

    def _spine(self, cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The shortest grid path as SPINE_POINTS points, its 45-degree kinks smoothed out (ends
        kept), and its unit left normals."""
        pts = resample(self.grid.center_of(cells), 0.05) if len(cells) > 1 else self.grid.center_of(cells)
        if len(pts) < 2:  # start next to goal: any short straight spine
            pts = np.array([pts[0], pts[0] + [self.grid.cell, 0.0]])
        smooth = ndimage.gaussian_filter1d(pts, 3.0, axis=0, mode="nearest")
        smooth[0], smooth[-1] = pts[0], pts[-1]
        spine = at_fractions(smooth, np.linspace(0.0, 1.0, SPINE_POINTS))
        tangent = np.gradient(spine, axis=0)
        tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-12)
        return spine, np.column_stack([-tangent[:, 1], tangent[:, 0]])


def route_profile(points: np.ndarray, ctx: PairContext) -> np.ndarray:
    """(PROFILE_DIM,) float32: a route's (a, o) in the spine frame at ROUTE_FRACTIONS of its length."""
    return spine_frame(ctx.spine, ctx.normals, at_fractions(points, ROUTE_FRACTIONS)).ravel().astype(np.float32)


def route_descriptor(points: np.ndarray, ctx: PairContext) -> np.ndarray:
    """(ROUTE_DIM,) float32, what the encoder reads: the route's profile, the walk's size and the
    route's extra length over the shortest."""
    extra = min(polyline_length(points) / max(ctx.shortest, 1e-6) - 1.0, 1.0)
    return np.concatenate([route_profile(points, ctx), _pair_scalars(ctx.shortest), [extra]]).astype(np.float32)


def route_targets(points: np.ndarray, cells: np.ndarray, ms: MapperScene,
                  sigma: float) -> tuple[np.ndarray, np.ndarray]:
    """(n, 8) soft targets and (n, 8) mask of real moves for the cells `cells` of one route: a move
    p -> q is as feasible as q's centre is close to the route (Gaussian, `sigma` metres) times how
    well the move follows the route's heading there ((1 + cos) / 2: along it 1, across it 1/2,
    back 0). The mask drops moves off the walkable floor or cutting a blocked corner."""
    dense = resample(points, 0.025)
    tangent = np.gradient(dense, axis=0)
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-12)
    dest = cells[:, None, :] + STEPS[None]  # (n, 8, 2)
    rows, cols = ms.walkable.shape
    inside = (dest[..., 0] >= 0) & (dest[..., 0] < rows) & (dest[..., 1] >= 0) & (dest[..., 1] < cols)
    d = np.clip(dest, 0, [rows - 1, cols - 1])
    ok = inside & ms.walkable[d[..., 0], d[..., 1]]
    for k, (di, dj) in enumerate(STEPS):
        if di and dj:  # a diagonal needs both side cells, as the path graph has it
            a = np.clip(cells + [di, 0], 0, [rows - 1, cols - 1])
            b = np.clip(cells + [0, dj], 0, [rows - 1, cols - 1])
            ok[:, k] &= ms.walkable[a[:, 0], a[:, 1]] & ms.walkable[b[:, 0], b[:, 1]]
    r, nearest = cKDTree(dense).query(ms.grid.center_of(d).reshape(-1, 2))
    cos = np.einsum("kd,nkd->nk", MOVES_XY.astype(np.float64), tangent[nearest].reshape(dest.shape))
    target = np.exp(-0.5 * (r.reshape(ok.shape) / sigma) ** 2) * 0.5 * (1.0 + cos)
    return np.where(ok, target, 0.0).astype(np.float32), ok


def _profile_points(profile: torch.Tensor, spine: torch.Tensor, normals: torch.Tensor, start: torch.Tensor,
                    goal: torch.Tensor) -> torch.Tensor:
    """(B, PROFILE_DIM) profiles on (B, S, 2) spines -> (B, knots + 2, 2) world route polylines,
    start and goal at the ends. Differentiable in the profile."""
    ao = profile.unflatten(-1, (len(ROUTE_FRACTIONS), 2))
    x = ao[..., 0].clamp(0.0, 1.0) * (spine.shape[-2] - 1)
    i0 = x.detach().floor().clamp(max=spine.shape[-2] - 2).long()
    t = (x - i0)[..., None]

    def at(a: torch.Tensor, i: torch.Tensor) -> torch.Tensor:
        return torch.gather(a, -2, i[..., None].expand(*i.shape, 2))

    base = at(spine, i0) * (1 - t) + at(spine, i0 + 1) * t
    normal = at(normals, i0) * (1 - t) + at(normals, i0 + 1) * t
    knots = base + normal * (ao[..., 1:] * OFFSET_SCALE)
    return torch.cat([start[..., None, :], knots, goal[..., None, :]], dim=-2)


def _relation(route: torch.Tensor, xy: torch.Tensor, sigma: float) -> torch.Tensor:
    """Where cells (B, n, 2) lie relative to routes (B, P, 2): (B, n, RELATION_DIM) = signed
    distance to the route (tanh of metres / 0.3, left positive), the Gaussian band exp(-d^2 / 2 sigma^2),
    and for each of the 8 moves its cosine along and across the nearest route segment."""
    a, b = route[:, None, :-1], route[:, None, 1:]  # (B, 1, P-1, 2)
    ab = b - a
    seg = ab.square().sum(-1).clamp_min(1e-12)
    p = xy[:, :, None, :]  # (B, n, 1, 2)
    t = (((p - a) * ab).sum(-1) / seg).clamp(0.0, 1.0)
    d2 = (a + t[..., None] * ab - p).square().sum(-1)  # (B, n, P-1)
    k = d2.argmin(-1, keepdim=True)
    dist = d2.gather(-1, k).squeeze(-1).clamp_min(1e-12).sqrt()
    tangent = torch.gather(ab.expand(-1, xy.shape[1], -1, -1), 2, k[..., None].expand(-1, -1, 1, 2)).squeeze(2)
    tangent = tangent / tangent.norm(dim=-1, keepdim=True).clamp_min(1e-9)
    normal = torch.stack([-tangent[..., 1], tangent[..., 0]], -1)
    closest = torch.gather((a + t[..., None] * ab), 2, k[..., None].expand(-1, -1, 1, 2)).squeeze(2)
    side = torch.sign(((xy - closest) * normal).sum(-1))
    moves = torch.from_numpy(MOVES_XY).to(xy)
    return torch.cat([torch.tanh(side * dist / 0.3)[..., None], torch.exp(-0.5 * (dist / sigma) ** 2)[..., None],
                      tangent @ moves.T, normal @ moves.T], -1)


# ------------------------------------------------------------------------------------------------
# The model


@dataclass
class MapperConfig:
    latent: int = 8
    hidden: int = 96
    # Training targets and loss (kept with the model, so a checkpoint says how it was trained).
    sigma: float = 0.15  # metres: width of the feasible band around a route
    w_profile: float = 1.0  # route-profile L2 against the per-cell-summed map BCE
    beta: float = 0.01  # KL weight after warm-up
    kl_warmup: float = 0.3  # share of the training steps over which beta rises from 0
    weight: float = 2.0  # the A* weight w in step + w (1 - m) this mapper is meant to be planned with


class NeuralMapper(nn.Module):
    config_cls = MapperConfig
    rebuild_command = REBUILD

    def __init__(self, config: MapperConfig | None = None) -> None:
        super().__init__()
        self.config = c = config or MapperConfig()
        h = c.hidden
        self.context_net = nn.Sequential(nn.Linear(CONTEXT_DIM, h), nn.SiLU(), nn.Linear(h, h))
        self.fc_latent = nn.Linear(c.latent, h)
        self.fc_relation = nn.Linear(RELATION_DIM, h)
        self.head = nn.Sequential(nn.SiLU(), nn.Linear(h, h), nn.SiLU(), nn.Linear(h, len(STEPS)))
        self.profile_net = nn.Sequential(nn.Linear(c.latent + 1, h), nn.SiLU(), nn.Linear(h, h), nn.SiLU(),
                                         nn.Linear(h, 2 * MODES))
        self.encoder = nn.Sequential(nn.Linear(ROUTE_DIM, h), nn.SiLU(), nn.Linear(h, h), nn.SiLU(),
                                     nn.Linear(h, 2 * c.latent))
        # The latent direction that predicts a route's side of the spine (left positive); fitted
        # after training (`fit_side_axis`), saved with the weights.
        self.register_buffer("side_axis", torch.zeros(c.latent))

    def encode(self, route: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(B, ROUTE_DIM) -> mu, logvar (B, latent)."""
        mu, logvar = self.encoder(route).chunk(2, -1)
        return mu, logvar.clamp(-10.0, 4.0)

    def profile(self, z: torch.Tensor, scalars: torch.Tensor) -> torch.Tensor:
        """(B, latent) latents and (B, 1) pair scalars -> (B, PROFILE_DIM) route profiles."""
        coef = self.profile_net(torch.cat([z, scalars], -1)).unflatten(-1, (2, MODES))
        ao = coef @ SINES  # (B, 2, knots)
        ao = ao + torch.stack([torch.from_numpy(ROUTE_FRACTIONS.astype(np.float32)), torch.zeros(len(ROUTE_FRACTIONS))])
        return ao.transpose(-1, -2).flatten(-2)

    def decode(self, features: torch.Tensor, z: torch.Tensor, relation: torch.Tensor) -> torch.Tensor:
        """Context features (B|1, n, hidden), latents (B, latent) and cell-route relations
        (B, n, RELATION_DIM) -> (B, n, 8) logits of m."""
        return self.head(self.context_net(features) + self.fc_latent(z)[:, None] + self.fc_relation(relation))

    def _forward(self, context: torch.Tensor, xy: torch.Tensor, z: torch.Tensor, scalars: torch.Tensor,
                 spine: torch.Tensor, normals: torch.Tensor, start: torch.Tensor, goal: torch.Tensor):
        profile = self.profile(z, scalars)
        route = _profile_points(profile, spine, normals, start, goal)
        return self.decode(context, z, _relation(route, xy, self.config.sigma)), profile

    def sample_latents(self, k: int, generator: torch.Generator, side: int | None = None) -> torch.Tensor:
        """(k, latent) draws from N(0, I); `side` +1 / -1 keeps them in the half-space whose routes
        keep left / right of the spine (reflecting draws across it, so still Gaussian there)."""
        z = torch.randn(k, self.config.latent, generator=generator)
        if side is not None:
            if side not in (-1, 1):
                raise ValueError(f"side must be +1, -1 or None, got {side!r}")
            axis = self.side_axis / self.side_axis.norm().clamp_min(1e-12)
            along = z @ axis
            z = z - 2.0 * torch.where(along * side < 0, along, torch.zeros_like(along))[:, None] * axis
        return z

    @torch.no_grad()
    def maps(self, context: PairContext, walkable: np.ndarray, z: torch.Tensor) -> np.ndarray:
        """(K, R, C, 8) float32 feasibility for the K latents `z`, in one batched pass over the
        walkable cells within the REGION of natural detours (the others get 0)."""
        mask = np.asarray(walkable, bool) & (context.excess <= REGION)
        k = len(z)

        def each(a: np.ndarray) -> torch.Tensor:  # one copy of a pair-level array per latent
            t = torch.from_numpy(np.asarray(a, np.float32))
            return t[None].expand(k, *t.shape)

        xy = context.grid.centers()[mask]
        logits, _ = self._forward(torch.from_numpy(context.features[mask])[None], each(xy), z.float(),
                                  each(_pair_scalars(context.shortest)), each(context.spine), each(context.normals),
                                  each(context.start_xy), each(context.goal_xy))
        out = np.zeros((k, *mask.shape, len(STEPS)), np.float32)
        out[:, mask] = torch.sigmoid(logits).numpy()
        return out

    def loss(self, batch: dict[str, torch.Tensor], state: TrainState) -> dict[str, torch.Tensor]:
        c = self.config
        mu, logvar = self.encode(batch["route"])
        z = mu + torch.randn_like(mu) * (0.5 * logvar).exp()
        logits, profile = self._batch_forward(batch, z)
        target, mask = batch["target"].float(), batch["mask"].float()
        bce = nn.functional.binary_cross_entropy_with_logits(logits, target, reduction="none") * mask
        recon = bce.sum((1, 2)) / batch["context"].shape[1]  # per cell, summed over its moves
        prof = (profile - batch["route"][:, :PROFILE_DIM]).square().sum(-1)
        kl = (-0.5 * (1 + logvar - mu.square() - logvar.exp())).sum(-1)
        beta = c.beta * min(1.0, state.fraction / c.kl_warmup) if c.kl_warmup > 0 else c.beta
        loss = recon.mean() + c.w_profile * prof.mean() + beta * kl.mean()
        err = ((torch.sigmoid(logits) - target).abs() * mask).sum() / mask.sum().clamp_min(1)
        return {"loss": loss, "recon": recon.mean().detach(), "profile": prof.mean().detach(),
                "kl": kl.mean().detach(), "abs_err": err.detach(), "beta": torch.tensor(beta)}

    def _batch_forward(self, data: dict[str, torch.Tensor], z: torch.Tensor):
        return self._forward(data["context"].float(), data["xy"], z, data["route"][:, PROFILE_DIM:-1], data["spine"],
                             data["normals"], data["start"], data["goal"])

    @torch.no_grad()
    def evaluate(self, data: dict[str, torch.Tensor]) -> dict[str, float]:
        """Held-out map error (mean |m - target| over real moves) through the posterior mean and
        from prior draws, the posterior-mean profile error, and the KL."""
        mu, logvar = self.encode(data["route"])
        target, mask = data["target"].float(), data["mask"].float()

        def err(z: torch.Tensor) -> tuple[float, float]:
            logits, profile = self._batch_forward(data, z)
            return (float(((torch.sigmoid(logits) - target).abs() * mask).sum() / mask.sum()),
                    float((profile - data["route"][:, :PROFILE_DIM]).square().sum(-1).mean()))

        (post, prof), (prior, _) = err(mu), err(torch.randn(mu.shape, generator=torch.Generator().manual_seed(0)))
        return {"abs_err_posterior": post, "abs_err_prior": prior, "profile_err_posterior": prof,
                "kl": float((-0.5 * (1 + logvar - mu.square() - logvar.exp())).sum(-1).mean())}

    @torch.no_grad()
    def fit_side_axis(self, route: torch.Tensor, side: torch.Tensor) -> float:
        """Store the latent direction whose posterior-mean coordinate best predicts `side` (a
        route's mean offset from the spine relative to its pair's other routes); returns the R^2."""
        mu, _ = self.encode(route)
        x = torch.cat([mu, torch.ones(len(mu), 1)], 1).double()
        coef = torch.linalg.lstsq(x, side.double()[:, None]).solution[:-1, 0]
        pred = mu.double() @ coef
        self.side_axis.copy_((coef / coef.norm().clamp_min(1e-12)).float())
        resid = side.double() - side.double().mean()
        return float(1.0 - ((resid - (pred - pred.mean())) ** 2).sum() / (resid ** 2).sum().clamp_min(1e-12))


# ------------------------------------------------------------------------------------------------
# Data


def _source_digest() -> str:
    """Changes whenever the path or room generator's code does, so a cached dataset never goes stale."""
    from core.data import datasets, paths
    from core.scene import furniture, grid, procedural

    h = hashlib.sha256()
    for module in (datasets, paths, procedural, furniture, grid):
        h.update(Path(module.__file__).read_bytes())
    return h.hexdigest()[:12]


def cached_path_dataset(seed: int, count: int, split: str,
                        cache_dir: str | Path | None = None) -> tuple[dict[str, np.ndarray], dict]:
    """`core.data.datasets.path_dataset`, kept under `cache_dir` (keyed by seed, count, split,
    generator version and source) when one is given: the rooms take ~0.5 s each to generate."""
    from core.data.datasets import GENERATOR_VERSION, path_dataset
    from core.fileio import write_atomically

    if cache_dir is None:
        return path_dataset(seed, count, split)
    stem = Path(cache_dir) / f"paths_{split}_s{seed}_n{count}_v{GENERATOR_VERSION}_{_source_digest()}"
    npz, card = stem.with_suffix(".npz"), stem.with_suffix(".json")
    if npz.is_file() and card.is_file():
        with np.load(npz) as f:
            return {k: f[k] for k in f.files}, json.loads(card.read_text())
    arrays, meta = path_dataset(seed, count, split)
    stem.parent.mkdir(parents=True, exist_ok=True)
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    write_atomically({npz: buf.getvalue(), card: json.dumps(meta, default=float).encode()})
    return arrays, meta


def room_of(arrays: dict[str, np.ndarray], room: int) -> tuple[FloorGrid, np.ndarray]:
    """The grid and walkable mask of room `room` of `make_path_dataset` arrays."""
    shape = tuple(int(v) for v in arrays["grid_shape"][room])
    off = arrays["walkable_offsets"]
    grid = FloorGrid(np.asarray(arrays["grid_origin"][room], np.float64), float(arrays["grid_cell"][room]), shape)
    return grid, arrays["walkable"][off[room]:off[room + 1]].reshape(shape)


def build_training_set(arrays: dict[str, np.ndarray], sigma: float, rng: np.random.Generator,
                       near: int = 32, far: int = 32) -> dict[str, torch.Tensor]:
    """One training item per human-like route: its descriptor ("route" (N, ROUTE_DIM)), `near`
    cells within 0.3 m of it and `far` cells anywhere a natural route might go (within REGION):
    their context ("context" (N, n, CONTEXT_DIM) float16), centres ("xy" (N, n, 2)), soft targets
    and masks ("target", "mask" (N, n, 8)); the pair's "spine", "normals" (N, SPINE_POINTS, 2),
    "start", "goal" (N, 2); and "side" (N,): the route's mean offset from the spine minus its pair's
    mean, for `NeuralMapper.fit_side_axis`."""
    keys = ("route", "context", "xy", "target", "mask", "spine", "normals", "start", "goal", "side")
    out: dict[str, list] = {k: [] for k in keys}
    off = arrays["route_offsets"]
    for room in range(len(arrays["room_seed"])):
        grid, mask = room_of(arrays, room)
        ms = MapperScene.build(mask, grid)
        for pair in np.flatnonzero(arrays["pair_room"] == room):
            ctx = ms.context(arrays["start_ij"][pair], arrays["goal_ij"][pair])
            region = np.argwhere(mask & (ctx.excess <= REGION))
            sides = []
            for r in np.flatnonzero(arrays["route_pair"] == pair):
                pts = arrays["points"][off[r]:off[r + 1]].astype(np.float64)
                d, _ = cKDTree(pts).query(grid.center_of(region))
                close = region[d <= 0.3] if (d <= 0.3).any() else region
                cells = np.concatenate([close[rng.integers(len(close), size=near)],
                                        region[rng.integers(len(region), size=far)]])
                target, ok = route_targets(pts, cells, ms, sigma)
                desc = route_descriptor(pts, ctx)
                for key, value in (("route", desc), ("context", ctx.features[cells[:, 0], cells[:, 1]]),
                                   ("xy", grid.center_of(cells)), ("target", target), ("mask", ok),
                                   ("spine", ctx.spine), ("normals", ctx.normals), ("start", ctx.start_xy),
                                   ("goal", ctx.goal_xy)):
                    out[key].append(value)
                sides.append(float(desc[1:PROFILE_DIM:2].mean()))
            out["side"] += list(np.asarray(sides) - np.mean(sides))
    dtypes = {"context": np.float16, "target": np.float16, "mask": bool}
    return {k: torch.from_numpy(np.asarray(np.stack(v) if k != "side" else v, dtypes.get(k, np.float32)))
            for k, v in out.items()}


# ------------------------------------------------------------------------------------------------
# The training recipe


@dataclass(frozen=True)
class Recipe:
    rooms: int
    val_rooms: int
    train: TrainConfig


FULL = Recipe(rooms=400, val_rooms=10,
              train=TrainConfig(epochs=60, batch_size=64, lr=2e-3, weight_decay=1e-4, log_every=100))
QUICK = Recipe(rooms=3, val_rooms=1, train=TrainConfig(epochs=8, batch_size=8, lr=2e-3, log_every=0))


def train_mapper(out_path: str | Path = DEFAULT_CHECKPOINT, quick: bool = False, seed: int = 0,
                 progress: Callable[[dict], None] | None = None,
                 cache_dir: str | Path | None = None) -> TrainResult:
    """Generate (or load from `cache_dir`) the path dataset, train a NeuralMapper on it, fit its
    side axis, write the checkpoint + manifest entry.

    Full: 400 train rooms (~4 min to generate, then cached), ~2.5 minutes of training on one CPU core;
    quick: 3 rooms, seconds (for tests). Validation: held-out test rooms.
    """
    from core.paths import CACHE

    recipe = QUICK if quick else FULL
    cache_dir = CACHE if cache_dir is None and not quick else cache_dir
    tcfg = TrainConfig(**{**asdict(recipe.train), "seed": seed})
    config = MapperConfig()
    t0 = time.perf_counter()
    arrays, card = cached_path_dataset(seed, recipe.rooms, "train", cache_dir)
    val_arrays, val_card = cached_path_dataset(seed, recipe.val_rooms, "test", cache_dir)
    data = build_training_set(arrays, config.sigma, np.random.default_rng([seed, 0]))
    val = build_training_set(val_arrays, config.sigma, np.random.default_rng([seed, 1]))
    data_seconds = time.perf_counter() - t0
    torch.manual_seed(seed)
    model = NeuralMapper(config)
    side = data.pop("side")
    result = train(model, NeuralMapper.loss, data, tcfg, progress)
    side_r2 = model.fit_side_axis(data["route"], side)
    validation = {**model.evaluate(val), "side_axis_r2_train": side_r2}
    trained_on = {"source": "human-like routes (core.data.paths via core.data.datasets.path_dataset)",
                  "kind": card["kind"], "generator_version": card["generator_version"], "seed": card["seed"],
                  "split": card["split"], "rooms": card["count"], "pairs": card["summary"]["pairs"],
                  "routes": card["summary"]["routes"], "training_items": len(data["route"]),
                  "regenerate": card["regenerate"]}
    publish(out_path, model, config, result, name="NeuralMapper",
            stage="2: feasibility maps guiding A* to diverse paths", command=REBUILD + (" --quick" if quick else ""),
            trained_on=trained_on, train_config=tcfg, data_seconds=data_seconds, validation=validation,
            extra_meta={"quick": quick, "validated_on": {k: val_card[k] for k in ("seed", "split", "count")}})
    return result


def load_mapper(path: str | Path | None = None) -> NeuralMapper:
    """The shipped (or a given) NeuralMapper checkpoint, ready to sample; a UserError if it is unusable."""
    return load_checkpoint(path or DEFAULT_CHECKPOINT, NeuralMapper).model


def sample_maps(mapper: NeuralMapper, ms: MapperScene, start_ij, goal_ij, k: int, generator: torch.Generator,
                side: int | None = None) -> np.ndarray:
    """(k, R, C, 8) feasibility maps for walks start -> goal, one latent per map."""
    return mapper.maps(ms.context(start_ij, goal_ij), ms.walkable, mapper.sample_latents(k, generator, side))
