"""States saved before BIER's settings were grouped (issue 28) still load, exactly.

``tests/storages/data`` was written by ``torchrl_bier`` at commit d87693b (the script is in
the docstring of :func:`test_old_states_load_and_sample_the_same`): a BIER and a CER
buffer's ``state_dict`` (tensors only, loaded with ``weights_only=True``) and the
observations of three samples drawn right after saving with ``torch.Generator().manual_seed(7)``.
"""

from __future__ import annotations

from pathlib import Path

import torch

from torchrl_bier.replay_buffers import BIERReplayBuffer, CERReplayBuffer

DATA = Path(__file__).parent / "data"


def _bier():
    return BIERReplayBuffer(
        sequential_capacity=12,
        optimistic_capacity=5,
        reward_window=4,
        recency="ere",
        ere_c_min=3,
        batch_size=4,
    )


def _samples(rb):
    rb.set_rng(torch.Generator().manual_seed(7))
    return torch.stack([rb.sample()["obs"] for _ in range(3)])


def test_old_states_load_and_sample_the_same():
    """Fixture made with: two extends of ``[2, 9]`` and ``[2, 7]`` batches (trajectory
    ids, ``done`` flags), ``set_period(3)`` and three samples in between, on the buffers
    built here (generator seed 0)."""
    states = torch.load(DATA / "buffer_states_v1.pt", weights_only=True)
    bier = _bier()
    bier.load_state_dict(states["bier"])
    assert torch.equal(_samples(bier), states["bier_expected"])
    cer = CERReplayBuffer(capacity=16, batch_size=4)
    cer.load_state_dict(states["cer"])
    assert torch.equal(_samples(cer), states["cer_expected"])
