"""The pure tanh-normal functions equal TorchRL's TanhNormal for any bounds and parameters."""

import math

import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from torchrl.modules import TanhNormal

from torchrl_bier.agents.tanh_normal import (
    squash,
    squash_constants,
    tanh_normal_log_prob_from_preimage,
    tanh_normal_rsample_and_log_prob,
)


@settings(max_examples=30, deadline=None)
@given(
    batch=st.integers(1, 40),
    dim=st.integers(1, 20),
    low=st.floats(-5.0, 2.0),
    width=st.floats(0.01, 10.0),
    loc_scale=st.floats(0.0, 8.0),
    seed=st.integers(0, 2**16),
)
def test_matches_torchrl_tanh_normal(batch, dim, low, width, loc_scale, seed):
    g = torch.Generator().manual_seed(seed)
    loc = loc_scale * torch.randn(batch, dim, generator=g)
    scale = 0.01 + torch.rand(batch, dim, generator=g)
    lo = torch.full((dim,), low)
    hi = lo + width
    torch.manual_seed(seed)
    a, lp = tanh_normal_rsample_and_log_prob(loc, scale, lo, hi)
    torch.manual_seed(seed)
    a2, lp2 = TanhNormal(loc, scale, low=lo, high=hi).rsample_and_log_prob()
    assert torch.equal(a, a2)
    torch.testing.assert_close(lp, lp2, rtol=1e-5, atol=1e-4)
    assert bool(((a >= lo) & (a <= hi)).all())


def test_log_prob_against_a_naive_change_of_variables():
    # p(a) = N(x) / prod_i |da_i/dx_i|, da/dx = h (1 - tanh(x)^2), computed in float64
    torch.manual_seed(0)
    x = torch.randn(50, 3, dtype=torch.float64)
    loc, scale = (
        torch.randn(50, 3, dtype=torch.float64),
        torch.rand(50, 3, dtype=torch.float64) + 0.2,
    )
    low, high = (
        torch.tensor([0.0, -1.0, 2.0], dtype=torch.float64),
        torch.tensor([1.0, 1.0, 5.0], dtype=torch.float64),
    )
    normal = torch.exp(-((x - loc) ** 2) / (2 * scale**2)) / (
        scale * math.sqrt(2 * math.pi)
    )
    jac = (high - low) / 2 * (1 - torch.tanh(x) ** 2)
    naive = torch.log(normal / jac).sum(-1)
    torch.testing.assert_close(
        tanh_normal_log_prob_from_preimage(x, loc, scale, low, high), naive
    )
    c = squash_constants(low, high)
    torch.testing.assert_close(
        squash(x, constants=c), low + (high - low) * (torch.tanh(x) + 1) / 2
    )
