"""Adaptive Dormand–Prince 5(4) — torchdiffeq's ``dopri5``, step for step, with less overhead.

Why a second implementation: for the CFM's small batches (1–20 grasps × 7 numbers) the
network costs ≈ 0.3 ms per evaluation, but ``torchdiffeq.odeint`` spends another ≈ 2 ms
per step on bookkeeping (stage tensors with a trailing stage axis, autograd Functions,
assertions). This solver runs the same algorithm with one ``addmv`` per stage and scalar
step control in Python floats. ``tests/unit/test_model_dopri5.py`` checks it against
torchdiffeq: the same number of function evaluations and the same outputs to float
round-off; ``solver="torchdiffeq"`` in :meth:`model.flow.FlowModel.integrate` runs
torchdiffeq itself.

The algorithm (torchdiffeq 0.2.5, ``RKAdaptiveStepsizeODESolver`` with its defaults):

* Tableau: Dormand–Prince (Shampine's coefficients), FSAL, order 5, error estimate
  ``e = dt Σ_j (b_j − b*_j) k_j`` with the 4th-order embedded weights ``b*``.
* Error ratio ``r = RMS(e / (atol + rtol · max(|y₀|, |y₁|)))`` over *all* elements of the
  state (a batch of grasps shares one step size); accept the step when ``r ≤ 1``.
* Next step ``dt · min(10, max(0.9 r^(−1/5), 0.2))`` (no shrinking below 1 after an
  accepted step; ×10 when r = 0).
* First step (Hairer, Nørsett & Wanner, Sec. II.4), with ``s = atol + rtol |y₀|``:
  ``d₀ = RMS(y₀/s)``, ``d₁ = RMS(f₀/s)``, ``h₀ = 0.01 d₀/d₁`` (1e-6 if either < 1e-5),
  ``d₂ = RMS((f(t₀+h₀, y₀+h₀f₀) − f₀)/s)/h₀``,
  ``h₁ = (0.01 / max(d₁, d₂))^(1/5)`` (or max(1e-6, 1e-3 h₀) if both ≤ 1e-15), ``dt = min(100 h₀, h₁)``.
* Output at the requested times by the 4th-order dense output through y₀, y_mid, y₁ and
  f₀, f₁ of the step that covers each time; steps are not shortened to land on them
  (so the last step may end past the final time, as in torchdiffeq).

Not reproduced: torchdiffeq's one-ulp time perturbation of the stages at the step end
(matters only for a right-hand side discontinuous in t; ours is smooth).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
import torch

_A = (1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0)
_B = (
    (1 / 5,),
    (3 / 40, 9 / 40),
    (44 / 45, -56 / 15, 32 / 9),
    (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729),
    (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656),
    (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84),
)
_C_ERROR = (
    35 / 384 - 1951 / 21600,
    0.0,
    500 / 1113 - 22642 / 50085,
    125 / 192 - 451 / 720,
    -2187 / 6784 - -12231 / 42400,
    11 / 84 - 649 / 6300,
    -1.0 / 60.0,
)
_C_MID = (
    6025192743 / 30085553152 / 2,
    0.0,
    51252292925 / 65400821598 / 2,
    -2691868925 / 45128329728 / 2,
    187940372067 / 1594534317056 / 2,
    -1776094331 / 19743644256 / 2,
    11237099 / 235043384 / 2,
)
ORDER = 5
SAFETY, IFACTOR, DFACTOR = 0.9, 10.0, 0.2


class ODEStepError(RuntimeError):
    """The adaptive solver could not finish (non-finite state, step underflow, too many steps)."""


def _rms(x: torch.Tensor) -> float:
    return float(torch.linalg.vector_norm(x)) / math.sqrt(x.numel())


def solve_dopri5(
    f: Callable[[float, torch.Tensor], torch.Tensor],
    y0: torch.Tensor,
    t_eval: Sequence[float],
    rtol: float = 1e-5,
    atol: float = 1e-5,
    max_steps: int = 10_000,
) -> tuple[torch.Tensor, int]:
    """Integrate dy/dt = f(t, y) from ``t_eval[0]``; → (y at each of ``t_eval`` (T, *y0.shape), NFE).

    ``t_eval`` must be strictly increasing. ``f`` receives ``t`` as a Python float and
    must return a tensor shaped like ``y0``. Runs without autograd.
    """
    ts = [float(t) for t in t_eval]
    if len(ts) < 2 or any(b <= a for a, b in zip(ts, ts[1:], strict=False)):
        raise ValueError(f"t_eval: need ≥ 2 strictly increasing times, got {ts}")
    with torch.no_grad():
        return _solve(f, y0, ts, float(rtol), float(atol), int(max_steps))


def _solve(f, y0: torch.Tensor, ts: list[float], rtol: float, atol: float, max_steps: int):
    dtype = y0.dtype
    shape = y0.shape
    n = y0.numel()
    b_rows = [torch.tensor(b, dtype=dtype) for b in _B]
    c_err = torch.tensor(_C_ERROR, dtype=dtype)
    # rows: y₀ (start of the step), y₁ (its end), k₀ … k₆ (stage derivatives)
    buf = torch.empty(9, n, dtype=dtype)
    y, y1, k = buf[0], buf[1], buf[2:]
    nfe = 0

    def rhs(t: float, y_flat: torch.Tensor) -> torch.Tensor:
        nonlocal nfe
        nfe += 1
        return f(t, y_flat.view(shape)).reshape(n)

    t0 = ts[0]
    y.copy_(y0.reshape(n))
    if not bool(torch.isfinite(y).all()):
        raise ValueError("y0: contains NaN or inf")
    k[0] = rhs(t0, y)
    if not bool(torch.isfinite(k[0]).all()):
        raise ODEStepError(f"dopri5: the right-hand side is not finite at t = {t0:.6g}")

    # --- first step (Hairer II.4), in the state's dtype like torchdiffeq
    scale = torch.abs(y).mul_(rtol).add_(atol)
    d0, d1 = _rms(y / scale), _rms(k[0] / scale)
    h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    h0 = float(torch.tensor(h0, dtype=dtype))
    f1 = rhs(t0 + h0, y + h0 * k[0])
    d2 = _rms((f1 - k[0]) / scale) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1.0 / ORDER)
    dt = min(100 * h0, h1)

    out = torch.empty(len(ts), n, dtype=dtype)
    out[0] = y
    i_out = 1
    steps = 0
    while i_out < len(ts):
        if steps >= max_steps:
            raise ODEStepError(f"dopri5: more than {max_steps} steps (rtol {rtol}, atol {atol})")
        steps += 1
        if not math.isfinite(dt) or t0 + dt <= t0:
            raise ODEStepError(f"dopri5: step size underflow at t = {t0:.6g} (dt = {dt:.3g})")
        t1 = t0 + dt
        for s in range(6):
            torch.addmv(y, k[: s + 1].t(), b_rows[s], alpha=dt, out=y1)
            k[s + 1] = rhs(t1 if _A[s] == 1.0 else t0 + _A[s] * dt, y1)
        # y1 now holds the 6th stage input = the 5th-order solution (FSAL: k₆ = f(t₁, y₁))
        err = torch.mv(k.t(), c_err).mul_(dt)
        tol = torch.maximum(y.abs(), y1.abs()).mul_(rtol).add_(atol)
        ratio = _rms(err.div_(tol))
        if not math.isfinite(ratio):
            raise ODEStepError(f"dopri5: non-finite state or error estimate at t = {t0:.6g}")
        if ratio <= 1.0:
            j = i_out
            while j < len(ts) and ts[j] <= t1:
                j += 1
            if j > i_out:
                xs = [(ts[i] - t0) / (t1 - t0) for i in range(i_out, j)]
                torch.mm(_dense_output_matrix(xs, dt, dtype), buf, out=out[i_out:j])
                i_out = j
            t0 = t1
            y.copy_(y1)
            k[0] = k[6]
        dt = dt * _step_factor(ratio)
    return out.view(len(ts), *shape), nfe


def _step_factor(ratio: float) -> float:
    if ratio == 0.0:
        return IFACTOR
    dfactor = 1.0 if ratio < 1.0 else DFACTOR
    return min(IFACTOR, max(SAFETY / ratio ** (1.0 / ORDER), dfactor))


def _dense_output_matrix(xs: list[float], dt: float, dtype: torch.dtype) -> torch.Tensor:
    """(m, 9) weights W with y(t₀ + x·dt) = W @ [y₀, y₁, k₀ … k₆] at each x in ``xs``.

    torchdiffeq's 4th-order interpolant p(x) = e + d x + c x² + b x³ + a x⁴ through
    y₀, y₁, y_mid = y₀ + dt Σ c_mid,j k_j and the slopes dt·k₀, dt·k₆::

        a = 2dt(k₆ − k₀) − 8(y₁ + y₀) + 16 y_mid     b = dt(5k₀ − 3k₆) + 18y₀ + 14y₁ − 32 y_mid
        c = dt(k₆ − 4k₀) − 11y₀ − 5y₁ + 16 y_mid     d = dt k₀,   e = y₀

    Every coefficient is linear in (y₀, y₁, k), so the rows are plain numbers.
    """
    x = np.asarray(xs, dtype=np.float64)[:, None]
    p = np.hstack([np.ones_like(x), x, x**2, x**3, x**4])  # (m, 5) for [e, d, c, b, a]
    mid = np.zeros(9)
    mid[0] = 1.0
    mid[2:] = dt * np.asarray(_C_MID)
    y0, y1, k0, k6 = (np.eye(9)[i] for i in (0, 1, 2, 8))
    e = y0
    d = dt * k0
    c = dt * (k6 - 4 * k0) - 11 * y0 - 5 * y1 + 16 * mid
    b = dt * (5 * k0 - 3 * k6) + 18 * y0 + 14 * y1 - 32 * mid
    a = 2 * dt * (k6 - k0) - 8 * (y1 + y0) + 16 * mid
    w = p @ np.stack([e, d, c, b, a])
    return torch.from_numpy(w).to(dtype)
