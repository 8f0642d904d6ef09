"""FastSACLoss gives the stock SACLoss's losses, td_error and gradients (same seed, same inputs)."""

import pytest
import torch
from torchrl.modules import TanhNormal
from torchrl.objectives import SACLoss, SoftUpdate

from tests.agents.helpers import make_batch, uuv_spec
from torchrl_bier.agents.fast_sac_loss import FastSACLoss
from torchrl_bier.agents.sac import (
    SACAgentConfig,
    make_actor,
    make_qvalue,
    make_sac_loss,
    make_value,
)
from torchrl_bier.agents.soft_update import FastSoftUpdate
from torchrl_bier.agents.tanh_normal import tanh_normal_rsample_and_log_prob

OBS = 126
pytestmark = pytest.mark.filterwarnings("ignore:No target network updater")


def _pair(config: SACAgentConfig, seed: int = 0):
    """A fast and a stock loss over the same networks with identical parameters."""
    torch.manual_seed(seed)
    spec = uuv_spec()
    actor = make_actor(observation_dim=OBS, action_spec=spec, config=config)
    qs = [
        make_qvalue(observation_dim=OBS, action_dim=18, config=config) for _ in range(2)
    ]
    value = (
        make_value(observation_dim=OBS, config=config)
        if config.version == "v1"
        else None
    )
    fast = make_sac_loss(
        actor=actor,
        qvalue_networks=qs,
        value_network=value,
        config=config.replace(fast_loss=True),
        action_spec=actor.spec,
    )
    stock = make_sac_loss(
        actor=actor,
        qvalue_networks=qs,
        value_network=value,
        config=config.replace(fast_loss=False),
        action_spec=actor.spec,
    )
    assert isinstance(fast, FastSACLoss) and type(stock) is SACLoss
    stock.load_state_dict(fast.state_dict())
    return fast, stock


def _run(loss, batch, seed):
    batch = batch.clone()
    torch.manual_seed(seed)
    out = loss(batch)
    total = sum(out[k] for k in out.keys() if k.startswith("loss_"))
    for p in loss.parameters():
        p.grad = None
    total.backward()
    grads = {name: p.grad for name, p in loss.named_parameters()}
    return out, grads, batch.get("td_error")


def _assert_same(fast, stock, batch, seed=123):
    out_f, grads_f, td_f = _run(fast, batch, seed)
    out_s, grads_s, td_s = _run(stock, batch, seed)
    assert set(out_f.keys()) == set(out_s.keys())
    for key in out_s.keys():
        torch.testing.assert_close(
            out_f[key], out_s[key], rtol=1e-5, atol=1e-5, msg=key
        )
    torch.testing.assert_close(td_f, td_s, rtol=1e-5, atol=1e-5)
    assert set(grads_f) == set(grads_s)
    for name, g in grads_s.items():
        if g is None:
            assert grads_f[name] is None, name
        else:
            torch.testing.assert_close(grads_f[name], g, rtol=1e-5, atol=1e-5, msg=name)
    return out_s, grads_s


def test_v1_fast_loss_equals_stock_losses_and_gradients():
    cfg = SACAgentConfig()
    fast, stock = _pair(cfg)
    assert fast._fast_reason is None
    batch = make_batch(256, OBS, uuv_spec(), seed=1)
    out, grads = _assert_same(fast, stock, batch)
    assert all(torch.isfinite(out[k]).all() for k in out.keys())
    # every network receives a gradient from its own term only: Q from the Q loss, V from the V loss
    assert any(
        k.startswith("value_network_params") and g is not None and g.abs().sum() > 0
        for k, g in grads.items()
    )


def test_v1_fast_loss_equals_stock_with_learned_alpha_and_after_updates():
    cfg = SACAgentConfig(fixed_alpha=False, alpha_init=0.3, loss_function="smooth_l1")
    fast, stock = _pair(cfg, seed=3)
    batch = make_batch(64, OBS, uuv_spec(), seed=2)
    # move the online nets away from the target so the target path is exercised
    opt = torch.optim.SGD(fast.parameters(), lr=1e-2)
    for _ in range(3):
        opt.zero_grad()
        out = fast(batch.clone())
        (
            out["loss_qvalue"]
            + out["loss_value"]
            + out["loss_actor"]
            + out["loss_alpha"]
        ).backward()
        opt.step()
    stock.load_state_dict(fast.state_dict())
    _assert_same(fast, stock, batch, seed=7)


def test_v2_fast_loss_equals_stock_losses_and_gradients():
    cfg = SACAgentConfig.original_sac_v2()
    fast, stock = _pair(cfg, seed=4)
    assert fast._fast_reason is None
    batch = make_batch(128, OBS, uuv_spec(), seed=5)
    _assert_same(fast, stock, batch, seed=11)


def test_fallback_to_stock_with_priority_weights_gives_same_result():
    fast, stock = _pair(SACAgentConfig(), seed=5)
    batch = make_batch(32, OBS, uuv_spec(), seed=6)
    batch.set(
        fast.tensor_keys.priority_weight,
        torch.rand(32, generator=torch.Generator().manual_seed(0)),
    )
    assert not fast._fast_path_ok(batch)
    _assert_same(fast, stock, batch)


def test_tanh_normal_sampler_matches_torchrl_distribution():
    torch.manual_seed(0)
    loc = (3 * torch.randn(512, 18)).requires_grad_()
    scale = (torch.rand(512, 18) + 0.05).requires_grad_()
    low, high = torch.full((18,), 0.025), torch.full((18,), 3.338)
    torch.manual_seed(1)
    a, lp = tanh_normal_rsample_and_log_prob(loc, scale, low, high)
    torch.manual_seed(1)
    a2, lp2 = TanhNormal(loc, scale, low=low, high=high).rsample_and_log_prob()
    torch.testing.assert_close(a, a2, rtol=0, atol=0)
    torch.testing.assert_close(lp, lp2, rtol=1e-6, atol=1e-5)
    g = torch.autograd.grad(a.sum() + lp.sum(), [loc, scale])
    g2 = torch.autograd.grad(a2.sum() + lp2.sum(), [loc, scale])
    for x, y in zip(g, g2, strict=True):
        torch.testing.assert_close(x, y, rtol=1e-6, atol=1e-5)
    assert bool(((a >= 0.025) & (a <= 3.338)).all())


def test_fast_soft_update_equals_stock_soft_update():
    fast, stock = _pair(SACAgentConfig(), seed=8)
    with torch.no_grad():
        for loss in (fast, stock):
            for p in loss.value_network_params.values(True, True):
                p.add_(1.0)
    up_f, up_s = FastSoftUpdate(fast, tau=0.1), SoftUpdate(stock, tau=0.1)
    with (
        torch.no_grad()
    ):  # init_ copied the online nets into the targets: make them differ again
        for loss in (fast, stock):
            for p in loss.target_value_network_params.values(True, True):
                p.mul_(0.5)
    for _ in range(3):
        up_f.step()
        up_s.step()
    for (k, a), (_, b) in zip(
        sorted(
            fast.target_value_network_params.items(True, True),
            key=lambda kv: str(kv[0]),
        ),
        sorted(
            stock.target_value_network_params.items(True, True),
            key=lambda kv: str(kv[0]),
        ),
        strict=False,
    ):
        torch.testing.assert_close(a, b, rtol=0, atol=0, msg=str(k))


def test_q_ensemble_keeps_each_network_initialisation():
    # a single Q module would make TorchRL redraw the copies uniformly between min and max
    fast, _ = _pair(SACAgentConfig(), seed=9)
    w = fast.qvalue_network_params["module", "0", "weight"]
    assert w.shape[0] == 2 and not torch.equal(w[0], w[1])
    assert w.std().item() == pytest.approx((2.0 / (OBS + 18)) ** 0.5, rel=0.02)


@pytest.mark.parametrize("version", ["v1", "v2"])
def test_agents_with_fast_and_stock_loss_stay_equal_over_updates(version):
    # ten full updates (Adam, target updates, learned alpha, cached parameter views) on both paths
    from torchrl_bier.agents.sac import make_sac_agent

    base = SACAgentConfig(num_cells=(64, 64), fixed_alpha=False)
    if version == "v2":
        base = base.replace(version="v2")
    states, infos = {}, {}
    for fast in (True, False):
        torch.manual_seed(0)
        agent = make_sac_agent(
            observation_spec_or_dim=OBS,
            action_spec=uuv_spec(),
            config=base.replace(fast_loss=fast),
            seed=0,
        )
        torch.manual_seed(1)
        infos[fast] = [
            agent.update(make_batch(64, OBS, uuv_spec(), seed=i)) for i in range(10)
        ]
        states[fast] = agent.loss_module.state_dict()
    assert set(states[True]) == set(states[False])
    for key, value in states[False].items():
        torch.testing.assert_close(
            states[True][key], value, rtol=1e-5, atol=1e-5, msg=key
        )
    for a, b in zip(infos[True], infos[False], strict=True):
        assert a.keys() == b.keys()
        for key in a:
            assert a[key] == pytest.approx(b[key], rel=1e-5, abs=1e-5), key


@pytest.mark.parametrize("version", ["v1", "v2"])
def test_three_q_networks_and_small_sizes(version):
    cfg = SACAgentConfig(num_cells=(32,), num_qvalue_nets=3, batch_size=12)
    if version == "v2":
        cfg = cfg.replace(version="v2", fixed_alpha=False)
    torch.manual_seed(0)
    spec = uuv_spec((5,))
    actor = make_actor(observation_dim=7, action_spec=spec, config=cfg)
    qs = [make_qvalue(observation_dim=7, action_dim=5, config=cfg) for _ in range(3)]
    value = make_value(observation_dim=7, config=cfg) if version == "v1" else None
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
    assert fast._fast_reason is None
    _assert_same(fast, stock, make_batch(12, 7, spec, seed=3))


def test_unsupported_structures_fall_back_to_the_stock_forward():
    import torch.nn as nn
    from torchrl.modules import ValueOperator

    cfg = SACAgentConfig(num_cells=(16,))
    torch.manual_seed(0)
    spec = uuv_spec((3,))
    actor = make_actor(observation_dim=4, action_spec=spec, config=cfg)

    class Concat(nn.Module):
        def __init__(self):
            super().__init__()
            self.net = nn.Sequential(
                nn.Linear(7, 16), nn.Dropout(0.0), nn.Linear(16, 1)
            )

        def forward(self, obs, act):
            return self.net(torch.cat([obs, act], -1))

    qs = [ValueOperator(Concat(), in_keys=["observation", "action"]) for _ in range(2)]
    value = make_value(observation_dim=4, config=cfg)
    fast = FastSACLoss(
        actor, qs, value, loss_function="l2", fixed_alpha=True, delay_qvalue=False
    )
    fast.make_value_estimator(gamma=0.99)
    stock = SACLoss(
        actor, qs, value, loss_function="l2", fixed_alpha=True, delay_qvalue=False
    )
    stock.make_value_estimator(gamma=0.99)
    stock.load_state_dict(fast.state_dict())
    assert fast._fast_reason is not None and "qvalue" in fast._fast_reason
    _assert_same(fast, stock, make_batch(8, 4, spec, seed=0))
