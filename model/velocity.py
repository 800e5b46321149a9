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

from dataclasses import asdict, dataclass

import torch
from torch import nn

from model.torchscript import script_or_eager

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

    def state_inputs(self, x: torch.Tensor, t: torch.Tensor | float | None) -> torch.Tensor:
        """The non-condition input columns: ``[x, t]`` (B, state + 1), or ``x`` without time."""
        if not self.arch.time_input:
            return x
        if not torch.is_tensor(t):
            t = torch.tensor(float(t))
        t = t.to(x.dtype)
        if t.dim() == 0:
            t = t.expand(x.shape[0])
        return torch.cat((x, t.reshape(-1, 1)), dim=1)

    def inputs(self, x: torch.Tensor, t: torch.Tensor | float | None, c: torch.Tensor) -> torch.Tensor:
        """The first layer's input ``[x, t, c]`` (B, state + 1 + cond), or ``[x, c]`` without time."""
        if not self.arch.time_input:
            return torch.cat((x, c), dim=1)
        return torch.cat((self.state_inputs(x, t), c), dim=1)

    def forward(self, x: torch.Tensor, t: torch.Tensor | float | None, c: torch.Tensor) -> torch.Tensor:
        if self.training and self.arch.norm == "batch" and x.shape[0] < 2:
            raise ValueError("BatchNorm in training mode needs a batch of ≥ 2 samples (got 1)")
        return self.head(self.body(self.inputs(x, t, c)))


def _bound_mlp(
    t: float,
    x: torch.Tensor,
    zc: torch.Tensor,
    w_x: torch.Tensor,
    w_t: torch.Tensor,
    has_t: bool,
    weights: list[torch.Tensor],
    biases: list[torch.Tensor],
    relu: list[bool],
    head_w: torch.Tensor,
    head_b: torch.Tensor,
) -> torch.Tensor:
    z = zc.add(w_t, alpha=t) if has_t else zc
    h = torch.addmm(z, x, w_x.t())
    h = torch.relu(h) if relu[0] else torch.nn.functional.silu(h)
    for i in range(len(weights)):
        h = torch.addmm(biases[i], h, weights[i].t())
        h = torch.relu(h) if relu[i + 1] else torch.nn.functional.silu(h)
    return torch.addmm(head_b, h, head_w.t())


_bound_mlp_compiled = script_or_eager(_bound_mlp)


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
    def bind(self, c: torch.Tensor):
        """``f(t, x)`` for a fixed condition ``c`` (B, D) — the ODE right-hand side.

        The condition's share of the first layer, ``c W_cᵀ + b₀``, is computed once here, so
        each evaluation runs ``z₀ = x W_xᵀ + t w_t + (c W_cᵀ + b₀)`` and the rest of the MLP
        (one TorchScript call). Bodies with other layers (LayerNorm) fall back to ``forward``.
        """
        mods = list(self.body)
        lins, acts = mods[0::2], mods[1::2]
        plain = len(mods) % 2 == 0 and all(isinstance(m, nn.Linear) for m in lins) and all(
            isinstance(a, nn.SiLU | nn.ReLU) for a in acts
        )
        if not plain:
            return lambda t, x: self(x, t, c)
        w0, k = lins[0].weight, (c.shape[1])
        n_state = w0.shape[1] - k
        has_t = self.time_input
        w_x = w0[:, : n_state - 1] if has_t else w0[:, :n_state]
        w_t = w0[:, n_state - 1].contiguous() if has_t else w0[:, 0].contiguous()
        zc = torch.addmm(lins[0].bias, c, w0[:, n_state:].t())
        weights = [m.weight for m in lins[1:]]
        biases = [m.bias for m in lins[1:]]
        relu = [isinstance(a, nn.ReLU) for a in acts]
        hw, hb = self.head.weight, self.head.bias

        def f(t, x: torch.Tensor) -> torch.Tensor:
            return _bound_mlp_compiled(float(t), x, zc, w_x, w_t, has_t, weights, biases, relu, hw, hb)

        return f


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
            lin = nn.Linear(m.in_features, m.out_features, dtype=m.weight.dtype)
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
