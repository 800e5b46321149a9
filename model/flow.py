"""The conditional flow: velocity network + statistics + rotation mode, for training and ODE solves.

Coordinates (see :mod:`model.paths`): poses are standardised per dimension,
``x = (G − μ_G)/σ_G`` with μ, σ over the training rigid and (sign-aligned) soft poses;
conditions (AE latents) likewise ``ĉ = (c − μ_c)/σ_c``.

Training target at a uniform t ∈ [0, 1] (σ = 0, the given pair):

* ``quat_lerp``:    input x_t = (1−t)x₀ + t x₁, target u = x₁ − x₀.
* ``so3_geodesic``: input [σ-standardised q_t = q₀⊗exp(tω), (1−t)p̂₀ + t p̂₁],
  target [(ω − μ_ω)/σ_ω, p̂₁ − p̂₀].

Inference integrates dx/dt = v_θ(x, t, ĉ) from the rigid pose at t = 0 to t = 1 in eval
mode — ``dopri5`` (rtol = atol = 1e-5 by default; torchdiffeq's algorithm, run by
:mod:`model.dopri5` or by torchdiffeq itself) or fixed-step Euler — and
renormalises the quaternion (canonical sign w ≥ 0) at every returned point.
"""

from __future__ import annotations

import torch
from torchdiffeq import odeint

from model.dopri5 import solve_dopri5
from model.normalization import Standardizer
from model.paths import (
    body_rotvec,
    check_rot_mode,
    lerp_path,
    prepare_pairs,
    quat_canonical,
    quat_derivative,
    quat_exp,
    quat_mul,
    quat_normalize,
)
from model.velocity import VelocityField

METHODS = ("dopri5", "euler")
SOLVERS = ("builtin", "torchdiffeq")


class FlowModel:
    """A trained (or training) CFM: ``net`` + ``pose_stats`` + ``cond_stats`` (+ ``omega_stats``)."""

    def __init__(
        self,
        net: VelocityField,
        rot_mode: str,
        pose_stats: Standardizer,
        cond_stats: Standardizer,
        omega_stats: Standardizer | None = None,
    ) -> None:
        self.net = net
        self.rot_mode = check_rot_mode(rot_mode)
        self.pose_stats = pose_stats
        self.cond_stats = cond_stats
        if self.rot_mode == "so3_geodesic" and omega_stats is None:
            raise ValueError("omega_stats: required for rot_mode 'so3_geodesic'")
        self.omega_stats = omega_stats
        self._fast: torch.nn.Module | None = None

    def freeze(self) -> FlowModel:
        """Use a BatchNorm-folded copy of the network for ODE solves (call after training)."""
        from model.velocity import fuse_for_inference

        self.net.eval()
        self._fast = fuse_for_inference(self.net)
        return self

    # ------------------------------------------------------------------ training data
    def training_tensors(self, rigid: torch.Tensor, soft: torch.Tensor) -> dict[str, torch.Tensor]:
        """Precompute everything a training step needs from raw (N, 7) pairs."""
        g0, g1 = prepare_pairs(rigid, soft)
        x0, x1 = self.pose_stats.forward(g0), self.pose_stats.forward(g1)
        out = {"x0": x0, "x1": x1, "g0": g0}
        if self.rot_mode == "so3_geodesic":
            omega = body_rotvec(g0[:, :4], g1[:, :4])
            out["omega"] = omega
            out["u_rot"] = self.omega_stats.forward(omega)
        return out

    def sample_path(self, data: dict[str, torch.Tensor], idx: torch.Tensor | None, t: torch.Tensor):
        """(x_t, u) for pairs ``idx`` (None: all, in stored order) at times ``t`` (B,)."""
        d = data if idx is None else {k: v[idx] for k, v in data.items()}
        x0, x1 = d["x0"], d["x1"]
        if self.rot_mode == "quat_lerp":
            return lerp_path(x0, x1, t)
        xp, up = lerp_path(x0[:, 4:], x1[:, 4:], t)
        qt = quat_mul(d["g0"][:, :4], quat_exp(t.unsqueeze(1) * d["omega"]))
        xq = (qt - self.pose_stats.mean[:4]) / self.pose_stats.std[:4]
        return torch.cat([xq, xp], 1), torch.cat([d["u_rot"], up], 1)

    # ------------------------------------------------------------------ inference
    def _rhs(self, c_hat: torch.Tensor):
        """dx/dt as ``f(t, x)`` (t a float or a 0-d tensor) for the conditions ``c_hat``."""
        if self._fast is not None and hasattr(self._fast, "bind"):
            v = self._fast.bind(c_hat)
        else:
            net = self.net

            def v(t, x):
                return net(x, t, c_hat)

        if self.rot_mode == "quat_lerp":
            return v
        mq, sq = self.pose_stats.mean[:4], self.pose_stats.std[:4]

        def f_so3(t, y):
            q = y[:, :4]
            xin = torch.cat([(quat_normalize(q) - mq) / sq, y[:, 4:]], 1)
            out = v(t, xin)
            omega = self.omega_stats.inverse(out[:, :3])
            return torch.cat([quat_derivative(q, omega), out[:, 3:]], 1)

        return f_so3

    def _to_state(self, g0: torch.Tensor) -> torch.Tensor:
        if self.rot_mode == "quat_lerp":
            return self.pose_stats.forward(g0)
        return torch.cat([g0[:, :4], self.pose_stats.forward(g0)[:, 4:]], 1)

    def _from_state(self, y: torch.Tensor) -> torch.Tensor:
        if self.rot_mode == "quat_lerp":
            g = self.pose_stats.inverse(y)
            q = g[..., :4]
        else:
            q = y[..., :4]
            g = self.pose_stats.inverse(y)
        q = quat_canonical(quat_normalize(q))
        return torch.cat([q, g[..., 4:]], -1)

    @torch.no_grad()
    def integrate(
        self,
        rigid: torch.Tensor,
        latents: torch.Tensor,
        method: str = "dopri5",
        steps: int = 10,
        rtol: float = 1e-5,
        atol: float = 1e-5,
        n_points: int = 21,
        solver: str = "builtin",
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Rigid poses (B, 7) + raw latents (B, D) → (final (B, 7), trajectory (T, B, 7)).

        ``method="dopri5"``: adaptive Dormand–Prince, trajectory sampled at ``n_points``
        evenly spaced t; ``solver="builtin"`` (:mod:`model.dopri5`, the default: torchdiffeq's
        algorithm with less per-step overhead) or ``"torchdiffeq"`` (``torchdiffeq.odeint``).
        ``method="euler"``: ``steps`` fixed steps, trajectory = the ``steps + 1`` visited states.
        """
        if method not in METHODS:
            raise ValueError(f"method: unknown ODE method {method!r}; use one of {', '.join(METHODS)}")
        if solver not in SOLVERS:
            raise ValueError(f"solver: unknown dopri5 solver {solver!r}; use one of {', '.join(SOLVERS)}")
        if self.net.training:  # Module.eval() walks every submodule (≈ 0.3 ms): only on a switch
            self.net.eval()
        g0 = torch.cat([quat_canonical(rigid[:, :4]), rigid[:, 4:]], 1).float()
        c_hat = self.cond_stats.forward(latents.float())
        f = self._rhs(c_hat)
        y = self._to_state(g0)
        if method == "euler":
            if int(steps) < 1:
                raise ValueError(f"steps: Euler needs ≥ 1 step, got {steps}")
            n = int(steps)
            dt = 1.0 / n
            ys = [y]
            for k in range(n):
                y = y + dt * f(k * dt, y)
                ys.append(y)
            traj = torch.stack(ys, 0)
        elif solver == "builtin":
            ts = torch.linspace(0.0, 1.0, max(2, int(n_points)))
            traj, _ = solve_dopri5(f, y, ts.tolist(), rtol=rtol, atol=atol)
        else:
            ts = torch.linspace(0.0, 1.0, max(2, int(n_points)))
            traj = odeint(f, y, ts, method="dopri5", rtol=rtol, atol=atol)
        poses = self._from_state(traj)
        return poses[-1], poses
