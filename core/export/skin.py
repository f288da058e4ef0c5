"""Anny's display mesh bound to the 22 SMPL joints, for skinned exports.

Anny skins its mesh over 104 bones; the retargeting (core.body.anny_body) drives only the bones of
BONE_MAP and leaves every other bone at an identity delta, so in any pose a bone moves rigidly with
its nearest mapped ancestor. Summing each vertex's Anny weights per owning SMPL joint therefore gives
weights over 22 joints. The bind pose is Anny's identity-delta (reference A-) pose: there, per joint,
the bone transforms of one joint differ only by Anny's rest-to-reference refinement, so re-skinning
from it is exact in the bind pose and off by a second-order term elsewhere: at most 6 mm on the
walk clip, but up to ~7 cm at a few vertices when every joint turns by up to 3 rad at random.

Bind joint frames (Z-up world): rotation O_j^T C and position the joint's Anny bone head, with O_j
the A-pose-to-T-pose offset of core.body.anny_body and C = SMPL_TO_WORLD, so that
joint_world(pose) @ inverse(bind) is exactly the bind-to-posed motion of that joint's Anny bones.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import torch

from core.body.anny_body import BONE_MAP, TOPOLOGIES, _anny_model, anny_body
from core.body.model import Phenotype
from core.body.skeleton import INDEX, JOINTS, NUM_JOINTS, SMPL_TO_WORLD, Skeleton


@dataclass(frozen=True)
class SkinBinding:
    """A mesh in its bind pose with at most `weights.shape[1]` joint influences per vertex (Z-up, metres)."""

    vertices: np.ndarray  # (V, 3) float64
    faces: np.ndarray  # (F, 3) int64
    joints: np.ndarray  # (V, K) int64 joint indices; slots with weight 0 point at joint 0
    weights: np.ndarray  # (V, K) float64, each row sums to 1, largest first
    bind: np.ndarray  # (22, 4, 4) float64 joint world transforms in the bind pose


def _owning_joint(labels: list[str], parents: list[int]) -> np.ndarray:
    """(bones,) the SMPL joint whose rotation moves each Anny bone (its own, or its nearest mapped ancestor's)."""
    owner = {bone: INDEX[j] for j, bones in BONE_MAP.items() for bone in bones}
    out = np.zeros(len(labels), np.int64)
    for b, label in enumerate(labels):
        a = b
        while labels[a] not in owner:
            a = parents[a]
        out[b] = owner[labels[a]]
    return out


def _top_influences(dense: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    idx = np.argsort(-dense, axis=1, kind="stable")[:, :k]
    w = np.take_along_axis(dense, idx, axis=1)
    w /= w.sum(axis=1, keepdims=True)
    return np.where(w > 0, idx, 0), w


@functools.lru_cache(maxsize=8)
def anny_skin_binding(phenotype: Phenotype = Phenotype(), max_influences: int = 4,
                      topology: str = "display") -> SkinBinding:
    """Anny's mesh of a body shape (its display or coarse scoring topology), bound to the SMPL-22 joints."""
    model = _anny_model(TOPOLOGIES[topology])
    labels = list(model.bone_labels)
    with torch.no_grad():
        ref = model(None, phenotype_kwargs=phenotype.as_dict())
    heads = ref["bone_poses"][0, :, :3, 3].double().numpy()
    owner = _owning_joint(labels, list(model.bone_parents))
    dense = np.zeros((model.vertex_bone_weights.shape[0], NUM_JOINTS))
    np.add.at(dense, (np.arange(len(dense))[:, None], owner[model.vertex_bone_indices.numpy()]),
              model.vertex_bone_weights.double().numpy())
    joints, weights = _top_influences(dense, max_influences)
    # Private to AnnyBody, but it is the very offset its retargeting applies; both must agree.
    offsets = anny_body()._joint_offset(phenotype).double().numpy()
    bind = np.tile(np.eye(4), (NUM_JOINTS, 1, 1))
    bind[:, :3, :3] = offsets.transpose(0, 2, 1) @ SMPL_TO_WORLD.double().numpy()
    bind[:, :3, 3] = [heads[[labels.index(b) for b in BONE_MAP[j]]].mean(0) for j in JOINTS]
    return SkinBinding(ref["vertices"][0].double().numpy(), model.faces.numpy().astype(np.int64),
                       joints, weights, bind)


def skinning_matrices(binding: SkinBinding, trans: np.ndarray, rotations: np.ndarray,
                      skeleton: Skeleton) -> np.ndarray:
    """(T, 22, 4, 4) bind-to-posed transforms per frame: joint world transform @ inverse(bind).

    trans (T, 3) and rotations (T, 22, 3, 3) as in core.body.model.Pose; the joint world transforms are
    `skeleton.forward_kinematics`'s (Z-up world, metres), so `linear_blend_skinning` of the result lands
    on Anny's posed display mesh (the same transforms the GLB's animation and inverse bind matrices give).
    """
    pos, glob = skeleton.forward_kinematics(torch.as_tensor(np.asarray(trans), dtype=torch.float64),
                                            torch.as_tensor(np.asarray(rotations), dtype=torch.float64))
    world = np.tile(np.eye(4), (*pos.shape[:-1], 1, 1))
    world[..., :3, :3], world[..., :3, 3] = glob.numpy(), pos.numpy()
    return world @ np.linalg.inv(binding.bind)


def placed_skin(skin: np.ndarray, xy, yaw: float, z: float) -> np.ndarray:
    """(..., 22, 4, 4) skinning matrices of a body turned by `yaw` about +Z and moved by (x, y, z): the
    rigid placement of core.anchors.placement, applied to the posed body."""
    c, s = np.cos(yaw), np.sin(yaw)
    place = np.array([[c, -s, 0, xy[0]], [s, c, 0, xy[1]], [0, 0, 1, z], [0, 0, 0, 1]])
    return (place @ skin).astype(skin.dtype)


def linear_blend_skinning(binding: SkinBinding, skin: np.ndarray) -> np.ndarray:
    """(V, 3) vertices for one frame's (22, 4, 4) skinning matrices (the math of shaders/skinned.vert)."""
    blended = np.einsum("vk,vkij->vij", binding.weights, skin[binding.joints])
    return np.einsum("vij,vj->vi", blended[:, :3, :3], binding.vertices) + blended[:, :3, 3]
