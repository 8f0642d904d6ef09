"""PaperMLP: the paper's structure and initialisation; batched evaluation of stacked copies."""

import math

import pytest
import torch
from torch import nn

from torchrl_bier.agents.networks import (
    PaperMLP,
    mlp_forward,
    stacked_mlp_forward,
    stacked_mlp_plan,
    unbind_params,
)


def test_structure_layernorm_before_leaky_relu():
    net = PaperMLP(126, 18)
    kinds = [type(m) for m in net]
    assert kinds == [
        nn.Linear,
        nn.LayerNorm,
        nn.LeakyReLU,
        nn.Linear,
        nn.LayerNorm,
        nn.LeakyReLU,
        nn.Linear,
    ]
    assert [
        (m.in_features, m.out_features) for m in net if isinstance(m, nn.Linear)
    ] == [(126, 256), (256, 256), (256, 18)]
    assert all(m.normalized_shape == (256,) for m in net if isinstance(m, nn.LayerNorm))


def test_structure_without_layernorm_and_relu():
    net = PaperMLP(10, 2, num_cells=(32, 16), layer_norm=False, activation="relu")
    assert [type(m) for m in net] == [nn.Linear, nn.ReLU, nn.Linear, nn.ReLU, nn.Linear]


@pytest.mark.parametrize("fan_in", [126, 144, 256])
def test_he_normal_init_statistics(fan_in):
    torch.manual_seed(0)
    std = math.sqrt(2.0 / fan_in)
    weights = torch.cat(
        [PaperMLP(fan_in, 256, num_cells=(256,))[0].weight.flatten() for _ in range(4)]
    )
    biases = torch.cat(
        [PaperMLP(fan_in, 256, num_cells=(256,))[0].bias.flatten() for _ in range(40)]
    )
    # n = 4 * 256 * fan_in samples: the std of the sample std is ~ std / sqrt(2n) < 0.2 %
    assert weights.std().item() == pytest.approx(std, rel=0.01)
    assert abs(weights.mean().item()) < 4 * std / math.sqrt(weights.numel())
    # biases are drawn from the same law (paper: "weights and biases")
    assert biases.std().item() == pytest.approx(std, rel=0.03)
    # normality: the fraction inside one std is 68.27 %
    inside = (weights.abs() < std).float().mean().item()
    assert inside == pytest.approx(0.6827, abs=0.005)


def test_layernorm_keeps_unit_affine():
    net = PaperMLP(8, 1)
    for m in net:
        if isinstance(m, nn.LayerNorm):
            assert torch.equal(m.weight, torch.ones(256)) and torch.equal(
                m.bias, torch.zeros(256)
            )


def test_xavier_init_has_zero_bias_and_glorot_bound():
    torch.manual_seed(0)
    lin = PaperMLP(100, 300, num_cells=(300,), init="xavier_uniform")[0]
    bound = math.sqrt(6.0 / (100 + 300))
    assert lin.weight.abs().max().item() <= bound
    assert lin.weight.std().item() == pytest.approx(bound / math.sqrt(3), rel=0.02)
    assert torch.count_nonzero(lin.bias) == 0


def test_forward_concatenates_inputs():
    net = PaperMLP(5, 1, num_cells=(8,))
    a, b = torch.randn(3, 2), torch.randn(3, 3)
    assert torch.equal(net(a, b), net(torch.cat([a, b], -1)))


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(in_features=0, out_features=1), "in_features"),
        (dict(in_features=3, out_features=-1), "out_features"),
        (dict(in_features=3, out_features=1, num_cells=()), "num_cells"),
        (dict(in_features=3, out_features=1, num_cells=(8, 0)), "num_cells"),
        (dict(in_features=3, out_features=1, init="kaiming"), "init"),
        (dict(in_features=3, out_features=1, activation="swish"), "activation"),
    ],
)
def test_bad_arguments_raise_value_error_naming_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        PaperMLP(kwargs.pop("in_features"), kwargs.pop("out_features"), **kwargs)


def test_stacked_forward_equals_each_network_and_gradients_reach_the_stack():
    torch.manual_seed(0)
    nets = [PaperMLP(6, 2, num_cells=(16, 16)) for _ in range(3)]
    plan = stacked_mlp_plan(nets[0])
    names = [n for n, _ in nets[0].named_parameters()]
    stacked = {
        n: torch.stack(
            [dict(m.named_parameters())[n].detach() for m in nets]
        ).requires_grad_()
        for n in names
    }
    x = torch.randn(3, 5, 6)
    out = stacked_mlp_forward(plan, stacked, x)
    ref = torch.stack([m(xi) for m, xi in zip(nets, x, strict=True)])
    torch.testing.assert_close(out, ref, rtol=1e-6, atol=1e-6)
    out.sum().backward()
    ref.sum().backward()
    for n in names:
        grads = torch.stack([dict(m.named_parameters())[n].grad for m in nets])
        torch.testing.assert_close(stacked[n].grad, grads, rtol=1e-5, atol=1e-6)
    # shared input [B, in]
    shared = torch.randn(5, 6)
    torch.testing.assert_close(
        stacked_mlp_forward(plan, stacked, shared)[1],
        nets[1](shared),
        rtol=1e-6,
        atol=1e-6,
    )
    assert len(unbind_params(plan, stacked)) == 3


def test_mlp_forward_with_foreign_parameters():
    a, b = PaperMLP(4, 1, num_cells=(8,)), PaperMLP(4, 1, num_cells=(8,))
    x = torch.randn(7, 4)
    torch.testing.assert_close(
        mlp_forward(stacked_mlp_plan(a), dict(b.named_parameters()), x), b(x)
    )


def test_plan_rejects_unknown_layers():
    assert stacked_mlp_plan(nn.Sequential(nn.Linear(2, 2), nn.Dropout())) is None
    assert stacked_mlp_plan(nn.Linear(2, 2)) is None
