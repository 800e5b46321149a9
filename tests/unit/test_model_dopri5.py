"""The built-in dopri5 (model.dopri5) against torchdiffeq and against exact solutions."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from torchdiffeq import odeint

from model.dopri5 import ODEStepError, solve_dopri5
from model.velocity import VelocityField, fuse_for_inference


def _counted(f):
    calls = [0]

    def g(t, y):
        calls[0] += 1
        return f(t, y)

    return g, calls


def _random_field(seed: int, dtype: torch.dtype = torch.float32) -> tuple[torch.nn.Module, torch.Tensor]:
    torch.manual_seed(seed)
    net = VelocityField().to(dtype)
    with torch.no_grad():
        for m in net.modules():
            if isinstance(m, torch.nn.BatchNorm1d):
                m.running_mean.normal_()
                m.running_var.uniform_(0.5, 2.0)
                m.weight.uniform_(0.5, 1.5)
    return fuse_for_inference(net.eval()), torch.randn(20, 128, dtype=dtype)


def test_linear_system_matches_the_exact_solution():
    a = torch.tensor([[-1.0, 2.0], [-2.0, -1.0]], dtype=torch.float64)
    y0 = torch.tensor([[1.0, 0.5], [0.0, -1.0]], dtype=torch.float64)  # two states, one batch
    ts = np.linspace(0.0, 2.0, 9)
    ys, nfe = solve_dopri5(lambda t, y: y @ a.T, y0, ts, rtol=1e-8, atol=1e-8)
    exact = torch.stack([y0 @ torch.linalg.matrix_exp(a * t).T for t in ts])
    torch.testing.assert_close(ys, exact, rtol=1e-6, atol=1e-7)
    assert nfe > 6


@pytest.mark.parametrize("batch", [1, 20])
@pytest.mark.parametrize("n_points", [2, 21])
@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("dtype", [torch.float64, torch.float32], ids=["f64", "f32"])
def test_same_steps_and_outputs_as_torchdiffeq_on_the_velocity_network(batch, n_points, seed, dtype):
    field, c = _random_field(seed, dtype)
    f = field.bind(c[:batch])
    x0 = torch.randn(batch, 7, generator=torch.Generator().manual_seed(seed), dtype=dtype)
    ts = torch.linspace(0.0, 1.0, n_points)
    g, calls = _counted(f)
    with torch.no_grad():
        ref = odeint(g, x0, ts, method="dopri5", rtol=1e-5, atol=1e-5)
    ours, nfe = solve_dopri5(f, x0, ts.tolist(), rtol=1e-5, atol=1e-5)
    assert nfe == calls[0]
    if dtype == torch.float64:
        # the same algorithm: equal to round-off
        torch.testing.assert_close(ours, ref, rtol=1e-10, atol=1e-12)
    else:
        # float32: the stages are combined in another order (one addmv vs torchdiffeq's
        # stage tensor), and over ~10 steps the round-off grows to a few 1e-6 on some CPUs
        # (AVX-512 MKL); still well inside the solver's own tolerance (atol = 1e-5)
        torch.testing.assert_close(ours, ref, rtol=1e-4, atol=1e-5)


def test_rejected_steps_are_retried_like_torchdiffeq():
    # a fast oscillation with a first step that is far too large for it
    def f(t, y):
        return torch.stack([y[:, 1], -400.0 * y[:, 0]], 1) * (1.0 + math.sin(5 * t))

    y0 = torch.tensor([[1.0, 0.0], [0.3, 2.0]])
    ts = torch.linspace(0.0, 1.0, 5)
    g, calls = _counted(f)
    ref = odeint(g, y0, ts, method="dopri5", rtol=1e-6, atol=1e-6)
    ours, nfe = solve_dopri5(f, y0, ts.tolist(), rtol=1e-6, atol=1e-6)
    # over ~100 steps float round-off (float64 vs float32 step sizes) may flip an
    # accept/reject decision near r = 1, so the counts agree to within a few steps
    assert calls[0] > 100 and abs(nfe - calls[0]) <= 0.03 * calls[0], (nfe, calls[0])
    torch.testing.assert_close(ours, ref, rtol=1e-4, atol=1e-5)


def test_bad_times_non_finite_states_and_step_limits_raise_clear_errors():
    f = lambda t, y: -y  # noqa: E731
    y0 = torch.ones(2, 3)
    with pytest.raises(ValueError, match="t_eval: need ≥ 2 strictly increasing"):
        solve_dopri5(f, y0, [0.0, 0.0])
    with pytest.raises(ValueError, match="t_eval"):
        solve_dopri5(f, y0, [1.0])
    with pytest.raises(ODEStepError, match="right-hand side is not finite at t = 0"):
        solve_dopri5(lambda t, y: y * float("nan"), y0, [0.0, 1.0])
    with pytest.raises(ODEStepError, match="non-finite state or error estimate"):
        solve_dopri5(lambda t, y: y * (float("inf") if t > 0.5 else 1.0), y0, [0.0, 1.0])
    with pytest.raises(ValueError, match="y0: contains NaN"):
        solve_dopri5(f, torch.full((2, 3), float("nan")), [0.0, 1.0])
    with pytest.raises(ODEStepError, match="more than 3 steps"):
        solve_dopri5(lambda t, y: torch.stack([y[:, 1], -1e4 * y[:, 0]], 1), torch.ones(1, 2), [0.0, 10.0],
                     max_steps=3)


def test_bound_rhs_equals_the_module_forward_and_layernorm_falls_back():
    field, c = _random_field(3)
    x = torch.randn(20, 7)
    with torch.no_grad():
        for t in (0.0, 0.37, 1.0):
            torch.testing.assert_close(field.bind(c)(t, x), field(x, t, c), rtol=1e-5, atol=1e-6)
    from model.velocity import MLPArchitecture

    ln = fuse_for_inference(VelocityField(MLPArchitecture(norm="layer")).eval())
    with torch.no_grad():
        torch.testing.assert_close(ln.bind(c)(torch.tensor(0.5), x), ln(x, 0.5, c))
