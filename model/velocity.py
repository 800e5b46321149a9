"""The CFM velocity field v_θ(G(t), t, c) and the direct-Δ baseline network (DESIGN §5).

MLP over the concatenation ``[G(t) (7, standardised), t (1), c (cond_dim, standardised)]``
with hidden sizes 128-256-256-128; each hidden layer is Linear → Norm → activation,
SiLU for all but the **last hidden layer, which uses ReLU** (the paper's "final ReLU");
the head is a plain Linear, so velocities can be negative. ``norm`` is ``"batch"``
(BatchNorm1d, the paper), ``"layer"`` (LayerNorm) or ``"none"``.

BatchNorm in train mode needs more than one sample per batch (and couples the samples of
a batch); training guards against batches of one and inference always runs in eval mode.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass

import torch
from torch import nn

NORMS = ("batch", "layer", "none")


@dataclass(frozen=True)
class MLPArchitecture:
    state_dim: int = 7
    cond_dim: int = 128
    out_dim: int = 7
    hidden: tuple[int, ...] = (128, 256, 256, 128)
    norm: str = "batch"
    time_input: bool = True

    def to_dict(self) -> dict:
        d = asdict(self)
        d["hidden"] = list(self.hidden)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> MLPArchitecture:
        d = dict(d)
        d["hidden"] = tuple(int(h) for h in d["hidden"])
        return cls(**d)


def _norm(kind: str, dim: int) -> nn.Module:
    if kind == "batch":
        return nn.BatchNorm1d(dim)
    if kind == "layer":
        return nn.LayerNorm(dim)
    if kind == "none":
        return nn.Identity()
    raise ValueError(f"norm: unknown norm layer {kind!r}; use one of {', '.join(NORMS)}")


class VelocityField(nn.Module):
    """``forward(x, t, c)``: x (B, state_dim), t (B,) / (B, 1) / scalar, c (B, cond_dim) → (B, out_dim).

    With ``time_input=False`` (the direct-Δ regressor) ``t`` is ignored.
    """

    def __init__(self, arch: MLPArchitecture | None = None) -> None:
        super().__init__()
        self.arch = arch or MLPArchitecture()
        a = self.arch
        if not a.hidden:
            raise ValueError("hidden: need at least one hidden layer")
        layers: list[nn.Module] = []
        d = a.state_dim + (1 if a.time_input else 0) + a.cond_dim
        for i, h in enumerate(a.hidden):
            last = i == len(a.hidden) - 1
            layers += [nn.Linear(d, h), _norm(a.norm, h), nn.ReLU() if last else nn.SiLU()]
            d = h
        self.body = nn.Sequential(*layers)
        self.head = nn.Linear(d, a.out_dim)

    def forward(self, x: torch.Tensor, t: torch.Tensor | float | None, c: torch.Tensor) -> torch.Tensor:
        if self.training and self.arch.norm == "batch" and x.shape[0] < 2:
            raise ValueError("BatchNorm in training mode needs a batch of ≥ 2 samples (got 1)")
        parts: Sequence[torch.Tensor]
        if self.arch.time_input:
            if not torch.is_tensor(t):
                t = torch.tensor(float(t))
            t = t.to(x.dtype)
            if t.dim() == 0:
                t = t.expand(x.shape[0])
            parts = (x, t.reshape(-1, 1), c)
        else:
            parts = (x, c)
        return self.head(self.body(torch.cat(parts, dim=1)))


class _FusedField(nn.Module):
    """Inference copy of a VelocityField with eval-mode BatchNorm folded into the Linears."""

    def __init__(self, body: nn.Sequential, head: nn.Linear, time_input: bool) -> None:
        super().__init__()
        self.body, self.head, self.time_input = body, head, time_input

    def forward(self, x: torch.Tensor, t, c: torch.Tensor) -> torch.Tensor:
        if self.time_input:
            if not torch.is_tensor(t):
                t = torch.tensor(float(t))
            t = t.to(x.dtype)
            if t.dim() == 0:
                t = t.expand(x.shape[0])
            return self.head(self.body(torch.cat((x, t.reshape(-1, 1), c), dim=1)))
        return self.head(self.body(torch.cat((x, c), dim=1)))


@torch.no_grad()
def fuse_for_inference(net: VelocityField) -> nn.Module:
    """An eval-only copy with each Linear → BatchNorm pair folded into one Linear.

    BN(Wx + b) = s ⊙ (Wx + b − μ) + β with s = γ / √(σ² + ε), so W' = diag(s) W and
    b' = s ⊙ (b − μ) + β. Halves the layers an ODE step runs through; same outputs as
    ``net.eval()`` to float round-off. Other norm layers are copied unchanged.
    """
    import copy

    src = copy.deepcopy(net).eval()
    mods = list(src.body)
    out: list[nn.Module] = []
    i = 0
    while i < len(mods):
        m = mods[i]
        if isinstance(m, nn.Linear) and i + 1 < len(mods) and isinstance(mods[i + 1], nn.BatchNorm1d):
            bn = mods[i + 1]
            s = bn.weight / torch.sqrt(bn.running_var + bn.eps)
            lin = nn.Linear(m.in_features, m.out_features)
            lin.weight.copy_(m.weight * s[:, None])
            lin.bias.copy_(s * (m.bias - bn.running_mean) + bn.bias)
            out.append(lin)
            i += 2
            continue
        out.append(m)
        i += 1
    fused = _FusedField(nn.Sequential(*out), src.head, src.arch.time_input).eval()
    for p in fused.parameters():
        p.requires_grad_(False)
    return fused
