"""How a motion's body sits in its scene, frame by frame: collisions, and floating or sinking.

Every `step`-th frame poses the scoring mesh of the Anny body the motion was made for and looks its
vertices up in the scene's SDF volume.
Non-collision is the share of vertices not deeper than CONTACT_TOLERANCE inside the scene (the
paper's POSA-style score). A body rests on its support when its lowest-lying vertex is at the
surface: the closest vertex's signed distance is how far the body floats above everything (> 0) or
sinks into it (< 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from core.body.anny_body import anny_body
from core.data.motion import Motion
from core.metrics.physical import CONTACT_TOLERANCE
from core.scene.sdf_grid import Field


FIT_BOUND = 0.03  # m a body may sink into or float above its support (issue 7's acceptance)
NON_COLLISION_BOUND = 0.95  # share of its vertices a body must have out of the scene in every frame


@dataclass(frozen=True)
class SceneFit:
    non_collision: np.ndarray  # (F,) per tested frame
    clearance: np.ndarray  # (F,) signed distance of the vertex closest to (or deepest in) the scene

    @property
    def worst_non_collision(self) -> float:
        return float(self.non_collision.min())

    @property
    def max_float(self) -> float:
        return float(max(self.clearance.max(), 0.0))

    @property
    def max_sink(self) -> float:
        return float(max(-self.clearance.min(), 0.0))

    @property
    def inside(self) -> np.ndarray:
        """(F,) frames that collide or sink beyond the bounds."""
        return (self.non_collision < NON_COLLISION_BOUND) | (self.clearance < -FIT_BOUND)

    @property
    def floating(self) -> np.ndarray:
        """(F,) frames that float beyond the bound."""
        return self.clearance > FIT_BOUND


def scene_fit(motion: Motion, sdf: Field, step: int = 3, batch: int = 64) -> SceneFit:
    frames = np.arange(0, len(motion), step)
    free, closest = [], []
    with torch.no_grad():
        for a in range(0, len(frames), batch):
            v = anny_body().forward(motion.pose(frames[a:a + batch]), motion.phenotype,
                                    topology="scoring").vertices.float()
            d = sdf(v)
            free.append((d > -CONTACT_TOLERANCE).float().mean(1).numpy())
            closest.append(d.min(1).values.numpy())
    return SceneFit(np.concatenate(free), np.concatenate(closest))
