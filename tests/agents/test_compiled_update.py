"""``SACAgentConfig(compile=True)``: the compiled update learns what the eager one learns.

Short version of the equivalence check of ``benchmarks/compiled_equivalence.py`` (1,000 batches
there): two agents with the same initial weights, one eager and one compiled, are fed the same
batches; their losses and, at the end, their weights agree to float tolerance, and after the
warm-up no batch of the same shape recompiles. Inductor draws its own random numbers (the
policy's reparameterised samples), so these tests make it use ATen's generator
(``fallback_random``) and seed it identically before each update.
"""

from __future__ import annotations

import pytest
import torch
import torch._dynamo
import torch._inductor.config
from tensordict import TensorDict
from torchrl.data import Bounded

from torchrl_bier.agents.sac import SACAgentConfig, make_sac_agent

OBS, ACT, BATCH = 5, 2, 32


def _batch(seed: int) -> TensorDict:
    g = torch.Generator().manual_seed(seed)
    return TensorDict(
        {
            "observation": torch.randn(BATCH, OBS, generator=g),
            "action": torch.rand(BATCH, ACT, generator=g) * 2 - 1,
            "next": {
                "observation": torch.randn(BATCH, OBS, generator=g),
                "reward": torch.randn(BATCH, 1, generator=g),
                "done": torch.rand(BATCH, 1, generator=g) < 0.1,
                "terminated": torch.rand(BATCH, 1, generator=g) < 0.1,
            },
        },
        [BATCH],
    )


def _agent(config: SACAgentConfig):
    torch.manual_seed(0)
    return make_sac_agent(
        observation_spec_or_dim=OBS,
        action_spec=Bounded(low=-1.0, high=1.0, shape=(ACT,)),
        config=config,
        seed=0,
    )


CASES = {
    # the UUV agent (full-batch critics), with the row shuffle
    "v1-fullQ-fast-shuffled": SACAgentConfig(
        num_cells=(16, 16), full_batch_critics=True
    ),
    "v2-fast": SACAgentConfig.original_sac_v2(num_cells=(16, 16)),
    "v2-stock": SACAgentConfig.original_sac_v2(num_cells=(16, 16), fast_loss=False),
}


@pytest.fixture(autouse=True)
def _same_random_numbers():
    torch._dynamo.reset()
    with torch._inductor.config.patch(fallback_random=True):
        yield
    torch._dynamo.reset()


def _update(agent, seed: int):
    batch = _batch(seed)
    torch.manual_seed(1000 + seed)
    return agent.update(batch), batch


@pytest.mark.parametrize("case", list(CASES))
def test_compiled_update_matches_eager_does_not_recompile_and_round_trips(case):
    config = CASES[case]
    eager = _agent(config)
    compiled = _agent(config.replace(compile=True))
    for a, b in zip(
        eager.loss_module.parameters(), compiled.loss_module.parameters(), strict=True
    ):
        assert torch.equal(a, b)
    n_updates, warm_up = 12, 2
    for i in range(n_updates):
        if i == warm_up:
            torch._dynamo.config.error_on_recompile = True
        try:
            out_e, batch_e = _update(eager, i)
            out_c, batch_c = _update(compiled, i)
        finally:
            torch._dynamo.config.error_on_recompile = False
        assert out_e.keys() == out_c.keys()
        for key in out_e:
            assert out_c[key] == pytest.approx(out_e[key], rel=1e-3, abs=1e-4), (i, key)
        # the TD errors reach the caller's batch in its row order, as in eager mode
        torch.testing.assert_close(
            batch_c["td_error"], batch_e["td_error"], rtol=1e-3, atol=1e-4
        )
    for a, b in zip(
        eager.loss_module.parameters(), compiled.loss_module.parameters(), strict=True
    ):
        torch.testing.assert_close(b, a, rtol=1e-3, atol=1e-4)
    assert compiled.num_updates == eager.num_updates == n_updates
    # a compiled agent's checkpoint restores into an eager one (same state_dict layout)
    restored = _agent(config)
    restored.load_state_dict(compiled.state_dict())
    (out_r, _), (out_c, _) = _update(restored, 99), _update(compiled, 99)
    for key in out_r:
        assert out_c[key] == pytest.approx(out_r[key], rel=1e-3, abs=1e-4), key


def test_compile_options_are_checked():
    with pytest.raises(ValueError, match="compile_mode"):
        SACAgentConfig(compile_mode="fastest")
    with pytest.raises(TypeError, match="compile must be a bool"):
        SACAgentConfig(compile="yes")
