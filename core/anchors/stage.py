"""Stage 1 as one call: anchors for an action sequence in a scene, and validity heatmaps to look at.

The CLI and (later) core.pipeline drive these; they hold no drawing code.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from core.anchors.placement import PlacementScene, PosedBody, nan_best, score_pose
from core.anchors.pose_cvae import PoseCVAE
from core.anchors.sampling import Choice, SamplingConfig, choose
from core.data.actions import ACTIONS
from core.data.static_poses import sample_poses
from core.errors import UserError

SAMPLES_PER_ANCHOR = 4  # PoseCVAE samples scored per anchor; the best placement among them is kept


@dataclass(frozen=True)
class PlacedAnchor:
    choice: Choice
    body: PosedBody


def parse_actions(text: str) -> list[str]:
    names = [a.strip() for a in text.split(",") if a.strip()]
    if not names or any(a not in ACTIONS for a in names):
        raise UserError(f"--actions {text!r}: give a comma-separated list of {', '.join(ACTIONS)}.")
    return names


def place_anchors(ps: PlacementScene, actions: list[str], model: PoseCVAE, seed: int,
                  samples: int = SAMPLES_PER_ANCHOR, config: SamplingConfig = SamplingConfig()
                  ) -> list[PlacedAnchor | None]:
    """One anchor per action, in order (None where the scene offers nowhere to do it)."""
    gen = torch.Generator().manual_seed(seed)
    rng = np.random.default_rng(seed)
    chosen: list[Choice] = []
    out: list[PlacedAnchor | None] = []
    for action in actions:
        with torch.no_grad():
            rot, height = model.sample([action] * samples, gen)
        best = None
        for r, h in zip(rot.double().numpy(), height.numpy()):
            body = PosedBody.from_sample(action, r, float(h))
            c = choose(score_pose(ps, body), action, rng, chosen, config)
            if c is not None and (best is None or c.score > best.choice.score):
                best = PlacedAnchor(c, body)
        if best is not None:
            chosen.append(best.choice)
        out.append(best)
    return out


def validity_heatmap(ps: PlacementScene, action: str, seed: int, poses: int = 8) -> np.ndarray:
    """Best score per cell over `poses` drawn poses of `action`: one pose fits only seats of its own
    height, the best of several shows every usable seat."""
    drawn = sample_poses(action, poses, np.random.default_rng(seed))
    return nan_best(np.stack([score_pose(ps, PosedBody.of(p)).heatmap for p in drawn]))
