"""PlaceRefiner (paper §3.3): a CVAE that turns a grid candidate into a nearby, equally valid placement.

Grid candidates sit on 0.1 m cells and 8 yaws, so anchors repeat exactly. The refiner reads the
candidate's surroundings (a PointNet over the local scene points, core.anchors.local_scene), the pose
(marker vertices of the body), the action and the resting height, and samples an offset
(dx, dy, dyaw) in the candidate's frame from pose noise z. It is trained on offsets that lead from
candidates to well-fitting placements found by the post-optimisation from several starts
(core.anchors.refiner_data), so its samples spread along a sofa but not off it.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, replace

import numpy as np
import torch
from torch import nn

from core.anchors.local_scene import POINT_FEATURES, local_patches
from core.anchors.placement import YAWS, PlacementScene, PosedBody, score_at
from core.anchors.sampling import Choice
from core.data.actions import ACTIONS
from core.models.layers import PointNet, mlp
from core.models.train import MODELS, TrainState, load_checkpoint

CHECKPOINT_NAME = "place_refiner.pt"
DEFAULT_CHECKPOINT = MODELS / CHECKPOINT_NAME
REBUILD = "scenemotion train refiner"


@dataclass
class RefinerConfig:
    latent: int = 8
    hidden: int = 256
    point_width: int = 128  # PointNet feature size
    markers: int = 48  # body vertices describing the pose
    patch_points: int = 128
    radius: float = 1.0  # m of scene around the candidate
    xy_unit: float = 0.1  # m: offsets are learned in grid cells ...
    yaw_unit: float = math.pi / YAWS  # ... and half yaw bins
    beta: float = 0.02
    kl_warmup: float = 0.3
    actions: list[str] = field(default_factory=lambda: list(ACTIONS))


@functools.lru_cache(maxsize=4)
def marker_vertices(count: int) -> np.ndarray:
    """Scoring-mesh vertex indices spread over a standing body (farthest-point order), the same for every pose."""
    from core.anchors.placement import _farthest_order
    from core.data.static_poses import sample_stand

    v = PosedBody.of(sample_stand(np.random.default_rng(0))).vertices
    return _farthest_order(v, np.arange(len(v)), count)


class PlaceRefiner(nn.Module):
    config_cls = RefinerConfig
    rebuild_command = REBUILD

    def __init__(self, config: RefinerConfig = RefinerConfig()) -> None:
        super().__init__()
        self.config = c = config
        self.pointnet = PointNet(c.point_width, POINT_FEATURES)
        cond_in = c.point_width + 3 * c.markers + len(c.actions) + 1
        self.condition = mlp([cond_in, c.hidden, c.hidden])
        self.encoder = mlp([c.hidden + 3, c.hidden, 2 * c.latent])
        self.decoder = mlp([c.hidden + c.latent, c.hidden, c.hidden, 3])

    def features(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        one_hot = nn.functional.one_hot(batch["action"], len(self.config.actions)).float()
        return self.condition(torch.cat([self.pointnet(batch["patch"]), batch["body"].flatten(1), one_hot,
                                         batch["height"][:, None]], -1))

    def encode(self, cond: torch.Tensor, target: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        mu, logvar = self.encoder(torch.cat([cond, target], -1)).chunk(2, -1)
        return mu, logvar.clamp(-10.0, 6.0)

    def decode(self, z: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        """(B, latent), (B, hidden) -> (B, 3) offset in units (xy_unit, xy_unit, yaw_unit)."""
        return self.decoder(torch.cat([cond, z], -1))

    def loss(self, batch: dict[str, torch.Tensor], state: TrainState) -> dict[str, torch.Tensor]:
        c = self.config
        cond = self.features(batch)
        mu, logvar = self.encode(cond, batch["target"])
        z = mu + torch.randn_like(mu) * (0.5 * logvar).exp()
        recon = (self.decode(z, cond) - batch["target"]).square().sum(-1).mean()
        kl = (-0.5 * (1 + logvar - mu.square() - logvar.exp())).sum(-1).mean()
        beta = c.beta * min(1.0, state.fraction / c.kl_warmup) if c.kl_warmup > 0 else c.beta
        return {"loss": recon + beta * kl, "recon": recon, "kl": kl}

    @torch.no_grad()
    def sample(self, batch: dict[str, torch.Tensor], generator: torch.Generator) -> np.ndarray:
        """(B, 3) offsets (dx, dy in metres in the candidate's frame, dyaw in radians), z ~ N(0, I)."""
        cond = self.features(batch)
        z = torch.randn(len(cond), self.config.latent, generator=generator)
        units = torch.tensor([self.config.xy_unit, self.config.xy_unit, self.config.yaw_unit])
        return (self.decode(z, cond) * units).numpy()


def condition_batch(ps: PlacementScene, body: PosedBody, xy: np.ndarray, yaw: np.ndarray, z: np.ndarray,
                    config: RefinerConfig, seed: int = 0) -> dict[str, torch.Tensor]:
    """The refiner's inputs for N candidates of one body at xy (N, 2), yaw (N,), resting offset z (N,)."""
    patch = local_patches(ps.points, body.action, xy, yaw, config.patch_points, config.radius, seed)
    markers = body.vertices[marker_vertices(config.markers)].astype(np.float32)
    return {"patch": torch.from_numpy(patch),
            "body": torch.from_numpy(np.broadcast_to(markers.ravel(), (len(xy), markers.size)).copy()),
            "action": torch.full((len(xy),), config.actions.index(body.action), dtype=torch.long),
            "height": torch.from_numpy((np.asarray(z) + body.support_height).astype(np.float32))}


def apply_offset(xy: np.ndarray, yaw: np.ndarray, offset: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Candidate-frame offsets (N, 3) -> world xy (N, 2) and yaw (N,)."""
    c, s = np.cos(yaw), np.sin(yaw)
    world = np.stack([c * offset[:, 0] - s * offset[:, 1], s * offset[:, 0] + c * offset[:, 1]], -1)
    return xy + world, yaw + offset[:, 2]


def refine(ps: PlacementScene, body: PosedBody, choice: Choice, model: PlaceRefiner, generator: torch.Generator,
           tries: int = 8) -> Choice:
    """A refined placement near `choice`: the first of `tries` sampled offsets that is still valid
    (the candidate itself when none is)."""
    cfg = model.config
    batch = condition_batch(ps, body, choice.xy[None], np.array([choice.yaw]), np.array([choice.z]), cfg)
    offsets = model.sample({k: v.expand(tries, *v.shape[1:]) for k, v in batch.items()}, generator)
    xy, yaw = apply_offset(np.repeat(choice.xy[None], tries, 0), np.full(tries, choice.yaw), offsets)
    score, z = score_at(ps, body, torch.from_numpy(xy), torch.from_numpy(yaw))
    ok = np.flatnonzero(np.isfinite(score))
    if not len(ok):
        return choice
    k = int(ok[0])
    cell = tuple(int(v) for v in ps.grid.cell_of(xy[k][None])[0])
    return replace(choice, cell=cell, yaw_index=int(np.round(yaw[k] / (2 * np.pi / YAWS))) % YAWS,
                   xy=xy[k], yaw=float(yaw[k]), z=float(z[k]), score=float(score[k]))


def load_refiner(path=None) -> PlaceRefiner:
    model = load_checkpoint(path or DEFAULT_CHECKPOINT, PlaceRefiner).model
    return model.eval()
