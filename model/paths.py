"""Probability paths between paired grasps (σ = 0) and the quaternion maths they need.

A grasp is ``G = [qw, qx, qy, qz, tx, ty, tz]`` (camera frame, wxyz). Training uses the
*given* pairs (G₀ = rigid, G₁ = soft); nothing is re-paired.

Two rotation modes (``rot_mode``):

``quat_lerp`` (the paper)
    The soft quaternion is first sign-aligned to the rigid one (⟨q₁, q₀⟩ ≥ 0, otherwise
    the line passes near the zero quaternion). In standardised coordinates
    ``x = (G − μ)/σ`` the path is the straight line ``x_t = (1 − t)x₀ + t x₁`` with the
    constant target velocity ``u = x₁ − x₀`` (7-D). At the end of an integration the
    quaternion is renormalised.

``so3_geodesic``
    Rotation follows the geodesic (slerp) ``q_t = q₀ ⊗ exp(t ω)`` with the constant
    body-frame rotation vector ``ω = log(q₀* ⊗ q₁)``; position is the straight line of
    ``quat_lerp``. The velocity is 6-D: ``[(ω − μ_ω)/σ_ω, p₁ − p₀]`` (position part in
    standardised units) and the state is integrated with ``q̇ = ½ q ⊗ (0, ω)``.

All functions here are batched torch operations over a leading axis.
"""

from __future__ import annotations

from typing import Literal

import torch

RotMode = Literal["quat_lerp", "so3_geodesic"]
ROT_MODES: tuple[str, ...] = ("quat_lerp", "so3_geodesic")


def check_rot_mode(mode: str) -> str:
    """Return ``mode`` or raise ``ValueError`` naming the allowed values."""
    if mode not in ROT_MODES:
        raise ValueError(f"rot_mode: unknown mode {mode!r}; use one of {', '.join(ROT_MODES)}")
    return mode


def velocity_dim(mode: str) -> int:
    """7 for ``quat_lerp`` (R⁷ velocity), 6 for ``so3_geodesic`` (ω and ṗ)."""
    return 7 if check_rot_mode(mode) == "quat_lerp" else 6


# --------------------------------------------------------------------------- quaternions


def quat_mul(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Hamilton product a ⊗ b of wxyz quaternions, shape (..., 4)."""
    aw, ax, ay, az = a.unbind(-1)
    bw, bx, by, bz = b.unbind(-1)
    return torch.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        dim=-1,
    )


def quat_conj(q: torch.Tensor) -> torch.Tensor:
    """(w, −x, −y, −z)."""
    return q * q.new_tensor([1.0, -1.0, -1.0, -1.0])


def quat_canonical(q: torch.Tensor) -> torch.Tensor:
    """q or −q with w ≥ 0."""
    return torch.where(q[..., :1] < 0, -q, q)


def quat_align(target: torch.Tensor, source: torch.Tensor) -> torch.Tensor:
    """±target with ⟨±target, source⟩ ≥ 0 (q ≡ −q)."""
    sign = torch.where((target * source).sum(-1, keepdim=True) < 0, -1.0, 1.0)
    return target * sign


def quat_normalize(q: torch.Tensor) -> torch.Tensor:
    """q / |q| (guarded against zero)."""
    return q / q.norm(dim=-1, keepdim=True).clamp_min(1e-12)


def quat_log(q: torch.Tensor) -> torch.Tensor:
    """Rotation vector ω = θ·â of a unit quaternion (shortest: q made w ≥ 0 first)."""
    q = quat_canonical(q)
    w = q[..., :1].clamp(-1.0, 1.0)
    v = q[..., 1:]
    s = v.norm(dim=-1, keepdim=True)
    angle = 2.0 * torch.atan2(s, w)
    scale = torch.where(s > 1e-9, angle / s.clamp_min(1e-9), torch.full_like(s, 2.0))
    return v * scale


def quat_exp(omega: torch.Tensor) -> torch.Tensor:
    """exp(ω) = (cos |ω|/2, sin(|ω|/2) ω/|ω|)."""
    th = omega.norm(dim=-1, keepdim=True)
    half = 0.5 * th
    k = torch.where(th > 1e-9, torch.sin(half) / th.clamp_min(1e-9), torch.full_like(th, 0.5))
    return torch.cat([torch.cos(half), omega * k], dim=-1)


def quat_slerp(q0: torch.Tensor, q1: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    """q₀ ⊗ exp(t · log(q₀* ⊗ q₁)); ``t`` has shape (...,) or (..., 1)."""
    if t.dim() == q0.dim() - 1:
        t = t.unsqueeze(-1)
    omega = quat_log(quat_mul(quat_conj(q0), quat_align(q1, q0)))
    return quat_mul(q0, quat_exp(t * omega))


def body_rotvec(q0: torch.Tensor, q1: torch.Tensor) -> torch.Tensor:
    """Constant body-frame angular velocity of the slerp path: ω = log(q₀* ⊗ q₁)."""
    return quat_log(quat_mul(quat_conj(q0), quat_align(q1, q0)))


def quat_derivative(q: torch.Tensor, omega_body: torch.Tensor) -> torch.Tensor:
    """q̇ = ½ q ⊗ (0, ω) for a body-frame angular velocity ω."""
    zero = torch.zeros_like(omega_body[..., :1])
    return 0.5 * quat_mul(q, torch.cat([zero, omega_body], dim=-1))


def prepare_pairs(rigid: torch.Tensor, soft: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Canonical rigid (w ≥ 0) and the soft quaternion sign-aligned to it, both (N, 7)."""
    q0 = quat_canonical(rigid[:, :4])
    q1 = quat_align(soft[:, :4], q0)
    return torch.cat([q0, rigid[:, 4:]], 1), torch.cat([q1, soft[:, 4:]], 1)


# --------------------------------------------------------------------------- paths


def lerp_path(x0: torch.Tensor, x1: torch.Tensor, t: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Straight path in standardised coordinates: x_t = (1 − t)x₀ + t x₁ = x₀ + t u, u = x₁ − x₀.

    ``t`` has shape (N,) or (N, 1). Returns (x_t, u), both (N, 7).
    """
    if t.dim() == 1:
        t = t.unsqueeze(1)
    u = x1 - x0
    return torch.addcmul(x0, t, u), u
