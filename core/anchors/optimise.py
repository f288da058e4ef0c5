"""Post-optimisation of placed anchors (paper §3.3, as POSA does): gradient descent on the placement.

Translation, yaw and the resting height are optimised so that the contact vertices touch their
surface and no vertex is inside the scene, with a pull back to where the anchor was sampled so the
optimisation polishes rather than relocates. Optionally the pose is optimised too, as a rotation
residual on every joint kept plausible by the PoseCVAE's own encoder (a learned pose prior, the role
VPoser plays in POSA) and a small pull to the sampled pose.

Rigid optimisation of many placements of one body runs as one batch; the SDF volume is
differentiable (core.scene.sdf_grid), so each step is a few tensor ops.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import torch

from core.anchors.placement import PlacementScene, PosedBody, score_at
from core.body.rotations import axis_angle_to_matrix, matrix_to_rot6d
from core.data.static_poses import StaticPose, canonical_pose


@dataclass(frozen=True)
class OptimiseConfig:
    steps: int = 40
    lr: float = 0.01  # Adam step, metres (and radians for yaw)
    contact: float = 20.0  # per metre of mean |SDF| at the contact vertices (as ScoringWeights)
    penetration: float = 60.0  # per metre of mean depth inside the scene (as ScoringWeights)
    stay: float = 40.0  # per m^2 of horizontal drift from the start (and rad^2 of yaw, scaled)
    vertices: int = 200  # non-contact vertices tested for penetration
    pose: bool = False  # also optimise the body pose
    pose_prior: float = 0.01  # per unit of the PoseCVAE encoder's squared latent mean
    pose_stay: float = 1.0  # per rad^2 of mean joint rotation residual
    pose_lr: float = 0.02


@dataclass(frozen=True)
class Optimised:
    xy: np.ndarray  # (N, 2)
    yaw: np.ndarray  # (N,)
    z: np.ndarray  # (N,)
    loss_before: np.ndarray  # (N,) contact + penetration terms at the start
    loss_after: np.ndarray
    body: PosedBody | None = None  # the re-posed body when the pose was optimised


def _fit_terms(ps: PlacementScene, v: torch.Tensor, contact: torch.Tensor, xy, yaw, z,
               c: OptimiseConfig) -> torch.Tensor:
    """(N,) contact + penetration cost; v (N, K, 3) canonical vertices, contact (N, K) marks contact ones."""
    d = ps.support(_world_each(v, xy, yaw, z))
    touch = (d.abs() * contact).sum(1) / contact.sum(1).clamp(min=1)
    return c.contact * touch + c.penetration * torch.relu(-d).mean(1)


def _world_each(v: torch.Tensor, xy, yaw, z) -> torch.Tensor:
    """Like placement._world, with one vertex set per placement: (N, K, 3) -> (N, K, 3)."""
    c, s = torch.cos(yaw)[:, None], torch.sin(yaw)[:, None]
    return torch.stack((c * v[..., 0] - s * v[..., 1] + xy[:, :1], s * v[..., 0] + c * v[..., 1] + xy[:, 1:],
                        v[..., 2] + z[:, None]), -1)


def _vertex_sets(bodies: list[PosedBody], c: OptimiseConfig) -> tuple[torch.Tensor, torch.Tensor]:
    """Each body's contact vertices (padded to the longest set) then `c.vertices` others: (N, K, 3), (N, K)."""
    contact = [np.concatenate([b.support, b.feet]) for b in bodies]
    width = max(len(k) for k in contact)
    v, mask = [], []
    for b, k in zip(bodies, contact):
        pad = np.full(width - len(k), k[0] if len(k) else 0)
        v.append(b.vertices[np.concatenate([k, pad, np.sort(b.spread[:c.vertices])]).astype(int)])
        mask.append(np.r_[np.ones(len(k)), np.zeros(len(pad) + c.vertices)])
    return torch.from_numpy(np.stack(v).astype(np.float32)), torch.from_numpy(np.stack(mask).astype(np.float32))


def _lost_validity(ps: PlacementScene, bodies: list[PosedBody], start, end) -> np.ndarray:
    """(N,) True where the start was a valid placement and the end is not."""
    lost = np.zeros(len(bodies), bool)
    for body in {id(b): b for b in bodies}.values():
        idx = np.array([i for i, b in enumerate(bodies) if b is body])
        before, _ = score_at(ps, body, start[0][idx], start[1][idx])
        after, _ = score_at(ps, body, end[0].detach()[idx], end[1].detach()[idx])
        lost[idx] = np.isfinite(before) & ~np.isfinite(after)
    return lost


def optimise_rigid(ps: PlacementScene, bodies: PosedBody | list[PosedBody], xy: np.ndarray, yaw: np.ndarray,
                   z: np.ndarray, config: OptimiseConfig = OptimiseConfig()) -> Optimised:
    """Polish N placements (xy (N, 2), yaw (N,), z (N,)) of one body, or of one body each, in one batch."""
    bodies = bodies if isinstance(bodies, list) else [bodies] * len(xy)
    v, contact = _vertex_sets(bodies, config)
    start = [torch.tensor(np.asarray(a, np.float32)) for a in (xy, yaw, z)]
    params = [s.clone().requires_grad_(True) for s in start]
    opt = torch.optim.Adam(params, lr=config.lr)
    with torch.no_grad():
        before = _fit_terms(ps, v, contact, *start, config)
    for _ in range(config.steps):
        p_xy, p_yaw, p_z = params
        drift = (p_xy - start[0]).square().sum(-1) + 0.1 * (p_yaw - start[1]).square()
        loss = (_fit_terms(ps, v, contact, p_xy, p_yaw, p_z, config) + config.stay * drift).sum()
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        after = _fit_terms(ps, v, contact, *params, config)
    # Never hand back something worse than what came in: keep the start where descent did not help
    # or where it left what the placement score allows (a seat's class, feet on the floor, ...).
    worse = (after > before) | torch.from_numpy(_lost_validity(ps, bodies, start, params))
    out = [torch.where(worse.reshape(-1, *[1] * (p.ndim - 1)), s, p.detach()) for s, p in zip(start, params)]
    return Optimised(out[0].numpy(), out[1].numpy(), out[2].numpy(), before.numpy(),
                     torch.minimum(before, after).numpy())


def optimise_with_pose(ps: PlacementScene, body: PosedBody, xy: np.ndarray, yaw: float, z: float,
                       prior, config: OptimiseConfig = OptimiseConfig(pose=True)) -> Optimised:
    """Polish one placement and its pose. `prior` is a PoseCVAE (its encoder scores plausibility)."""
    from core.body.anny_body import anny_body

    base = canonical_pose(body.pose)
    residual = torch.zeros(base.rotations.shape[1], 3, requires_grad=True)
    start = [torch.tensor(np.asarray(a, np.float32).reshape(s)) for a, s in ((xy, (1, 2)), (yaw, (1,)), (z, (1,)))]
    params = [s.clone().requires_grad_(True) for s in start]
    opt = torch.optim.Adam([{"params": params, "lr": config.lr}, {"params": [residual], "lr": config.pose_lr}])
    action = prior.action_index([body.action])
    contact = np.concatenate([body.support, body.feet])
    idx = np.concatenate([contact, np.sort(body.spread[:config.vertices])])
    mask = torch.from_numpy(np.r_[np.ones(len(contact)), np.zeros(len(idx) - len(contact))].astype(np.float32))[None]

    def posed(res: torch.Tensor):
        rot = axis_angle_to_matrix(res)[None] @ base.rotations
        return rot, anny_body().forward(replace(base, rotations=rot), body.phenotype, topology="scoring").vertices[0]

    with torch.no_grad():
        before = _fit_terms(ps, torch.from_numpy(body.vertices[idx].astype(np.float32))[None], mask, *start, config)
    for _ in range(config.steps):
        rot, v = posed(residual)
        mu, _ = prior.encode(matrix_to_rot6d(rot), torch.tensor([body.pose.pelvis_height]), action)
        drift = (params[0] - start[0]).square().sum(-1) + 0.1 * (params[1] - start[1]).square()
        loss = _fit_terms(ps, v[idx][None], mask, *params, config).sum() + config.stay * drift.sum() + \
            config.pose_prior * mu.square().sum() + config.pose_stay * residual.square().sum(-1).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        rot, v = posed(residual)
        after = _fit_terms(ps, v[idx][None], mask, *params, config)
    if after.item() > before.item():
        return Optimised(*(s.numpy() for s in start), before.numpy(), before.numpy(), body)
    new = PosedBody.of(StaticPose(body.action, rot[0].numpy().astype(np.float64), body.pose.support_height,
                                  pelvis_height=body.pose.pelvis_height), body.phenotype)
    return Optimised(*(p.detach().numpy() for p in params), before.numpy(), after.numpy(), new)
