"""Stage 1 as one call: anchors for an action sequence in a scene, and validity heatmaps to look at.

The CLI and (later) core.pipeline drive these; they hold no drawing code.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import torch

from core.anchors.optimise import OptimiseConfig, optimise_rigid
from core.anchors.placement import (PlacementScene, PosedBody, nan_best, score_pose, scoring_vertices_at,
                                    settle_height)
from core.anchors.pose_cvae import PoseCVAE
from core.anchors.refiner import PlaceRefiner, refine
from core.body.anny_body import anny_body
from core.body.clearance import clear_limbs
from core.body.model import Phenotype
from core.body.rotations import rotation_z
from core.anchors.sampling import Choice, SamplingConfig, choose, top_candidates
from core.data.actions import ACTION_TABLE, ACTIONS
from core.data.static_poses import canonical_pose
from core.errors import UserError
from core.metrics.scene_fit import FIT_BOUND
from core.scene import labels as L

POSE_TRIES = 4  # PoseCVAE samples tried, one after another, until one finds a placement


GHOSTS = 5  # runner-up candidates kept with each anchor, for drawing


@dataclass(frozen=True)
class PlacedAnchor:
    choice: Choice
    body: PosedBody
    candidates: tuple[Choice, ...] = ()  # the best other candidates at the time it was chosen


def parse_actions(text: str) -> list[str]:
    names = [a.strip() for a in text.split(",") if a.strip()]
    if not names or any(a not in ACTIONS for a in names):
        raise UserError(f"--actions {text!r}: give a comma-separated list of {', '.join(ACTIONS)}.")
    return names


def unplaceable(ps: PlacementScene, action: str) -> str:
    """The sentence saying why `action` found no anchor in this scene."""
    support = ACTION_TABLE[action]["support"]
    present = set(np.unique(ps.heights.label).tolist())
    if not any(L.ID[c] in present for c in support):
        return f"cannot place '{action}': the scene has no {' or '.join(support)} to {action} on."
    return (f"cannot place '{action}': every spot on its {' / '.join(support)} was tried and each pose "
            "collides with the scene or hangs off its support there.")


def polish(ps: PlacementScene, body: PosedBody, choice: Choice, config: OptimiseConfig = OptimiseConfig()) -> Choice:
    """The rigid post-optimisation of one chosen anchor."""
    o = optimise_rigid(ps, body, choice.xy[None], np.array([choice.yaw]), np.array([choice.z]), config)
    return replace(choice, xy=o.xy[0].astype(float), yaw=float(o.yaw[0]), z=float(o.z[0]))


def bend_out(ps: PlacementScene, body: PosedBody, choice: Choice) -> PosedBody:
    """`body` with the limbs it has inside the scene where `choice` puts it bent out (core.body.clearance),
    resting as it did: same support, pelvis height and contact vertices."""
    rot = np.array(body.pose.rotations, np.float64)
    world = rot.copy()
    world[0] = rotation_z(torch.tensor(choice.yaw, dtype=torch.float64)).numpy() @ rot[0]
    trans = np.array([[choice.xy[0], choice.xy[1], body.support_height + body.pose.pelvis_height + choice.z]])
    bent = clear_limbs(trans, world[None], body.phenotype, ps.support, np.array([body.support_height == 0.0]))[0]
    if np.array_equal(bent, world):
        return body
    rot[1:] = bent[1:]
    pose = replace(body.pose, rotations=rot)
    with torch.no_grad():
        v = anny_body().forward(canonical_pose(pose), body.phenotype, topology="scoring").vertices[0].numpy()
    return replace(body, vertices=v, pose=pose)


def _settled(ps: PlacementScene, body: PosedBody, choice: Choice, refiner: PlaceRefiner | None,
             refine_gen: torch.Generator, optimise: OptimiseConfig | None) -> tuple[Choice, PosedBody]:
    """A sampled placement moved by the refiner and polished (each when given), resting on its support,
    and with optimisation its limbs bent out of the scene."""
    if refiner is not None:
        choice = refine(ps, body, choice, refiner, refine_gen)
    if optimise is not None:
        choice = polish(ps, body, choice, optimise)
    choice = replace(choice, z=settle_height(ps, body, choice.xy, choice.yaw, choice.z))
    if optimise is not None:
        body = bend_out(ps, body, choice)
    return choice, body


def _deepest(ps: PlacementScene, body: PosedBody, choice: Choice) -> float:
    """m the body's deepest vertex is inside the scene where `choice` puts it (0 when none is)."""
    with torch.no_grad():
        return max(-float(ps.support(scoring_vertices_at(body, choice.xy, choice.yaw, choice.z)).min()), 0.0)


def place_anchors(ps: PlacementScene, actions: list[str], model: PoseCVAE, seed: int,
                  tries: int = POSE_TRIES, config: SamplingConfig = SamplingConfig(),
                  refiner: PlaceRefiner | None = None, optimise: OptimiseConfig | None = None,
                  ghosts: int = GHOSTS, phenotype: Phenotype = Phenotype()) -> list[PlacedAnchor]:
    """One anchor per action, in order: a PoseCVAE sample on the `phenotype` body scored, penalised and
    sampled (the next sample when one fits nowhere, or when polished it still sinks beyond FIT_BOUND),
    then moved by the PlaceRefiner and polished, each when given. An action with nowhere to go is a
    UserError."""
    gen = torch.Generator().manual_seed(seed)
    refine_gen = torch.Generator().manual_seed(seed + 1)  # refining or not leaves the other draws alone
    rng = np.random.default_rng(seed)
    chosen: list[Choice] = []
    out: list[PlacedAnchor] = []
    for action in actions:
        best = None  # (deepest vertex, choice, body, placements): the least deep of the anchors tried
        for _ in range(tries):
            with torch.no_grad():
                rot, height = model.sample([action], gen)
            body = PosedBody.from_sample(action, rot[0].double().numpy(), float(height[0]), phenotype)
            placements = score_pose(ps, body)
            c = choose(placements, action, rng, chosen, config)
            if c is None:
                continue
            choice, body = _settled(ps, body, c, refiner, refine_gen, optimise)
            depth = _deepest(ps, body, choice) if optimise is not None else 0.0
            if best is None or depth < best[0]:
                best = (depth, choice, body, placements)
            # Polished anchors are held to the bound the motions are: one still that deep after its limbs
            # are bent out (a thigh in a desk it was pulled under) gives way to the next pose sample.
            if depth <= FIT_BOUND:
                break
        if best is None:
            raise UserError(unplaceable(ps, action))
        _, choice, body, placements = best
        out.append(PlacedAnchor(choice, body, tuple(top_candidates(placements, action, chosen, config, ghosts))))
        chosen.append(choice)
    return out


def validity_heatmap(ps: PlacementScene, action: str, model: PoseCVAE, seed: int, poses: int = 8,
                     phenotype: Phenotype = Phenotype()) -> np.ndarray:
    """Best score per cell over `poses` PoseCVAE samples of `action`: one pose fits only seats of its
    own height, the best of several shows every usable seat."""
    with torch.no_grad():
        rot, height = model.sample([action] * poses, torch.Generator().manual_seed(seed))
    bodies = PosedBody.from_samples(action, rot.numpy(), height.numpy(), phenotype)
    return nan_best(np.stack([score_pose(ps, b).heatmap for b in bodies]))
