"""Quaternion maths and probability paths of model.paths / model.flow."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torchdiffeq import odeint

from collector.geometry import geodesic_angle, quat_from_axis_angle
from model.paths import (
    body_rotvec,
    check_rot_mode,
    lerp_path,
    prepare_pairs,
    quat_derivative,
    quat_exp,
    quat_log,
    quat_mul,
    quat_slerp,
    velocity_dim,
)


def _rand_quats(n: int, seed: int = 0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    q = torch.randn(n, 4, generator=g, dtype=torch.float64)
    return q / q.norm(dim=1, keepdim=True)


def test_log_exp_round_trip_and_slerp_endpoints():
    q0, q1 = _rand_quats(50, 1), _rand_quats(50, 2)
    back = quat_exp(quat_log(q1))
    assert np.allclose(geodesic_angle(back.numpy(), q1.numpy()), 0, atol=1e-6)
    assert np.allclose(geodesic_angle(quat_slerp(q0, q1, torch.zeros(50)).numpy(), q0.numpy()), 0, atol=1e-6)
    assert np.allclose(geodesic_angle(quat_slerp(q0, q1, torch.ones(50)).numpy(), q1.numpy()), 0, atol=1e-6)
    # halfway point is equidistant and on the geodesic
    mid = quat_slerp(q0, q1, torch.full((50,), 0.5)).numpy()
    full = geodesic_angle(q0.numpy(), q1.numpy())
    assert np.allclose(geodesic_angle(q0.numpy(), mid), full / 2, atol=1e-6)


def test_body_rotvec_maps_q0_to_q1():
    q0, q1 = _rand_quats(30, 3), _rand_quats(30, 4)
    w = body_rotvec(q0, q1)
    assert np.allclose(geodesic_angle(quat_mul(q0, quat_exp(w)).numpy(), q1.numpy()), 0, atol=1e-6)
    assert torch.all(w.norm(dim=1) <= np.pi + 1e-9)  # shortest way


def test_integrating_qdot_follows_the_geodesic():
    q0 = torch.tensor([[1.0, 0, 0, 0]], dtype=torch.float64)
    q1 = torch.from_numpy(quat_from_axis_angle([0, 0, 1], 1.2))[None]
    w = body_rotvec(q0, q1)
    sol = odeint(lambda t, q: quat_derivative(q, w), q0, torch.tensor([0.0, 1.0], dtype=torch.float64),
                 method="dopri5", rtol=1e-9, atol=1e-9)
    assert geodesic_angle(sol[-1, 0].numpy(), q1[0].numpy()) < 1e-6


def test_prepare_pairs_sign_aligns_soft_to_rigid():
    rigid = torch.tensor([[-0.5, 0.5, 0.5, 0.5, 0.1, 0.2, 0.3]])  # w < 0 → canonicalised
    soft = torch.tensor([[-0.5, 0.5, 0.5, 0.5, 0.1, 0.2, 0.35]])
    g0, g1 = prepare_pairs(rigid, soft)
    assert g0[0, 0] > 0
    assert torch.dot(g0[0, :4], g1[0, :4]) > 0.99  # same rotation, same sign: short path
    assert torch.allclose(g1[0, 4:], soft[0, 4:])


def test_lerp_path_is_straight_with_constant_velocity():
    x0, x1 = torch.randn(5, 7), torch.randn(5, 7)
    for t in (0.0, 0.3, 1.0):
        xt, u = lerp_path(x0, x1, torch.full((5,), t))
        assert torch.allclose(xt, x0 + t * (x1 - x0), atol=1e-6)
        assert torch.allclose(u, x1 - x0)
    xa, _ = lerp_path(x0, x1, torch.full((5,), 0.4))
    xb, _ = lerp_path(x0, x1, torch.full((5,), 0.4001))
    assert torch.allclose((xb - xa) / 1e-4, x1 - x0, atol=1e-2)


def test_rot_modes():
    assert velocity_dim("quat_lerp") == 7 and velocity_dim("so3_geodesic") == 6
    with pytest.raises(ValueError, match="rot_mode"):
        check_rot_mode("euler_angles")
