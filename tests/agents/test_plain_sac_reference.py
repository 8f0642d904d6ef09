"""The benchmark's plain-PyTorch SAC computes the same losses as TorchRL's SACLoss (fair
baseline)."""

import importlib
import os

import pytest
import torch

from tests.agents.helpers import make_batch, uuv_spec
from torchrl_bier.agents.sac import SACAgentConfig, make_sac_agent

pytestmark = pytest.mark.filterwarnings("ignore:No target network updater")
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _plain_module():
    return importlib.import_module("benchmarks.plain_sac")


@pytest.mark.parametrize("version", ["v1", "v2"])
def test_plain_sac_losses_equal_torchrl_sac_loss(version):
    plain_sac = _plain_module()
    torch.manual_seed(0)
    spec = uuv_spec()
    cfg = SACAgentConfig(fast_loss=False, num_cells=(64, 64))
    if version == "v2":
        cfg = cfg.replace(version="v2", fixed_alpha=False, alpha_init=0.5)
    agent = make_sac_agent(observation_spec_or_dim=20, action_spec=spec, config=cfg)
    loss = agent.loss_module
    plain = plain_sac.PlainSAC(
        obs_dim=20,
        action_dim=18,
        low=spec.space.low,
        high=spec.space.high,
        version=version,
        num_cells=(64, 64),
        alpha=cfg.alpha_init,
    )
    plain.actor.load_state_dict(agent.actor.module[0].module[0].state_dict())
    for i, q in enumerate([plain.q1, plain.q2]):
        q.load_state_dict(
            {
                k: loss.qvalue_network_params.get(("module", *k.split("."))).data[i]
                for k in q.state_dict()
            }
        )
    if version == "v1":
        plain.v.load_state_dict(loss.value_network.module.state_dict())
        plain.v_target.load_state_dict(loss.value_network.module.state_dict())
    else:
        plain.q1_target.load_state_dict(plain.q1.state_dict())
        plain.q2_target.load_state_dict(plain.q2.state_dict())
    batch = make_batch(128, 20, spec, seed=1)
    torch.manual_seed(5)
    ref = loss(batch.clone())
    torch.manual_seed(5)
    out = plain.losses(
        batch["observation"],
        batch["action"],
        batch["next", "reward"],
        batch["next", "observation"],
        batch["next", "terminated"],
    )
    assert out.keys() <= set(ref.keys())
    for key, value in out.items():
        torch.testing.assert_close(value, ref[key], rtol=1e-5, atol=1e-5, msg=key)
    # and one full update runs and changes the target network
    before = [p.clone() for p in plain.target]
    plain.update(
        batch["observation"],
        batch["action"],
        batch["next", "reward"],
        batch["next", "observation"],
        batch["next", "terminated"],
    )
    assert any(not torch.equal(a, b) for a, b in zip(before, plain.target, strict=True))
