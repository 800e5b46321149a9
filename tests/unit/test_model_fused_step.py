"""The fused training step (model.fused_step) against autograd + torch.optim.Adam.

Same network, same batches, same learning rate: the losses, the weights, the BatchNorm
running statistics and the eval-mode outputs must agree to round-off — over a 12-step
Adam trajectory in float64, and for one step's gradients in float32. The only
intended difference: a Linear bias in front of BatchNorm is not updated (its gradient is
exactly zero; autograd gives round-off that Adam turns into small steps).
"""

from __future__ import annotations

import copy

import pytest
import torch

from model.fused_step import FusedTrainer
from model.velocity import MLPArchitecture, VelocityField


def _cancelled_bias_keys(net: VelocityField) -> set[str]:
    if net.arch.norm != "batch":
        return set()
    return {f"body.{3 * i}.bias" for i in range(len(net.arch.hidden))}


def _batch(n: int, arch: MLPArchitecture, seed: int = 0, distinct: int | None = None,
           dtype: torch.dtype = torch.float32):
    g = torch.Generator().manual_seed(seed)
    kw = {"generator": g, "dtype": dtype}
    x = torch.randn(n, arch.state_dim, **kw)
    t = torch.rand(n, **kw)
    u = torch.randn(n, arch.out_dim, **kw)
    if distinct is None:
        return x, t, torch.randn(n, arch.cond_dim, **kw), None, u
    cu = torch.randn(distinct, arch.cond_dim, **kw)
    ci = torch.randint(0, distinct, (n,), generator=g)
    return x, t, cu, ci, u


# BatchNorm, LayerNorm, no norm; the 6-D so3 output; the direct-Δ regressor (no time input)
EVERY_LAYOUT = pytest.mark.parametrize(
    "arch",
    [
        MLPArchitecture(),
        MLPArchitecture(norm="layer"),
        MLPArchitecture(norm="none"),
        MLPArchitecture(out_dim=6, hidden=(32, 64, 32)),
        MLPArchitecture(time_input=False, hidden=(32, 32)),
    ],
    ids=["batch", "layer", "none", "so3-small", "delta"],
)
# a condition per sample, or 7 distinct conditions gathered by index (pairs sharing a capture)
BOTH_CONDITION_LAYOUTS = pytest.mark.parametrize("distinct", [None, 7], ids=["per-sample-c", "shared-c"])


@EVERY_LAYOUT
@BOTH_CONDITION_LAYOUTS
def test_fused_adam_trajectory_matches_autograd_adam_in_float64(arch, distinct):
    # float64: Adam's first steps are ≈ lr·sign(g), so in float32 a gradient element of
    # ≈ 1e-7 whose round-off differs by 1e-8 between two correct implementations moves a
    # weight by ≈ 1e-4, and the trajectories drift apart (seen at 2 threads on AVX-512).
    # In float64 the same comparison holds to ≈ 1e-12, which no formula slip survives.
    torch.manual_seed(0)
    net = VelocityField(arch).double().train()
    ref = copy.deepcopy(net)
    trainer = FusedTrainer(net, weight_decay=1e-4)
    # the reference leaves the BatchNorm-cancelled biases out too, so every number compares
    skip = _cancelled_bias_keys(net)
    ref_params = [p for k, p in ref.named_parameters() if k not in skip]
    opt = torch.optim.Adam(ref_params, lr=2e-3, weight_decay=1e-4)
    for step in range(12):
        x, t, cu, ci, u = _batch(40, arch, seed=step, distinct=distinct, dtype=torch.float64)
        c = cu if ci is None else cu[ci]
        lr = 2e-3 * (1.0 - step / 24)
        for group in opt.param_groups:
            group["lr"] = lr
        fused_loss = trainer.step(net.state_inputs(x, t), cu, ci, u, lr)
        loss = torch.mean((ref(x, t, c) - u) ** 2)
        opt.zero_grad()
        loss.backward()
        opt.step()
        assert fused_loss == pytest.approx(loss.item(), rel=1e-10), step
    sd, sd_ref = net.state_dict(), ref.state_dict()
    assert sd.keys() == sd_ref.keys()
    for k in sd:
        torch.testing.assert_close(sd[k], sd_ref[k], rtol=1e-9, atol=1e-11, msg=k)
    assert trainer.n_steps == 12
    # eval mode (running statistics) gives the same function
    x, t, cu, ci, _ = _batch(16, arch, seed=99, distinct=distinct, dtype=torch.float64)
    c = cu if ci is None else cu[ci]
    net.eval()
    ref.eval()
    with torch.no_grad():
        torch.testing.assert_close(
            trainer.forward_eval(net.state_inputs(x, t), cu, ci), net(x, t, c), rtol=1e-10, atol=1e-12
        )
        torch.testing.assert_close(net(x, t, c), ref(x, t, c), rtol=1e-9, atol=1e-11)


@EVERY_LAYOUT
@BOTH_CONDITION_LAYOUTS
def test_fused_float32_gradients_match_autograd(arch, distinct):
    # the dtype training uses: one step's loss and every gradient to float32 round-off
    # (relative to the largest element of that tensor)
    torch.manual_seed(0)
    net = VelocityField(arch).train()
    ref = copy.deepcopy(net)
    trainer = FusedTrainer(net)
    x, t, cu, ci, u = _batch(40, arch, seed=3, distinct=distinct)
    fused_loss = trainer.step(net.state_inputs(x, t), cu, ci, u, 0.0)
    loss = torch.mean((ref(x, t, cu if ci is None else cu[ci]) - u) ** 2)
    loss.backward()
    assert fused_loss == pytest.approx(loss.item(), rel=1e-5)
    skip = _cancelled_bias_keys(net)
    for (k, p), (_, q) in zip(net.named_parameters(), ref.named_parameters(), strict=True):
        if k in skip:
            continue
        g = trainer._grad_of[id(p)]
        assert float((g - q.grad).abs().max()) <= 1e-4 * float(q.grad.abs().max()) + 1e-9, k


def test_bias_before_batchnorm_is_left_alone_and_the_function_is_unchanged_by_it():
    torch.manual_seed(1)
    net = VelocityField().train()
    before = {k: v.clone() for k, v in net.state_dict().items()}
    trainer = FusedTrainer(net)
    x, t, c, _, u = _batch(32, net.arch)
    for _ in range(5):
        trainer.step(net.state_inputs(x, t), c, None, u, 1e-2)
    after = net.state_dict()
    for k in _cancelled_bias_keys(net):
        assert torch.equal(after[k], before[k]), k
    assert not torch.equal(after["body.0.weight"], before["body.0.weight"])
    assert int(after["body.1.num_batches_tracked"]) == 5
    # shifting such a bias changes nothing in train mode (BatchNorm subtracts the batch mean)
    with torch.no_grad():
        y0 = net(x, t, c)
        net.body[0].bias.add_(3.0)
        y1 = net(x, t, c)
    torch.testing.assert_close(y0, y1, rtol=1e-4, atol=1e-4)


def test_batch_of_one_and_bad_shapes_are_refused():
    net = VelocityField()
    trainer = FusedTrainer(net)
    with pytest.raises(ValueError, match="batch of ≥ 2"):
        trainer.step(torch.zeros(1, 8), torch.zeros(1, 128), None, torch.zeros(1, 7), 1e-3)
    with pytest.raises(ValueError, match="xs: expected 8"):
        trainer.step(torch.zeros(4, 7), torch.zeros(4, 128), None, torch.zeros(4, 7), 1e-3)
    with pytest.raises(ValueError, match="cu: 3 rows for 4 samples"):
        trainer.step(torch.zeros(4, 8), torch.zeros(3, 128), None, torch.zeros(4, 7), 1e-3)
    with pytest.raises(ValueError, match="expected torch.float32 like the weights"):
        trainer.step(torch.zeros(4, 8, dtype=torch.float64), torch.zeros(4, 128), None, torch.zeros(4, 7), 1e-3)


def test_supports_only_the_velocity_field_layout():
    assert FusedTrainer.supports(VelocityField())
    assert not FusedTrainer.supports(torch.nn.Linear(3, 3))
    assert FusedTrainer.supports(VelocityField().double())
    assert not FusedTrainer.supports(VelocityField().half())
    mixed = VelocityField()
    mixed.head.double()
    assert not FusedTrainer.supports(mixed)
    with pytest.raises(ValueError, match="float32 .or float64. CPU VelocityField"):
        FusedTrainer(mixed)


def test_release_gives_the_module_its_own_storage_and_ends_the_trainer():
    net = VelocityField(MLPArchitecture(hidden=(16, 16)))
    trainer = FusedTrainer(net)
    x, t, c, _, u = _batch(8, net.arch)
    trainer.step(net.state_inputs(x, t), c, None, u, 1e-3)
    ptrs = {p.untyped_storage().data_ptr() for p in net.parameters()}
    assert trainer.flat.untyped_storage().data_ptr() in ptrs  # views of the flat buffer
    values = {k: v.clone() for k, v in net.state_dict().items()}
    trainer.release()
    assert len({p.untyped_storage().data_ptr() for p in net.parameters()}) == len(list(net.parameters()))
    for k, v in net.state_dict().items():
        assert torch.equal(v, values[k]), k
    with pytest.raises(RuntimeError, match="released"):
        trainer.step(net.state_inputs(x, t), c, None, u, 1e-3)
