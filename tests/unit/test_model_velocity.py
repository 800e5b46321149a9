"""The CFM velocity MLP follows DESIGN §5 and guards BatchNorm."""

from __future__ import annotations

import pytest
import torch
from torch import nn

from model.training import balanced_batches
from model.velocity import MLPArchitecture, VelocityField


def test_architecture_matches_design():
    net = VelocityField(MLPArchitecture())
    mods = list(net.body)
    linears = [m for m in mods if isinstance(m, nn.Linear)]
    assert [m.out_features for m in linears] == [128, 256, 256, 128]
    assert linears[0].in_features == 7 + 1 + 128  # [G(t), t, c]
    assert sum(isinstance(m, nn.BatchNorm1d) for m in mods) == 4
    acts = [m for m in mods if isinstance(m, nn.SiLU | nn.ReLU)]
    assert [type(a) for a in acts] == [nn.SiLU, nn.SiLU, nn.SiLU, nn.ReLU]  # last hidden ReLU
    assert isinstance(net.head, nn.Linear) and net.head.out_features == 7  # no output activation


def test_outputs_can_be_negative_and_norm_is_configurable():
    torch.manual_seed(0)
    for norm, kind in (("layer", nn.LayerNorm), ("none", nn.Identity)):
        net = VelocityField(MLPArchitecture(norm=norm)).eval()
        assert any(isinstance(m, kind) for m in net.body)
        out = net(torch.randn(64, 7), torch.rand(64), torch.randn(64, 128))
        assert (out < 0).any() and (out > 0).any()
    with pytest.raises(ValueError, match="norm"):
        VelocityField(MLPArchitecture(norm="group"))


def test_batch_of_one_is_refused_in_training_and_eval_is_batch_independent():
    torch.manual_seed(0)
    net = VelocityField(MLPArchitecture())
    net.train()
    x, t, c = torch.randn(20, 7), torch.rand(20), torch.randn(20, 128)
    net(x, t, c)  # updates running stats
    with pytest.raises(ValueError, match="batch of ≥ 2"):
        net(x[:1], t[:1], c[:1])
    net.eval()
    with torch.no_grad():
        full = net(x, t, c)
        single = torch.cat([net(x[i : i + 1], t[i : i + 1], c[i : i + 1]) for i in range(20)])
    assert torch.allclose(full, single, atol=1e-5)


@pytest.mark.parametrize("n,bs", [(2, 64), (5, 4), (65, 64), (203, 64), (254, 256), (9, 2)])
def test_balanced_batches_never_have_a_single_sample(n, bs):
    g = torch.Generator().manual_seed(0)
    batches = balanced_batches(n, bs, g)
    sizes = [len(b) for b in batches]
    assert min(sizes) >= 2 and max(sizes) - min(sizes) <= 1
    assert sorted(torch.cat(batches).tolist()) == list(range(n))


def test_batchnorm_folding_gives_the_same_outputs():
    from model.velocity import fuse_for_inference

    torch.manual_seed(0)
    net = VelocityField(MLPArchitecture())
    opt = torch.optim.SGD(net.parameters(), lr=0.1)
    for _ in range(5):  # move weights and running statistics away from their init
        loss = net(torch.randn(32, 7), torch.rand(32), torch.randn(32, 128)).pow(2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    net.eval()
    fused = fuse_for_inference(net)
    assert sum(isinstance(m, nn.BatchNorm1d) for m in fused.modules()) == 0
    x, t, c = torch.randn(10, 7), torch.rand(10), torch.randn(10, 128)
    with torch.no_grad():
        assert torch.allclose(fused(x, t, c), net(x, t, c), atol=1e-5)
        assert torch.allclose(fused(x[:1], 0.3, c[:1]), net(x[:1], torch.tensor(0.3), c[:1]), atol=1e-5)
