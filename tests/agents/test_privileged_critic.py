"""The asymmetric critic (agent.privileged_critic): the critics read "privileged", the
actor never does."""

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Composite, Unbounded
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.objectives import SACLoss

from tests.agents.helpers import make_batch, uuv_spec
from torchrl_bier.agents.fast_sac_loss import FastSACLoss
from torchrl_bier.agents.sac import SACAgentConfig, make_sac_agent

OBS, PRIV = 30, 4
pytestmark = pytest.mark.filterwarnings("ignore:No target network updater")


def _spec(n=1):
    return Composite(
        observation=Unbounded(shape=(n, OBS)),
        privileged=Unbounded(shape=(n, PRIV)),
        shape=(n,),
    )


def _batch(n, seed):
    batch = make_batch(n, OBS, uuv_spec(), seed=seed)
    g = torch.Generator().manual_seed(seed + 100)
    batch["privileged"] = torch.randn(n, PRIV, generator=g)
    batch["next", "privileged"] = torch.randn(n, PRIV, generator=g)
    return batch


def _agent(version, fast_loss=True, seed=0):
    torch.manual_seed(seed)
    cfg = SACAgentConfig(
        version=version,
        num_cells=(32, 32),
        privileged_critic=True,
        fast_loss=fast_loss,
        fixed_alpha=version == "v1",
    )
    return make_sac_agent(
        observation_spec_or_dim=_spec(), action_spec=uuv_spec(), config=cfg
    )


def _losses_and_grads(loss, batch, seed):
    batch = batch.clone()
    torch.manual_seed(seed)
    out = loss(batch)
    total = sum(out[k] for k in out.keys() if k.startswith("loss_"))
    for p in loss.parameters():
        p.grad = None
    total.backward()
    return out, {n: p.grad for n, p in loss.named_parameters()}


@pytest.mark.parametrize("version", ["v1", "v2"])
def test_the_critics_read_the_privileged_entry_and_the_actor_does_not(version):
    agent = _agent(version)
    keys = agent.loss_module.qvalue_network.in_keys
    assert list(keys) == ["observation", "privileged", "action"]
    assert agent.actor.in_keys == ["observation"]
    assert ("next", "privileged") in agent.loss_module.in_keys
    if version == "v1":
        assert list(agent.loss_module.value_network.in_keys) == [
            "observation",
            "privileged",
        ]
    # the Q networks' first layer is widened by exactly the privileged entries
    q_net = agent.loss_module.qvalue_network
    first = next(m for m in q_net.modules() if isinstance(m, torch.nn.Linear))
    assert first.in_features == OBS + PRIV + 18


@pytest.mark.parametrize("version", ["v1", "v2"])
def test_the_deployed_actor_ignores_the_privileged_entries(version):
    agent = _agent(version)
    obs = torch.randn(16, OBS)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        without = agent.actor(TensorDict({"observation": obs}, [16]))["action"]
        for scale in (0.0, 100.0):
            td = TensorDict(
                {"observation": obs, "privileged": scale * torch.randn(16, PRIV)}, [16]
            )
            torch.testing.assert_close(
                agent.actor(td)["action"], without, rtol=0, atol=0
            )
    # ... while the critic's value moves with them
    q = agent.loss_module.qvalue_network
    td = TensorDict(
        {"observation": obs, "privileged": torch.zeros(16, PRIV), "action": without},
        [16],
    )
    q0 = q(td.clone())["state_action_value"]
    td["privileged"] = torch.ones(16, PRIV)
    assert not torch.allclose(q(td)["state_action_value"], q0)


@pytest.mark.parametrize("version", ["v1", "v2"])
def test_fast_loss_equals_the_stock_loss_with_a_privileged_critic(version):
    fast_agent = _agent(version, fast_loss=True)
    stock_agent = _agent(version, fast_loss=False)
    fast, stock = fast_agent.loss_module, stock_agent.loss_module
    assert isinstance(fast, FastSACLoss) and fast._fast_reason is None
    assert type(stock) is SACLoss
    stock.load_state_dict(fast.state_dict())
    batch = _batch(64, seed=3)
    out_f, grads_f = _losses_and_grads(fast, batch, seed=9)
    out_s, grads_s = _losses_and_grads(stock, batch, seed=9)
    for key in out_s.keys():
        torch.testing.assert_close(
            out_f[key], out_s[key], rtol=1e-5, atol=1e-5, msg=key
        )
    for name, g in grads_s.items():
        if g is None:
            assert grads_f[name] is None, name
        else:
            torch.testing.assert_close(grads_f[name], g, rtol=1e-5, atol=1e-5, msg=name)
    # the privileged entries are an input of the critics' losses
    moved = batch.clone()
    moved["privileged"] = moved["privileged"] + 1.0
    out_m, _ = _losses_and_grads(fast, moved, seed=9)
    assert not torch.allclose(out_m["loss_qvalue"], out_f["loss_qvalue"])


def test_the_agent_update_reads_the_next_privileged_entry():
    agent = _agent("v2")
    batch = _batch(32, seed=4)
    stats = agent.update(batch.clone())
    assert all(torch.isfinite(torch.tensor(v)) for v in stats.values())
    del batch["next", "privileged"]
    with pytest.raises((KeyError, TypeError)):
        agent.update(batch)


def test_a_privileged_critic_needs_the_entry_in_the_spec():
    cfg = SACAgentConfig(num_cells=(8, 8), privileged_critic=True)
    with pytest.raises(ValueError, match="privileged_critic=True needs a Composite"):
        make_sac_agent(observation_spec_or_dim=OBS, action_spec=uuv_spec(), config=cfg)
    with pytest.raises(ValueError, match="'privileged'"):
        make_sac_agent(
            observation_spec_or_dim=Composite(observation=Unbounded(shape=(OBS,))),
            action_spec=uuv_spec(),
            config=cfg,
        )
    with pytest.raises(TypeError, match="privileged_critic"):
        SACAgentConfig(privileged_critic=1)


def test_a_checkpoint_of_the_other_critic_is_refused_by_name():
    plain = make_sac_agent(
        observation_spec_or_dim=_spec(),
        action_spec=uuv_spec(),
        config=SACAgentConfig(num_cells=(32, 32)),
    )
    with pytest.raises(ValueError, match="privileged_critic"):
        _agent("v1").load_state_dict(plain.state_dict())
