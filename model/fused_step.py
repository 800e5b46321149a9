"""One training step of the :class:`~model.velocity.VelocityField` MLP in a single call:
forward, hand-written backward and Adam, without autograd; and the matching eval forward.

Why: at this model's size (≈ 150 k parameters, a full batch of ≈ 200 pairs) an autograd
step costs ≈ 8 ms on one core of the 2-core lab CPU, of which ≈ 2 ms is per-operation
overhead (Python, the autograd graph, ``Module.train()``, the optimizer's bookkeeping)
rather than arithmetic. This step runs the same arithmetic in ≈ 50 kernel calls from one
TorchScript function.

Input split. The first layer's input is ``[x_s, c]``: ``x_s`` the state (and time) columns,
``c`` the condition. Many pairs share a capture, hence a condition, so the condition part
is computed once per distinct condition and gathered::

    z₀ = x_s W_sᵀ + (c_u W_cᵀ + b₀)[index]        c_u: (U, D) distinct conditions, index: (B,)

Forward, per hidden layer (batch B; ``h`` the layer input)::

    z = h Wᵀ + b
    y = Norm(z)            BatchNorm (train mode: batch mean and biased variance; running
                           statistics updated with momentum m and the unbiased variance),
                           LayerNorm, or identity
    a = SiLU(y) = y·s,  s = sigmoid(y)         (ReLU on the last hidden layer)
    v = a_L W_hᵀ + b_h,   loss = mean((v − u)²) over B × D_out

Backward::

    g_v = 2 (v − u) / (B·D_out);   g_W_h = g_vᵀ a_L;   g_b_h = Σ_B g_v;   g_a = g_v W_h
    SiLU': g_y = g_a ⊙ (s + a − a ⊙ s)            ReLU': g_y = g_a ⊙ [a > 0]
    Norm': aten.native_batch_norm_backward / native_layer_norm_backward → g_z, g_γ, g_β
    g_W = g_zᵀ h;   g_b = Σ_B g_z;   g_h = g_z W    (no g_h for the network input)
    first layer: g_W_s = g_zᵀ x_s,  g_W_c = (Σ_{rows of each condition} g_z)ᵀ c_u

With BatchNorm in train mode ``b`` cancels in ``z − μ``, so ``g_b ≡ 0`` exactly: those
biases are left out of the update (autograd would feed Adam round-off of order 1e-9,
which Adam rescales into steps of up to ≈ 0.1·lr). In eval mode the running mean includes
``b``, so the function the network computes is the same either way.

Adam is ``aten._fused_adam_``, the kernel ``torch.optim.Adam(fused=True)`` runs, over one
flat buffer that holds all trained parameters (the module's parameters are views of it
while training; :meth:`FusedTrainer.release` ends that): β = (0.9, 0.999), ε = 1e-8,
``weight_decay`` as L2 added to the gradient, bias-corrected with the step count.

``torch.jit.script`` is deprecated in recent torch but still compiles these functions on
the pinned torch 2.13; if scripting ever fails, the same Python functions run eagerly
(same results, ≈ 0.7 ms slower per step).
"""

from __future__ import annotations

import torch
from torch import nn

from model.torchscript import script_or_eager

NORMS = {"batch": 0, "layer": 1, "none": 2}  # the ints the scripted functions switch on


def _first_layer(
    xs: torch.Tensor, cu: torch.Tensor, ci: torch.Tensor | None, w_s: torch.Tensor, w_c: torch.Tensor,
    b: torch.Tensor,
) -> torch.Tensor:
    zc = torch.addmm(b, cu, w_c.t())
    if ci is not None:
        zc = zc.index_select(0, ci)
    return torch.addmm(zc, xs, w_s.t())


def _step(
    xs: torch.Tensor,
    cu: torch.Tensor,
    ci: torch.Tensor | None,
    u: torch.Tensor,
    weights: list[torch.Tensor],
    biases: list[torch.Tensor],
    gammas: list[torch.Tensor],
    betas: list[torch.Tensor],
    running_means: list[torch.Tensor],
    running_vars: list[torch.Tensor],
    tracked: list[torch.Tensor],
    head_w: torch.Tensor,
    head_b: torch.Tensor,
    g_weights: list[torch.Tensor],
    g_biases: list[torch.Tensor],
    g_gammas: list[torch.Tensor],
    g_betas: list[torch.Tensor],
    g_head_w: torch.Tensor,
    g_head_b: torch.Tensor,
    flat: list[torch.Tensor],  # Adam's lists, each of one flat tensor; built by the caller
    flat_grad: list[torch.Tensor],  # (a list literal made here would let TorchScript's
    exp_avg: list[torch.Tensor],  # dead-code pass drop the in-place update)
    exp_avg_sq: list[torch.Tensor],
    step_count: list[torch.Tensor],
    norm: int,  # 0 batch, 1 layer, 2 none (TorchScript reads no module constants)
    momentum: float,
    eps: float,
    lr: float,
    weight_decay: float,
) -> torch.Tensor:
    n_layers = len(weights)
    k = xs.shape[1]
    w0 = weights[0]
    w_s, w_c = w0[:, :k], w0[:, k:]
    hs: list[torch.Tensor] = []
    zs: list[torch.Tensor] = []
    ss: list[torch.Tensor] = []
    means: list[torch.Tensor] = []
    rstds: list[torch.Tensor] = []
    h = xs
    for i in range(n_layers):
        if i == 0:
            z = _first_layer(xs, cu, ci, w_s, w_c, biases[0])
        else:
            z = torch.addmm(biases[i], h, weights[i].t())
        if norm == 0:
            y, mu, rs = torch.native_batch_norm(
                z, gammas[i], betas[i], running_means[i], running_vars[i], True, momentum, eps
            )
            tracked[i].add_(1)
        elif norm == 1:
            y, mu, rs = torch.native_layer_norm(z, [z.shape[1]], gammas[i], betas[i], eps)
        else:
            y, mu, rs = z, z, z
        hs.append(h)
        zs.append(z)
        means.append(mu)
        rstds.append(rs)
        if i == n_layers - 1:
            h = torch.relu(y)
            ss.append(h)
        else:
            s = torch.sigmoid(y)
            ss.append(s)
            h = y.mul_(s)  # y is not needed again: SiLU' below uses s and a
    diff = torch.addmm(head_b, h, head_w.t()).sub_(u)
    loss = torch.mean(diff * diff)
    g = diff.mul_(2.0 / diff.numel())
    g_head_b.copy_(torch.sum(g, 0))
    torch.mm(g.t(), h, out=g_head_w)
    ga = torch.mm(g, head_w)
    for j in range(n_layers):
        i = n_layers - 1 - j
        if i == n_layers - 1:
            gy = torch.ops.aten.threshold_backward(ga, ss[i], 0.0)
        else:
            s, a = ss[i], hs[i + 1]
            gy = torch.addcmul(s, a, s, value=-1.0).add_(a).mul_(ga)  # SiLU'(y) = s + y·s(1 − s) = s + a − a·s
        if norm == 0:
            gz, gg, gb = torch.ops.aten.native_batch_norm_backward(
                gy, zs[i], gammas[i], running_means[i], running_vars[i], means[i], rstds[i], True, eps,
                [True, True, True],
            )
            g_gammas[i].copy_(gg)
            g_betas[i].copy_(gb)
        elif norm == 1:
            gz, gg, gb = torch.ops.aten.native_layer_norm_backward(
                gy, zs[i], [zs[i].shape[1]], means[i], rstds[i], gammas[i], betas[i], [True, True, True]
            )
            g_gammas[i].copy_(gg)
            g_betas[i].copy_(gb)
            g_biases[i].copy_(torch.sum(gz, 0))
        else:
            gz = gy
            g_biases[i].copy_(torch.sum(gz, 0))
        if i == 0:
            gzc = gz
            if ci is not None:
                gzc = torch.zeros(cu.shape[0], gz.shape[1], dtype=gz.dtype).index_add_(0, ci, gz)
            g_weights[0][:, :k].copy_(torch.mm(gz.t(), xs))
            g_weights[0][:, k:].copy_(torch.mm(gzc.t(), cu))
        else:
            torch.mm(gz.t(), hs[i], out=g_weights[i])
            ga = torch.mm(gz, weights[i])
    step_count[0].add_(1)
    torch._fused_adam_(
        flat, flat_grad, exp_avg, exp_avg_sq, [], step_count,
        lr=lr, beta1=0.9, beta2=0.999, weight_decay=weight_decay, eps=1e-8, amsgrad=False, maximize=False,
    )
    return loss


def _forward_eval(
    xs: torch.Tensor,
    cu: torch.Tensor,
    ci: torch.Tensor | None,
    weights: list[torch.Tensor],
    biases: list[torch.Tensor],
    gammas: list[torch.Tensor],
    betas: list[torch.Tensor],
    running_means: list[torch.Tensor],
    running_vars: list[torch.Tensor],
    head_w: torch.Tensor,
    head_b: torch.Tensor,
    norm: int,
    eps: float,
) -> torch.Tensor:
    n_layers = len(weights)
    k = xs.shape[1]
    w0 = weights[0]
    h = xs
    for i in range(n_layers):
        if i == 0:
            z = _first_layer(xs, cu, ci, w0[:, :k], w0[:, k:], biases[0])
        else:
            z = torch.addmm(biases[i], h, weights[i].t())
        if norm == 0:
            z = torch.batch_norm(z, gammas[i], betas[i], running_means[i], running_vars[i], False, 0.0, eps, False)
        elif norm == 1:
            z = torch.layer_norm(z, [z.shape[1]], gammas[i], betas[i], eps, False)
        h = torch.relu(z) if i == n_layers - 1 else torch.nn.functional.silu(z)
    return torch.addmm(head_b, h, head_w.t())


_step_compiled = script_or_eager(_step)
_forward_eval_compiled = script_or_eager(_forward_eval)


class FusedTrainer:
    """Trains a VelocityField-shaped MLP in place: ``loss = trainer.step(xs, cu, ci, u, lr)``.

    ``xs`` (B, k): the first ``k`` input columns (state, and time if the net takes it);
    ``cu`` (U, D): conditions, with ``ci`` (B,) int64 the row of ``cu`` for each sample, or
    ``ci=None`` when ``cu`` is already per sample (B, D); ``u`` (B, D_out): the target.
    The module's parameters, BatchNorm running statistics and ``num_batches_tracked`` are
    updated in place, so ``net.state_dict()`` is always current. Adam sees the module's
    parameters in the module's own order (W, b, γ, β per layer; head W, b), less the
    BatchNorm-cancelled Linear biases.
    """

    def __init__(self, net: nn.Module, weight_decay: float = 0.0) -> None:
        if not self.supports(net):
            raise ValueError("FusedTrainer: expected a float32 (or float64) CPU VelocityField "
                             "(Linear → Norm → act layers)")
        arch = net.arch
        mods = list(net.body)
        self.net = net
        self.norm = NORMS[arch.norm]
        lins, norms = mods[0::3], mods[1::3]
        self.momentum = float(getattr(norms[0], "momentum", 0.1) or 0.1)
        self.eps = float(getattr(norms[0], "eps", 1e-5))
        affine = self.norm != NORMS["none"]
        bn = self.norm == NORMS["batch"]
        # the trained parameters, in the module's order, less the BatchNorm-cancelled biases
        trained: list[nn.Parameter] = []
        for i, lin in enumerate(lins):
            trained.append(lin.weight)
            if not bn:
                trained.append(lin.bias)
            if affine:
                trained += [norms[i].weight, norms[i].bias]
        trained += [net.head.weight, net.head.bias]
        # one flat buffer for the parameters and one for their gradients, so Adam is a
        # single fused kernel over one tensor; the module's parameters become views of it
        self.flat = torch.cat([p.detach().reshape(-1) for p in trained])
        self.flat_grad = torch.zeros_like(self.flat)
        self._trained = trained
        self._grad_of: dict[int, torch.Tensor] = {}
        off = 0
        for p in trained:
            n = p.numel()
            p.data = self.flat[off : off + n].view_as(p)
            self._grad_of[id(p)] = self.flat_grad[off : off + n].view_as(p)
            off += n
        d = lambda p: p.data  # noqa: E731 - parameters are updated in place, outside autograd
        gr = lambda p: self._grad_of[id(p)]  # noqa: E731
        self.weights = [d(m.weight) for m in lins]
        self.biases = [d(m.bias) for m in lins]
        self.g_weights = [gr(m.weight) for m in lins]
        self.g_biases = [] if bn else [gr(m.bias) for m in lins]
        self.gammas = [d(m.weight) for m in norms] if affine else []
        self.betas = [d(m.bias) for m in norms] if affine else []
        self.g_gammas = [gr(m.weight) for m in norms] if affine else []
        self.g_betas = [gr(m.bias) for m in norms] if affine else []
        self.running_means = [m.running_mean for m in norms] if bn else []
        self.running_vars = [m.running_var for m in norms] if bn else []
        self.tracked = [m.num_batches_tracked for m in norms] if bn else []
        self.head_w, self.head_b = d(net.head.weight), d(net.head.bias)
        self.g_head_w, self.g_head_b = gr(net.head.weight), gr(net.head.bias)
        self.exp_avg = torch.zeros_like(self.flat)
        self.exp_avg_sq = torch.zeros_like(self.flat)
        self._step_counter = torch.zeros((), dtype=torch.float32)  # Adam's t
        self._adam_lists = ([self.flat], [self.flat_grad], [self.exp_avg], [self.exp_avg_sq], [self._step_counter])
        self.weight_decay = float(weight_decay)
        self.n_state = arch.state_dim + (1 if arch.time_input else 0)

    def release(self) -> None:
        """Give the module back parameters of its own (no longer views of the flat buffer).

        Call when training is over: checkpoint writers (safetensors) refuse tensors that
        share storage. The trainer must not be stepped afterwards.
        """
        for p in self._trained:
            p.data = p.data.clone()
        self._trained = []

    @staticmethod
    def supports(net: nn.Module) -> bool:
        """True for a VelocityField with the Linear → Norm → act layout and CPU weights of one
        float dtype (float32 in training; float64 lets tests compare a whole Adam trajectory with autograd)."""
        arch = getattr(net, "arch", None)
        body = getattr(net, "body", None)
        if arch is None or body is None or not isinstance(getattr(net, "head", None), nn.Linear):
            return False
        if arch.norm not in NORMS or len(body) != 3 * len(arch.hidden) or arch.cond_dim < 1:
            return False
        dtypes = {p.dtype for p in net.parameters()}
        return len(dtypes) == 1 and dtypes <= {torch.float32, torch.float64} and all(
            p.device.type == "cpu" for p in net.parameters())

    @property
    def n_steps(self) -> int:
        return int(self._step_counter.item())

    def _check(self, xs: torch.Tensor, cu: torch.Tensor, ci: torch.Tensor | None) -> None:
        if xs.shape[1] != self.n_state:
            raise ValueError(f"xs: expected {self.n_state} state/time columns, got {xs.shape[1]}")
        if xs.dtype != self.flat.dtype or cu.dtype != self.flat.dtype:
            raise ValueError(f"xs / cu: expected {self.flat.dtype} like the weights, got {xs.dtype} / {cu.dtype}")
        if ci is None and cu.shape[0] != xs.shape[0]:
            raise ValueError(f"cu: {cu.shape[0]} rows for {xs.shape[0]} samples and no index")

    @torch.no_grad()
    def step(self, xs: torch.Tensor, cu: torch.Tensor, ci: torch.Tensor | None, u: torch.Tensor,
             lr: float) -> float:
        """One forward/backward/Adam step on the batch; returns its MSE.

        Always a train-mode step (batch statistics), whatever ``net.training`` says.
        """
        if not self._trained:
            raise RuntimeError("FusedTrainer: released; build a new trainer to train again")
        if self.norm == NORMS["batch"] and xs.shape[0] < 2:
            raise ValueError("BatchNorm in training mode needs a batch of ≥ 2 samples (got 1)")
        self._check(xs, cu, ci)
        loss = _step_compiled(
            xs, cu, ci, u, self.weights, self.biases, self.gammas, self.betas, self.running_means,
            self.running_vars, self.tracked, self.head_w, self.head_b, self.g_weights, self.g_biases,
            self.g_gammas, self.g_betas, self.g_head_w, self.g_head_b, *self._adam_lists, self.norm, self.momentum, self.eps,
            float(lr), self.weight_decay,
        )
        return float(loss)

    @torch.no_grad()
    def forward_eval(self, xs: torch.Tensor, cu: torch.Tensor, ci: torch.Tensor | None) -> torch.Tensor:
        """The eval-mode output (running statistics), same as ``net.eval()(...)``."""
        if not self._trained:
            raise RuntimeError("FusedTrainer: released; use the module itself")
        self._check(xs, cu, ci)
        return _forward_eval_compiled(
            xs, cu, ci, self.weights, self.biases, self.gammas, self.betas, self.running_means,
            self.running_vars, self.head_w, self.head_b, self.norm, self.eps,
        )
