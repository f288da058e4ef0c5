"""core.body.rotations against scipy.spatial.transform.Rotation (float64 reference)."""

import math

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from core.body import rotations as rot

SHAPES = [(), (7,), (2, 3, 4)]
DTYPES = [torch.float32, torch.float64]
# float32 inputs are compared with a float64 reference computed from the same rounded values.
TOL = {torch.float32: dict(atol=2e-5, rtol=1e-5), torch.float64: dict(atol=1e-10, rtol=1e-10)}


def _n(shape: tuple[int, ...]) -> int:
    return math.prod(shape)


def _random(shape: tuple[int, ...], seed: int) -> Rotation:
    return Rotation.random(_n(shape), random_state=np.random.default_rng(seed))


def _t(array: np.ndarray, shape: tuple[int, ...], dtype: torch.dtype) -> torch.Tensor:
    """numpy (N, *item) -> torch (*shape, *item)."""
    return torch.from_numpy(array).to(dtype).reshape(*shape, *array.shape[1:])


def _flat(tensor: torch.Tensor, item_dims: int) -> np.ndarray:
    """torch (*shape, *item) -> float64 numpy (N, *item)."""
    item = tensor.shape[tensor.dim() - item_dims :]
    return tensor.detach().double().reshape(-1, *item).numpy()


def _close(actual: torch.Tensor, expected: np.ndarray, dtype: torch.dtype) -> None:
    np.testing.assert_allclose(actual.detach().double().numpy(), expected, **TOL[dtype])


def _unit_axes(n: int, seed: int) -> np.ndarray:
    v = np.random.default_rng(seed).normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("shape", SHAPES)
def test_axis_angle_to_matrix_matches_scipy(shape, dtype):
    aa = _t(_random(shape, 0).as_rotvec(), shape, dtype)
    R = rot.axis_angle_to_matrix(aa)
    assert R.shape == (*shape, 3, 3) and R.dtype == dtype
    expected = Rotation.from_rotvec(_flat(aa, 1)).as_matrix().reshape(*shape, 3, 3)
    _close(R, expected, dtype)


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("shape", SHAPES)
def test_matrix_to_axis_angle_matches_scipy(shape, dtype):
    R = _t(_random(shape, 1).as_matrix(), shape, dtype)
    aa = rot.matrix_to_axis_angle(R)
    assert aa.shape == (*shape, 3) and aa.dtype == dtype
    expected = Rotation.from_matrix(_flat(R, 2)).as_rotvec().reshape(*shape, 3)
    _close(aa, expected, dtype)


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("shape", SHAPES)
def test_matrix_to_quaternion_matches_scipy_canonical(shape, dtype):
    R = _t(_random(shape, 2).as_matrix(), shape, dtype)
    q = rot.matrix_to_quaternion(R)
    assert q.shape == (*shape, 4) and q.dtype == dtype
    assert bool((q[..., 3] >= 0).all())
    expected = Rotation.from_matrix(_flat(R, 2)).as_quat(canonical=True).reshape(*shape, 4)
    _close(q, expected, dtype)


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("shape", SHAPES)
def test_quaternion_to_matrix_matches_scipy_and_normalises(shape, dtype):
    q = _t(_random(shape, 3).as_quat(), shape, dtype)
    expected = Rotation.from_quat(_flat(q, 1)).as_matrix().reshape(*shape, 3, 3)
    R = rot.quaternion_to_matrix(q)
    assert R.shape == (*shape, 3, 3) and R.dtype == dtype
    _close(R, expected, dtype)
    # Both a scaled and a negated quaternion are the same rotation.
    _close(rot.quaternion_to_matrix(-3.0 * q), expected, dtype)


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("shape", SHAPES)
def test_axis_angle_to_quaternion_matches_scipy(shape, dtype):
    aa = _t(_random(shape, 4).as_rotvec(), shape, dtype)
    q = rot.axis_angle_to_quaternion(aa)
    assert q.shape == (*shape, 4) and q.dtype == dtype
    expected = Rotation.from_rotvec(_flat(aa, 1)).as_quat(canonical=True).reshape(*shape, 4)
    _close(q, expected, dtype)


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("shape", SHAPES)
def test_quaternion_to_axis_angle_matches_scipy_either_sign(shape, dtype):
    q = _t(_random(shape, 5).as_quat(), shape, dtype)
    expected = Rotation.from_quat(_flat(q, 1)).as_rotvec().reshape(*shape, 3)
    aa = rot.quaternion_to_axis_angle(q)
    assert aa.shape == (*shape, 3) and aa.dtype == dtype
    _close(aa, expected, dtype)
    # The w < 0 half of the double cover must still give the shortest arc.
    _close(rot.quaternion_to_axis_angle(-2.0 * q), expected, dtype)


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("shape", SHAPES)
def test_matrix_to_rot6d_is_first_two_columns(shape, dtype):
    m = _random(shape, 6).as_matrix()
    x = rot.matrix_to_rot6d(_t(m, shape, dtype))
    assert x.shape == (*shape, 6) and x.dtype == dtype
    expected = np.concatenate([m[:, :, 0], m[:, :, 1]], axis=1).reshape(*shape, 6)
    _close(x, expected, dtype)


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("shape", SHAPES)
def test_round_trips(shape, dtype):
    r = _random(shape, 7)
    R = _t(r.as_matrix(), shape, dtype)
    aa = _t(r.as_rotvec(), shape, dtype)
    _close(rot.matrix_to_axis_angle(rot.axis_angle_to_matrix(aa)), aa.double().numpy(), dtype)
    _close(rot.quaternion_to_matrix(rot.matrix_to_quaternion(R)), R.double().numpy(), dtype)
    _close(rot.rot6d_to_matrix(rot.matrix_to_rot6d(R)), R.double().numpy(), dtype)
    q = rot.axis_angle_to_quaternion(aa)
    _close(rot.quaternion_to_axis_angle(q), aa.double().numpy(), dtype)


@pytest.mark.parametrize("dtype", DTYPES)
def test_axis_angle_round_trip_near_zero(dtype):
    angles = np.array([0.0, 1e-9, 1e-7, 1e-6, 1e-5, 1e-3, 1e-1])
    aa64 = _unit_axes(len(angles), 8) * angles[:, None]
    aa = torch.from_numpy(aa64).to(dtype).reshape(1, len(angles), 3)
    back = rot.matrix_to_axis_angle(rot.axis_angle_to_matrix(aa))
    # Relative accuracy must hold even for tiny angles, so no absolute floor beyond roundoff.
    np.testing.assert_allclose(back.double().numpy(), aa.double().numpy(), rtol=1e-5, atol=1e-12)
    expected = Rotation.from_rotvec(_flat(aa, 1)).as_matrix().reshape(1, len(angles), 3, 3)
    _close(rot.axis_angle_to_matrix(aa), expected, dtype)


@pytest.mark.parametrize("dtype", DTYPES)
def test_axis_angle_round_trip_near_pi(dtype):
    deltas = np.array([0.0, 1e-7, 1e-5, 1e-3, 1e-2])
    aa64 = _unit_axes(len(deltas), 9) * (np.pi - deltas)[:, None]
    aa = torch.from_numpy(aa64).to(dtype).reshape(len(deltas), 1, 3)
    R = rot.axis_angle_to_matrix(aa)
    back = rot.matrix_to_axis_angle(R).double().reshape(-1, 3).numpy()
    ref = aa.double().reshape(-1, 3).numpy()
    atol = TOL[dtype]["atol"]
    # Within rounding of pi, aa and -aa are the same rotation, so accept either sign there.
    err = np.minimum(np.abs(back - ref).max(axis=1), np.abs(back + ref).max(axis=1))
    np.testing.assert_array_less(err, atol)
    far_from_pi = deltas >= 1e-3
    np.testing.assert_allclose(back[far_from_pi], ref[far_from_pi], atol=atol)
    assert (np.linalg.norm(back, axis=1) <= np.pi + atol).all()
    expected = Rotation.from_matrix(_flat(R, 2)).magnitude()
    np.testing.assert_allclose(np.linalg.norm(back, axis=1), expected, atol=atol)


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("shape", SHAPES)
def test_rot6d_of_perturbed_matrix_is_a_rotation(shape, dtype):
    gen = torch.Generator().manual_seed(10)
    R = _t(_random(shape, 10).as_matrix(), shape, dtype)
    noisy = rot.matrix_to_rot6d(R) + 0.1 * torch.randn(*shape, 6, generator=gen).to(dtype)
    noisy = noisy * 5.0  # networks do not output unit columns
    out = rot.rot6d_to_matrix(noisy)
    assert out.shape == (*shape, 3, 3) and out.dtype == dtype
    eye = np.broadcast_to(np.eye(3), (*shape, 3, 3))
    _close(out.transpose(-1, -2) @ out, eye, dtype)
    _close(torch.linalg.det(out), np.ones(shape), dtype)
    # Gram-Schmidt keeps the direction of the first column.
    first = noisy[..., :3] / torch.linalg.vector_norm(noisy[..., :3], dim=-1, keepdim=True)
    _close(out[..., :, 0], first.double().numpy(), dtype)


def test_rot6d_to_matrix_gradients():
    gen = torch.Generator().manual_seed(11)
    x = torch.randn(2, 3, 6, generator=gen, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(rot.rot6d_to_matrix, (x,))
    x32 = torch.randn(4, 5, 6, generator=gen, requires_grad=True)
    (rot.rot6d_to_matrix(x32) * torch.randn(4, 5, 3, 3, generator=gen)).sum().backward()
    assert x32.grad is not None and bool(torch.isfinite(x32.grad).all())


def test_rot6d_to_matrix_stays_finite_on_degenerate_input():
    assert bool(torch.isfinite(rot.rot6d_to_matrix(torch.zeros(2, 6))).all())


@pytest.mark.parametrize("dtype", DTYPES)
def test_rotation_z_quarter_turn_maps_x_to_y(dtype):
    R = rot.rotation_z(torch.tensor(math.pi / 2, dtype=dtype))
    assert R.shape == (3, 3) and R.dtype == dtype
    _close(R @ torch.tensor([1.0, 0.0, 0.0], dtype=dtype), np.array([0.0, 1.0, 0.0]), dtype)


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("shape", SHAPES)
def test_rotation_z_matches_scipy(shape, dtype):
    angle = torch.from_numpy(np.random.default_rng(12).uniform(-4, 4, size=shape)).to(dtype)
    R = rot.rotation_z(angle)
    assert R.shape == (*shape, 3, 3) and R.dtype == dtype
    expected = Rotation.from_euler("z", angle.double().reshape(-1, 1).numpy()).as_matrix()
    _close(R, expected.reshape(*shape, 3, 3), dtype)


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("shape", SHAPES)
def test_geodesic_angle_matches_scipy(shape, dtype):
    r1, r2 = _random(shape, 13), _random(shape, 14)
    R1, R2 = _t(r1.as_matrix(), shape, dtype), _t(r2.as_matrix(), shape, dtype)
    angle = rot.geodesic_angle(R1, R2)
    assert angle.shape == shape and angle.dtype == dtype
    rel = Rotation.from_matrix(_flat(R1, 2)).inv() * Rotation.from_matrix(_flat(R2, 2))
    _close(angle, rel.magnitude().reshape(shape), dtype)


@pytest.mark.parametrize("dtype", DTYPES)
def test_geodesic_angle_near_zero_and_pi(dtype):
    angles = np.array([0.0, 1e-6, 1e-3, 1.0, np.pi - 1e-3, np.pi - 1e-6, np.pi])
    aa = torch.from_numpy(_unit_axes(len(angles), 15) * angles[:, None]).to(dtype)
    R1 = _t(_random((len(angles),), 16).as_matrix(), (len(angles),), dtype)
    R2 = R1 @ rot.axis_angle_to_matrix(aa)
    angle = rot.geodesic_angle(R1, R2)
    np.testing.assert_allclose(angle.double().numpy(), angles, atol=TOL[dtype]["atol"])


def test_geodesic_angle_broadcasts_and_has_finite_gradient_at_zero():
    R = rot.axis_angle_to_matrix(torch.randn(5, 3, generator=torch.Generator().manual_seed(17)))
    R = R.requires_grad_()
    angle = rot.geodesic_angle(R, R[0])
    assert angle.shape == (5,)
    assert abs(float(angle[0].detach())) < 1e-6
    angle.sum().backward()
    assert bool(torch.isfinite(R.grad).all())
