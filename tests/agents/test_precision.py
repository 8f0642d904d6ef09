"""precision="bf16" warns where bf16 matmuls are emulated (slower than fp32), never elsewhere."""

import warnings

import pytest
import torch
from torchrl.data import Bounded

from torchrl_bier.agents import precision
from torchrl_bier.agents.precision import SlowPrecisionWarning, bf16_matmul_is_fast
from torchrl_bier.agents.sac import SACAgentConfig, make_sac_agent

SPEC = Bounded(low=-1.0, high=1.0, shape=(2,))


def _agent(prec: str):
    return make_sac_agent(
        observation_spec_or_dim=3,
        action_spec=SPEC,
        config=SACAgentConfig(num_cells=(8, 8), precision=prec),
    )


def test_bf16_on_a_cpu_without_amx_warns_with_the_reason(monkeypatch):
    monkeypatch.setattr(precision, "_cpu_has_amx", lambda: False)
    assert not bf16_matmul_is_fast("cpu")[0]
    with pytest.warns(
        SlowPrecisionWarning, match="without AMX tiles.*agent.precision=fp32"
    ):
        _agent("bf16")


def test_no_warning_with_amx_or_in_fp32(monkeypatch):
    monkeypatch.setattr(precision, "_cpu_has_amx", lambda: True)
    with warnings.catch_warnings():
        warnings.simplefilter("error", SlowPrecisionWarning)
        _agent("bf16")
    monkeypatch.setattr(precision, "_cpu_has_amx", lambda: False)
    with warnings.catch_warnings():
        warnings.simplefilter("error", SlowPrecisionWarning)
        _agent("fp32")


def test_the_private_probe_it_relies_on_exists_in_the_pinned_torch():
    # torch.cpu._is_amx_tile_supported is private: pinned here so an upgrade that drops it is seen
    assert callable(getattr(torch.cpu, "_is_amx_tile_supported", None))
    assert isinstance(precision._cpu_has_amx(), bool)
