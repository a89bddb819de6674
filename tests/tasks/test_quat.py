"""Torch quaternion helpers agree with MuJoCo's own conventions."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import torch

from quadinspect.tasks import quat as Q


def _random_quats(n: int, seed: int = 0) -> torch.Tensor:
    q = torch.randn(n, 4, generator=torch.Generator().manual_seed(seed), dtype=torch.float64)
    return q / q.norm(dim=-1, keepdim=True)


def test_rotate_matches_mujoco_and_inverse_undoes_it():
    q = _random_quats(20)
    v = torch.randn(20, 3, dtype=torch.float64)
    out = Q.quat_rotate(q, v)
    for i in range(20):
        ref = np.zeros(3)
        mujoco.mju_rotVecQuat(ref, v[i].numpy(), q[i].numpy())
        assert np.allclose(out[i].numpy(), ref, atol=1e-10)
    assert torch.allclose(Q.quat_rotate_inv(q, out), v, atol=1e-10)


def test_mul_matches_mujoco():
    a, b = _random_quats(5, 1), _random_quats(5, 2)
    out = Q.quat_mul(a, b)
    for i in range(5):
        ref = np.zeros(4)
        mujoco.mju_mulQuat(ref, a[i].numpy(), b[i].numpy())
        assert np.allclose(out[i].numpy(), ref, atol=1e-12)


def test_yaw_heading_gravity_and_tilt():
    yaw = torch.tensor([0.3, -2.0, 3.0], dtype=torch.float64)
    q = Q.yaw_quat(yaw)
    assert torch.allclose(Q.yaw_of(q), yaw)
    assert torch.allclose(Q.projected_gravity(q), torch.tensor([0.0, 0.0, -1.0], dtype=torch.float64).expand(3, 3))
    roll = torch.tensor([[math.cos(0.25), math.sin(0.25), 0.0, 0.0]], dtype=torch.float64)  # 0.5 rad about x
    assert Q.tilt_angle(roll).item() == pytest_approx(0.5)
    tilted_yawed = Q.quat_mul(Q.yaw_quat(torch.tensor([1.2], dtype=torch.float64)), roll)
    assert Q.yaw_of(Q.heading_quat(tilted_yawed)).item() == pytest_approx(1.2)
    assert Q.quat_angle(roll).item() == pytest_approx(0.5)


def test_rot6d_is_the_first_two_matrix_columns():
    q = _random_quats(4, 3)
    r6 = Q.rot6d(q)
    for i in range(4):
        m = np.zeros(9)
        mujoco.mju_quat2Mat(m, q[i].numpy())
        m = m.reshape(3, 3)
        assert np.allclose(r6[i, :3].numpy(), m[:, 0]) and np.allclose(r6[i, 3:].numpy(), m[:, 1])


def pytest_approx(x: float):
    import pytest

    return pytest.approx(x, abs=1e-9)
