"""Shared builders for the agents tests (small sizes so the suite stays fast on one core)."""

from __future__ import annotations

import torch
from tensordict import TensorDict
from torchrl.data import Bounded


def uuv_spec(shape=(18,)) -> Bounded:
    return Bounded(low=0.025, high=3.338, shape=shape)


def make_batch(
    n: int,
    obs_dim: int,
    action_spec: Bounded,
    *,
    seed: int = 0,
    terminated_p: float = 0.1,
) -> TensorDict:
    g = torch.Generator().manual_seed(seed)
    low, high = action_spec.space.low, action_spec.space.high
    act_dim = action_spec.shape[-1]
    return TensorDict(
        {
            "observation": torch.randn(n, obs_dim, generator=g),
            "action": low + (high - low) * torch.rand(n, act_dim, generator=g),
            "next": {
                "observation": torch.randn(n, obs_dim, generator=g),
                "reward": 10 * torch.randn(n, 1, generator=g),
                "done": torch.rand(n, 1, generator=g) < terminated_p,
                "terminated": torch.rand(n, 1, generator=g) < terminated_p,
            },
        },
        [n],
    )
