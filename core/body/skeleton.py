"""The SMPL-22 skeleton: the canonical motion representation every model reads and writes.

A pose is AMASS-style: `trans` (pelvis position in the Z-up world), `root_orient` mapping SMPL's
body frame (x left, y up, z forward) into the world, and 21 body-joint rotations local to their
parent in SMPL's body axes. A standing person therefore has root_orient = Rz(heading + pi/2) @ C,
with C the fixed axis change from SMPL's Y-up body frame to the Z-up world.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import torch

from core.body.rotations import rotation_z

JOINTS: tuple[str, ...] = (
    "pelvis", "left_hip", "right_hip", "spine1", "left_knee", "right_knee", "spine2", "left_ankle",
    "right_ankle", "spine3", "left_foot", "right_foot", "neck", "left_collar", "right_collar", "head",
    "left_shoulder", "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist",
)
PARENTS: tuple[int, ...] = (-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19)
INDEX = {name: i for i, name in enumerate(JOINTS)}
NUM_JOINTS = len(JOINTS)

# SMPL body axes -> world axes: x (left) stays x, y (up) becomes z, z (forward) becomes -y.
SMPL_TO_WORLD = torch.tensor([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


@dataclass(frozen=True)
class Skeleton:
    """Joint names, parents and rest offsets (T-pose, metres, in SMPL body axes) of one body shape."""

    offsets: torch.Tensor  # (22, 3); offsets[0] is zero: the pelvis sits at `trans`
    names: tuple[str, ...] = JOINTS
    parents: tuple[int, ...] = PARENTS

    def forward_kinematics(self, trans: torch.Tensor, rotations: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """World joint positions and rotations.

        trans: (..., 3) pelvis positions; rotations: (..., 22, 3, 3) with [0] = root_orient and
        [1:] local to the parent. Returns joints (..., 22, 3) and global rotations (..., 22, 3, 3).
        """
        offsets = self.offsets.to(rotations)
        # A level of the tree at a time (seven products, not 21): the clean-up differentiates through this
        # hundreds of times per motion, and autograd's cost is per operation.
        glob, pos = [rotations[..., :1, :, :]], [trans[..., None, :]]
        for joints, parents in _levels(self.parents):
            g = glob[-1][..., parents, :, :]
            pos.append(pos[-1][..., parents, :] + (g @ offsets[joints].unsqueeze(-1)).squeeze(-1))
            glob.append(g @ rotations[..., joints, :, :])
        order = _level_order(self.parents)
        return torch.cat(pos, dim=-2)[..., order, :], torch.cat(glob, dim=-3)[..., order, :, :]


@functools.cache
def _levels(parents: tuple[int, ...]) -> tuple[tuple[list[int], list[int]], ...]:
    """The tree below the root by depth: each level's joints, and their parents' places in the level above."""
    depth = [0] * len(parents)
    for j in range(1, len(parents)):
        depth[j] = depth[parents[j]] + 1  # a parent precedes its children
    levels = [[j for j in range(len(parents)) if depth[j] == d] for d in range(max(depth) + 1)]
    return tuple((level, [above.index(parents[j]) for j in level]) for above, level in zip(levels, levels[1:]))


@functools.cache
def _level_order(parents: tuple[int, ...]) -> list[int]:
    """Where each joint lands when the levels are laid end to end, so indexing by it restores joint order."""
    laid = [0] + [j for level, _ in _levels(parents) for j in level]
    return [laid.index(j) for j in range(len(parents))]


def standing_root(heading: torch.Tensor) -> torch.Tensor:
    """(...,) heading (radians, the world direction the body faces) -> (..., 3, 3) root_orient, upright."""
    return rotation_z(heading + torch.pi / 2) @ SMPL_TO_WORLD.to(heading)


def heading_of(root_orient: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) root_orient -> (...,) heading of the body's forward axis projected on the floor."""
    fwd = root_orient[..., :, 2]  # SMPL's forward axis in the world
    return torch.atan2(fwd[..., 1], fwd[..., 0])
