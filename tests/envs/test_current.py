"""Ocean current: the service's (v_c, h_c, j_c) -> NED vector, Gauss-Markov variation."""

import math

import numpy as np
import pytest
import torch

from torchrl_bier.envs.current import current_velocity_ned, gauss_markov_step

F64 = torch.float64


def test_current_vector_is_the_plugins_enu_vector_in_ned():
    g = torch.Generator().manual_seed(0)
    v = torch.rand(100, generator=g, dtype=F64)
    h = (torch.rand(100, generator=g, dtype=F64) - 0.5) * 2 * math.pi
    j = (torch.rand(100, generator=g, dtype=F64) - 0.5) * math.pi
    enu = torch.stack(
        [v * h.cos() * j.cos(), v * h.sin() * j.cos(), v * j.sin()], -1
    )  # UnderwaterCurrentPlugin
    ned = torch.stack([enu[:, 1], enu[:, 0], -enu[:, 2]], -1)
    torch.testing.assert_close(current_velocity_ned(v, h, j), ned)
    torch.testing.assert_close(current_velocity_ned(v, h, j).norm(dim=-1), v)


def test_current_broadcasts_scalars():
    out = current_velocity_ned(
        torch.tensor([0.5, 1.0]), torch.tensor(0.0), torch.tensor(0.0)
    )
    np.testing.assert_allclose(
        out.numpy(), [[0.0, 0.5, 0.0], [0.0, 1.0, 0.0]], atol=1e-7
    )


def test_gauss_markov_constant_without_noise_and_decay():
    x = torch.tensor([0.3, 0.7], dtype=F64)
    u = torch.rand(2, dtype=F64)
    torch.testing.assert_close(
        gauss_markov_step(x, u, mu=0.0, noise=0.0, dt=0.05, lower=0.0, upper=1.0), x
    )


def test_gauss_markov_decays_towards_zero_and_clips():
    x = torch.tensor([0.8], dtype=F64)
    for _ in range(10):
        x = gauss_markov_step(
            x,
            torch.tensor([0.5], dtype=F64),
            mu=2.0,
            noise=1.0,
            dt=0.05,
            lower=0.0,
            upper=1.0,
        )
    torch.testing.assert_close(x, torch.tensor([0.8 * 0.9**10], dtype=F64))
    hi = gauss_markov_step(
        torch.tensor([0.99]),
        torch.tensor([1.0]),
        mu=0.0,
        noise=1.0,
        dt=0.05,
        lower=0.0,
        upper=1.0,
    )
    assert hi.item() == 1.0


def test_gauss_markov_noise_statistics():
    g = torch.Generator().manual_seed(1)
    x0 = torch.full((200000,), 0.5, dtype=F64)
    x1 = gauss_markov_step(
        x0,
        torch.rand(x0.shape, generator=g, dtype=F64),
        mu=0.0,
        noise=0.2,
        dt=0.05,
        lower=-10.0,
        upper=10.0,
    )
    d = x1 - x0
    assert abs(d.mean().item()) < 3 * 0.2 / math.sqrt(12 * 200000)
    assert d.std().item() == pytest.approx(0.2 / math.sqrt(12), rel=0.01)
