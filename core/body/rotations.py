"""Batched rotation conversions in torch.

Every function takes torch tensors only (no numpy arrays, no Python floats), accepts any
leading batch shape, works in float32 and float64, keeps the input's dtype and device, and is
differentiable wherever the underlying map is.

Conventions:
  * Rotation matrices act on column vectors: ``v' = R @ v``.
  * Axis-angle vectors are ``angle * unit_axis`` with ``angle`` in ``[0, pi]``.
  * Quaternions are ``(x, y, z, w)``, scalar last, as in ``roma`` and
    ``scipy.spatial.transform.Rotation``. ``matrix_to_quaternion`` returns the ``w >= 0``
    representative of ``+-q``.
  * 6D is Zhou et al. (CVPR 2019): the first two matrix columns, column 0 then column 1.
"""

import roma
import torch

__all__ = [
    "axis_angle_to_matrix",
    "matrix_to_axis_angle",
    "matrix_to_quaternion",
    "quaternion_to_matrix",
    "axis_angle_to_quaternion",
    "quaternion_to_axis_angle",
    "matrix_to_rot6d",
    "rot6d_to_matrix",
    "rotation_z",
    "geodesic_angle",
]

# Same floor as torch.nn.functional.normalize: keeps a degenerate 6D input finite instead of NaN.
_GRAM_SCHMIDT_EPS = 1e-12


def axis_angle_to_matrix(aa: torch.Tensor) -> torch.Tensor:
    """(..., 3) axis-angle -> (..., 3, 3) rotation matrix (Rodrigues)."""
    return roma.rotvec_to_rotmat(aa)


def matrix_to_axis_angle(R: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) rotation matrix -> (..., 3) axis-angle, angle in [0, pi].

    Goes through the quaternion (Markley's method + atan2) rather than acos of the trace, which
    loses precision near 0 and near pi. At exactly pi the sign of the axis is arbitrary.
    """
    return roma.rotmat_to_rotvec(R)


def matrix_to_quaternion(R: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) rotation matrix -> (..., 4) unit quaternion, xyzw, with w >= 0."""
    q = roma.rotmat_to_unitquat(R)
    # q and -q are the same rotation; fixing the hemisphere makes the output deterministic.
    return torch.where(q[..., 3:] < 0, -q, q)


def quaternion_to_matrix(q: torch.Tensor) -> torch.Tensor:
    """(..., 4) xyzw quaternion, any non-zero norm -> (..., 3, 3) rotation matrix."""
    # Normalising lets raw network outputs through; roma assumes unit norm.
    return roma.unitquat_to_rotmat(roma.quat_normalize(q))


def axis_angle_to_quaternion(aa: torch.Tensor) -> torch.Tensor:
    """(..., 3) axis-angle -> (..., 4) unit quaternion, xyzw (w >= 0 for angles <= pi)."""
    return roma.rotvec_to_unitquat(aa)


def quaternion_to_axis_angle(q: torch.Tensor) -> torch.Tensor:
    """(..., 4) xyzw quaternion, any non-zero norm -> (..., 3) axis-angle, angle in [0, pi]."""
    return roma.unitquat_to_rotvec(roma.quat_normalize(q), shortest_arc=True)


def matrix_to_rot6d(R: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) rotation matrix -> (..., 6) = [column 0, column 1]."""
    return torch.cat((R[..., :, 0], R[..., :, 1]), dim=-1)


def rot6d_to_matrix(x: torch.Tensor) -> torch.Tensor:
    """(..., 6) 6D representation, not necessarily orthonormal -> (..., 3, 3) rotation matrix.

    Gram-Schmidt: column 0 is the normalised first 3-vector, column 1 the second one made
    orthogonal to it and normalised, column 2 their cross product (so det = +1). Only scale and
    skew are removed; collinear halves have no well-defined answer.
    """
    columns = torch.stack((x[..., :3], x[..., 3:6]), dim=-1)
    return roma.special_gramschmidt(columns, epsilon=_GRAM_SCHMIDT_EPS)


def rotation_z(angle: torch.Tensor) -> torch.Tensor:
    """(...) angle in radians -> (..., 3, 3) right-handed rotation about the world Z axis."""
    c, s = torch.cos(angle), torch.sin(angle)
    zero, one = torch.zeros_like(angle), torch.ones_like(angle)
    rows = (c, -s, zero, s, c, zero, zero, zero, one)
    return torch.stack(rows, dim=-1).unflatten(-1, (3, 3))


def geodesic_angle(R1: torch.Tensor, R2: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) x (..., 3, 3), broadcast -> (...) angle in [0, pi] of R1^T R2, in radians.

    atan2(sin, cos) instead of acos(trace) or roma's asin(Frobenius): both of those are
    ill-conditioned at one end of [0, pi], while atan2 is accurate at both.
    """
    R = R1.transpose(-1, -2) @ R2
    # The skew part of R is sin(angle) * [axis]_x, its trace part 1 + 2 cos(angle).
    skew = torch.stack(
        (R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]),
        dim=-1,
    )
    sin = 0.5 * torch.linalg.vector_norm(skew, dim=-1)
    cos = 0.5 * (R.diagonal(dim1=-2, dim2=-1).sum(-1) - 1.0)
    return torch.atan2(sin, cos)
