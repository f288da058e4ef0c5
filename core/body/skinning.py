"""Anny's posed mesh as one linear map of the SMPL-22 world rotations: the fast path of AnnyBody.forward.

Anny's `local-ref` forward kinematics (anny.utils.kinematics.forward_kinematic) gives, for bone c of
parent p with rest pose [R_c | h_c], reference orientation U_c and delta [D_c | d_c],
    G_c = G_p D_c  (G_0 = U_0^T D_0),     w_c = w_p + G_p q_c  (w_0 = U_0^T d_0),
where G_c is the bone's posed rotation relative to its reference orientation, w_c its posed head and
q_c = A_p (h_c - h_p) its reference offset (A_p = U_p R_p^T, A_0 = I). Skinning then moves a rest
vertex v with bone c's transform T_c v = G_c U_c R_c^T (v - h_c) + w_c.

The retargeting (core.body.anny_body) gives identity deltas, and zero translations, to every bone but
the root and those of BONE_MAP, so each bone turns with its owning SMPL joint j (its own, or its nearest
mapped ancestor's), and G_c = U_0^T Q_j C^T O_j, with Q_j the joint's SMPL world rotation, C the SMPL
axes and O_j the A-pose offset. Every posed vertex is therefore a fixed linear function of the 22 Q_j
and of the root translation:
    v_posed = U_0^T (s_v trans + sum_j Q_j L_vj),
whose coefficients L (and the weight sums s_v, 1 up to rounding) depend on the body shape only. One
matrix product per batch replaces Anny's per-call blend shapes, 104-bone chain and skinning, exactly
(not the 22-joint re-skinning approximation of core.export.skin).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

NUM_JOINTS = 22


@dataclass(frozen=True)
class JointBlendRig:
    """Posed vertices of one body shape and topology as a linear map of joint world rotations."""

    basis: torch.Tensor  # (22 * 3 + 1, V): rows j*3+y weigh Q_j[:, y], the last row the translation
    root_frame: torch.Tensor  # (3, 3) U_0 (the identity in Anny's data, kept for exactness)

    def pose(self, world_rotations: torch.Tensor, trans: torch.Tensor) -> torch.Tensor:
        """(..., 22, 3, 3) SMPL world rotations Q_j and (..., 3) translations -> (..., V, 3) vertices."""
        lead = trans.shape[:-1]
        q = world_rotations.reshape(-1, NUM_JOINTS, 3, 3).transpose(1, 2).reshape(-1, 3, NUM_JOINTS * 3)
        # U_0^T on the (N, 3, 67) inputs rather than on the (N, V, 3) output: same result, far fewer flops.
        x = self.root_frame.T @ torch.cat([q, trans.reshape(-1, 3, 1)], dim=-1)
        # einsum's own layout, then one copy, is the quickest way to contiguous (N, V, 3) on CPU.
        return torch.einsum("nxc,cv->nvx", x, self.basis).contiguous().reshape(*lead, -1, 3)


def owning_joints(labels: list[str], parents: list[int], owner: dict[str, int]) -> torch.Tensor:
    """(bones,) the SMPL joint whose rotation moves each bone: its own, or its nearest mapped ancestor's."""
    out = []
    for b in range(len(labels)):
        while labels[b] not in owner:
            b = parents[b]
        out.append(owner[labels[b]])
    return torch.tensor(out)


def _head_coefficients(parents: list[int], joint: torch.Tensor, offsets: torch.Tensor) -> torch.Tensor:
    """(bones, 22, 3) S with posed head w_c = w_0 + sum_j G_j S_cj: each reference offset q_a on the
    path from the root to c turns with the joint owning a's parent."""
    s = torch.zeros(len(parents), NUM_JOINTS, 3, dtype=offsets.dtype)
    for c in range(1, len(parents)):  # parents precede their children in Anny's bone order
        p = parents[c]
        s[c] = s[p]
        s[c, joint[p]] += offsets[c]
    return s


def joint_blend_rig(rest_vertices: torch.Tensor, rest_bone_poses: torch.Tensor, reference: torch.Tensor,
                    parents: list[int], joint: torch.Tensor, joint_frames: torch.Tensor,
                    bone_weights: torch.Tensor, bone_indices: torch.Tensor) -> JointBlendRig:
    """Fold one body shape's rest state and skinning weights into a JointBlendRig.

    rest_vertices (V, 3), rest_bone_poses (bones, 4, 4) and reference (bones, 3, 3) U_c come from Anny
    for this phenotype; `joint` (bones,) is owning_joints; joint_frames (22, 3, 3) are C^T O_j, so that
    G_c = U_0^T Q_j joint_frames[j]; bone_weights/bone_indices (V, K) are Anny's sparse skinning weights.
    """
    if not all(parents[c] < c for c in range(1, len(parents))):
        raise ValueError("expected Anny's bones in depth-first order (each parent before its children)")
    f64 = torch.float64
    v, rest, u = rest_vertices.to(f64), rest_bone_poses.to(f64), reference.to(f64)
    r, h = rest[:, :3, :3], rest[:, :3, 3]
    skin = u @ r.transpose(-1, -2)  # U_c R_c^T: rest frame to reference frame, per bone
    a = skin.clone()
    a[0] = torch.eye(3, dtype=f64)  # Anny takes A_0 = I for the root's children's offsets
    p = torch.tensor(parents[1:])
    offsets = torch.cat([torch.zeros(1, 3, dtype=f64), (a[p] @ (h[1:] - h[p])[..., None])[..., 0]])
    s = _head_coefficients(parents, joint, offsets)
    w, k = bone_weights.to(f64), bone_indices.long()
    # Per vertex: sum_k w_k (G_k U_k R_k^T (v - h_k) + w_k), grouped by the joint each G_k belongs to.
    local = (skin[k] @ (v[:, None] - h[k])[..., None])[..., 0]  # (V, K, 3)
    coef = torch.einsum("vk,vkjy->vjy", w, s[k])
    coef.scatter_add_(1, joint[k][..., None].expand(-1, -1, 3), w[..., None] * local)
    # G_j L = U_0^T Q_j (F_j L): fold the joint frames F_j into the coefficients.
    coef = torch.einsum("jxy,vjy->vjx", joint_frames.to(f64), coef)
    basis = torch.cat([coef.reshape(len(v), -1).T, w.sum(1)[None]])
    return JointBlendRig(basis.to(rest_vertices.dtype).contiguous(), u[0].to(rest_vertices.dtype))
