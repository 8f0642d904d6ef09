"""``full_batch_critics``: every SAC v1 Q network regresses the target on all rows of the batch.

The reference is ``benchmarks/plain_sac.py`` with ``q_full_batch=True``: SAC v1 written directly
in PyTorch (no TorchRL, no project code), ``loss_q = (mse(Q1, y) + mse(Q2, y)) / 2``. Losses and the
gradient of every parameter must equal it for the same seed, on both loss paths (``FastSACLoss``
and the stock-computation ``FullBatchSACLoss``); ``td_error`` must be ``max_k |Q_k - y|``.
"""

import importlib
import math
import os

import pytest
import torch
from torchrl.objectives import SACLoss

from tests.agents.helpers import make_batch, uuv_spec
from torchrl_bier.agents.fast_sac_loss import FastSACLoss, FullBatchSACLoss
from torchrl_bier.agents.sac import (
    SACAgentConfig,
    make_actor,
    make_qvalue,
    make_sac_agent,
    make_sac_loss,
    make_value,
)

pytestmark = pytest.mark.filterwarnings("ignore:No target network updater")
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
OBS, ACT = 126, 18


def _plain_module():
    return importlib.import_module("benchmarks.plain_sac")


def _qkey(k: str):
    return ("module", *k.split("."))


def _agent_and_reference(
    config: SACAgentConfig, *, seed: int = 0, shift_target: bool = True
):
    """An agent and a plain-PyTorch SAC v1 with identical parameters (and a target V that differs
    from the online V, so that the target path is exercised)."""
    plain_sac = _plain_module()
    torch.manual_seed(seed)
    spec = uuv_spec()
    agent = make_sac_agent(
        observation_spec_or_dim=OBS, action_spec=spec, config=config, seed=seed
    )
    loss = agent.loss_module
    if shift_target:
        with torch.no_grad():
            for p in loss.target_value_network_params.values(True, True):
                p.mul_(0.9).add_(0.01)
    plain = plain_sac.PlainSAC(
        obs_dim=OBS,
        action_dim=ACT,
        low=spec.space.low,
        high=spec.space.high,
        version="v1",
        num_cells=config.num_cells,
        alpha=config.alpha_init,
        q_full_batch=config.full_batch_critics,
    )
    with torch.no_grad():
        plain.actor.load_state_dict(agent.actor.module[0].module[0].state_dict())
        for i, q in enumerate([plain.q1, plain.q2]):
            q.load_state_dict(
                {
                    k: loss.qvalue_network_params.get(_qkey(k)).data[i]
                    for k in q.state_dict()
                }
            )
        plain.v.load_state_dict(loss.value_network.module.state_dict())
        plain.v_target.load_state_dict(
            {
                k: loss.target_value_network_params.get(_qkey(k)).data
                for k in plain.v_target.state_dict()
            }
        )
    return agent, plain


def _grads_of_loss(loss, batch, seed):
    torch.manual_seed(seed)
    out = loss(batch)
    total = sum(out[k] for k in out.keys() if k.startswith("loss_"))
    for p in loss.parameters():
        p.grad = None
    total.backward()
    return out


def _plain_grads(plain, batch, seed):
    torch.manual_seed(seed)
    out = plain.losses(
        batch["observation"],
        batch["action"],
        batch["next", "reward"],
        batch["next", "observation"],
        batch["next", "terminated"],
    )
    for m in (plain.actor, plain.q1, plain.q2, plain.v):
        m.zero_grad(set_to_none=True)
    sum(out.values()).backward()
    return out


def _assert_equal_to_reference(agent, plain, batch, seed=123, tol=1e-5):
    loss = agent.loss_module
    work = batch.clone()
    out = _grads_of_loss(loss, work, seed)
    ref = _plain_grads(plain, batch, seed)
    for key, value in ref.items():
        torch.testing.assert_close(out[key], value, rtol=tol, atol=tol, msg=key)
    # gradients of every trainable parameter: actor, both Q networks (stacked), V; none on target V
    actor_mlp = agent.actor.module[0].module[0]
    for (name, p), (_, r) in zip(
        actor_mlp.named_parameters(), plain.actor.named_parameters(), strict=False
    ):
        torch.testing.assert_close(
            p.grad, r.grad, rtol=tol, atol=tol, msg=f"actor {name}"
        )
    for i, q in enumerate([plain.q1, plain.q2]):
        for name, r in q.named_parameters():
            g = loss.qvalue_network_params.get(_qkey(name)).grad[i]
            torch.testing.assert_close(
                g, r.grad, rtol=tol, atol=tol, msg=f"Q{i + 1} {name}"
            )
    for name, r in plain.v.named_parameters():
        g = loss.value_network_params.get(_qkey(name)).grad
        torch.testing.assert_close(g, r.grad, rtol=tol, atol=tol, msg=f"V {name}")
    assert all(
        p.grad is None for p in loss.target_value_network_params.values(True, True)
    )
    n_checked = sum(p.numel() for p in loss.parameters() if p.requires_grad)
    assert n_checked == sum(
        p.numel()
        for m in (plain.actor, plain.q1, plain.q2, plain.v)
        for p in m.parameters()
    )
    return out, work


@pytest.mark.parametrize("fast_loss", [True, False])
def test_full_batch_critics_equal_plain_reference_values_and_gradients(fast_loss):
    cfg = SACAgentConfig(
        full_batch_critics=True, shuffle_batch=False, fast_loss=fast_loss
    )
    agent, plain = _agent_and_reference(cfg, seed=0)
    loss = agent.loss_module
    assert type(loss) is (FastSACLoss if fast_loss else FullBatchSACLoss)
    batch = make_batch(256, OBS, uuv_spec(), seed=1)
    if fast_loss:
        assert loss._fast_reason is None and loss._fast_path_ok(batch)
    out, work = _assert_equal_to_reference(agent, plain, batch)
    # td_error: max over the Q networks of |Q_k(s, a) - y|, every row scored by both networks
    with torch.no_grad():
        sa = torch.cat([batch["observation"], batch["action"]], -1)
        y = batch["next", "reward"].squeeze(-1) + 0.99 * (
            ~batch["next", "terminated"].squeeze(-1)
        ).float() * plain.v_target(batch["next", "observation"]).squeeze(-1)
        expected = torch.maximum(
            (plain.q1(sa).squeeze(-1) - y).abs(), (plain.q2(sa).squeeze(-1) - y).abs()
        )
    torch.testing.assert_close(work["td_error"], expected, rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("fast_loss", [True, False])
def test_half_batch_mode_still_equals_plain_split_reference(fast_loss):
    # the default keeps TorchRL's split: Q1 on the first half, Q2 on the second (plain
    # q_full_batch=False)
    agent, plain = _agent_and_reference(
        SACAgentConfig(num_cells=(64, 64), fast_loss=fast_loss), seed=2
    )
    assert type(agent.loss_module) is (FastSACLoss if fast_loss else SACLoss)
    _assert_equal_to_reference(
        agent, plain, make_batch(128, OBS, uuv_spec(), seed=3), seed=5
    )


def test_full_batch_fast_and_stock_paths_agree_with_learned_alpha_smooth_l1_and_odd_batch():
    # a loss the plain reference does not cover (smooth_l1, learned alpha, 3 Q networks, 33 rows):
    # the fast path against the stock computation with the same override
    cfg = SACAgentConfig(
        num_cells=(32, 32),
        fixed_alpha=False,
        alpha_init=0.3,
        loss_function="smooth_l1",
        num_qvalue_nets=3,
        full_batch_critics=True,
        batch_size=33,
    )
    torch.manual_seed(4)
    spec = uuv_spec((5,))
    actor = make_actor(observation_dim=7, action_spec=spec, config=cfg)
    qs = [make_qvalue(observation_dim=7, action_dim=5, config=cfg) for _ in range(3)]
    value = make_value(observation_dim=7, config=cfg)
    fast = make_sac_loss(
        actor=actor,
        qvalue_networks=qs,
        value_network=value,
        config=cfg,
        action_spec=actor.spec,
    )
    stock = make_sac_loss(
        actor=actor,
        qvalue_networks=qs,
        value_network=value,
        config=cfg.replace(fast_loss=False),
        action_spec=actor.spec,
    )
    stock.load_state_dict(fast.state_dict())
    batch = make_batch(33, 7, spec, seed=6)
    assert fast._fast_path_ok(batch)
    results = []
    for loss in (fast, stock):
        work = batch.clone()
        out = _grads_of_loss(loss, work, seed=9)
        results.append(
            (out, work["td_error"], {n: p.grad for n, p in loss.named_parameters()})
        )
    (out_f, td_f, g_f), (out_s, td_s, g_s) = results
    for key in out_s.keys():
        torch.testing.assert_close(
            out_f[key], out_s[key], rtol=1e-5, atol=1e-5, msg=key
        )
    torch.testing.assert_close(td_f, td_s, rtol=1e-5, atol=1e-5)
    assert td_f.shape == (33,)
    for name, g in g_s.items():
        if g is None:
            assert g_f[name] is None, name
        else:
            torch.testing.assert_close(g_f[name], g, rtol=1e-5, atol=1e-5, msg=name)


def test_full_batch_agents_fast_and_stock_stay_equal_over_updates_without_shuffle():
    base = SACAgentConfig(
        num_cells=(64, 64), full_batch_critics=True, shuffle_batch=False
    )
    states = {}
    for fast in (True, False):
        torch.manual_seed(0)
        agent = make_sac_agent(
            observation_spec_or_dim=OBS,
            action_spec=uuv_spec(),
            config=base.replace(fast_loss=fast),
            seed=0,
        )
        torch.manual_seed(1)
        infos = [
            agent.update(make_batch(50, OBS, uuv_spec(), seed=i)) for i in range(6)
        ]  # 50 rows: odd halves allowed
        assert all(math.isfinite(v) for info in infos for v in info.values())
        states[fast] = agent.loss_module.state_dict()
    for key, value in states[False].items():
        torch.testing.assert_close(
            states[True][key], value, rtol=1e-5, atol=1e-5, msg=key
        )


def test_full_batch_critics_config_checks():
    # the split's batch-size constraint is lifted, a non-bool flag is refused on the
    # config and the loss
    assert SACAgentConfig(batch_size=255, full_batch_critics=True).batch_size == 255
    with pytest.raises(ValueError, match="batch_size"):
        SACAgentConfig(batch_size=255)
    with pytest.raises(TypeError, match="full_batch_critics"):
        SACAgentConfig(full_batch_critics="yes")
    cfg = SACAgentConfig(num_cells=(8,))
    actor = make_actor(observation_dim=3, action_spec=uuv_spec((2,)), config=cfg)
    qs = [make_qvalue(observation_dim=3, action_dim=2, config=cfg) for _ in range(2)]
    with pytest.raises(TypeError, match="full_batch_critics"):
        FullBatchSACLoss(
            actor, qs, make_value(observation_dim=3, config=cfg), full_batch_critics=1
        )
    agent = make_sac_agent(
        observation_spec_or_dim=3,
        action_spec=uuv_spec((2,)),
        config=cfg.replace(full_batch_critics=True, fast_loss=False),
    )
    assert agent.loss_module.full_batch_critics
    info = agent.update(make_batch(7, 3, uuv_spec((2,)), seed=0))
    assert math.isfinite(info["loss_qvalue"])
    with pytest.raises(ValueError, match="batch"):
        make_sac_agent(
            observation_spec_or_dim=3, action_spec=uuv_spec((2,)), config=cfg
        ).update(make_batch(7, 3, uuv_spec((2,)), seed=0))
