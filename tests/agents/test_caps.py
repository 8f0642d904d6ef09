"""CAPS smoothness on the actor's mean (agent.caps_temporal / caps_spatial / caps_sigma)."""

import pytest
import torch

from tests.agents.helpers import make_batch, uuv_spec
from torchrl_bier.agents.sac import (
    SACAgentConfig,
    make_actor,
    make_qvalue,
    make_sac_loss,
    make_value,
)

OBS = 40
pytestmark = pytest.mark.filterwarnings("ignore:No target network updater")


def _loss(version, seed=0, **caps):
    torch.manual_seed(seed)
    cfg = SACAgentConfig(version=version, num_cells=(32, 32), fixed_alpha=True, **caps)
    actor = make_actor(observation_dim=OBS, action_spec=uuv_spec(), config=cfg)
    qs = [make_qvalue(observation_dim=OBS, action_dim=18, config=cfg) for _ in range(2)]
    value = make_value(observation_dim=OBS, config=cfg) if version == "v1" else None
    loss = make_sac_loss(
        actor=actor, qvalue_networks=qs, value_network=value, config=cfg
    )
    return loss, actor


def _out(loss, batch, seed=5):
    torch.manual_seed(seed)
    return loss(batch.clone())


def _reference(actor, batch, *, temporal, spatial, sigma, seed=5, plain=None):
    """The CAPS term from the actor's own MLP: mu = tanh(loc); the spatial noise is the
    draw that follows the plain loss's draws (replayed from the same seed)."""
    net = actor.module[0].module  # nn.Sequential(MLP, NormalParamExtractor)
    torch.manual_seed(seed)
    plain(batch.clone())  # consume the plain loss's random draws
    obs = batch["observation"]
    noise = torch.randn_like(obs)
    with torch.no_grad():
        mu = torch.tanh(net(obs)[0])
        mu_next = torch.tanh(net(batch["next", "observation"])[0])
        mu_noisy = torch.tanh(net(obs + sigma * noise)[0])
    l_t = torch.sqrt(((mu - mu_next) ** 2).sum(-1)).mean()
    l_s = torch.sqrt(((mu - mu_noisy) ** 2).sum(-1)).mean()
    return temporal * l_t + spatial * l_s


@pytest.mark.parametrize("version", ["v1", "v2"])
@pytest.mark.parametrize(
    "temporal, spatial, sigma", [(0.7, 0.0, 0.05), (0.0, 2.0, 0.3), (0.5, 1.5, 0.1)]
)
def test_the_actor_loss_grows_by_exactly_the_caps_term(
    version, temporal, spatial, sigma
):
    batch = make_batch(64, OBS, uuv_spec(), seed=2)
    plain, actor = _loss(version)
    caps, _ = _loss(
        version, caps_temporal=temporal, caps_spatial=spatial, caps_sigma=sigma
    )
    base = _out(plain, batch)
    out = _out(caps, batch)
    ref = _reference(
        actor, batch, temporal=temporal, spatial=spatial, sigma=sigma, plain=plain
    )
    assert float(ref) > 0
    torch.testing.assert_close(
        out["loss_actor"] - base["loss_actor"], ref, rtol=1e-5, atol=1e-6
    )
    # the other losses are untouched
    for key in ("loss_qvalue", "loss_alpha", "entropy"):
        torch.testing.assert_close(out[key], base[key], rtol=0, atol=0)


@pytest.mark.parametrize("version", ["v1", "v2"])
def test_zero_weights_give_todays_loss_bitwise(version):
    batch = make_batch(32, OBS, uuv_spec(), seed=3)
    plain, _ = _loss(version)
    off, _ = _loss(version, caps_temporal=0.0, caps_spatial=0.0, caps_sigma=0.9)
    a, b = _out(plain, batch), _out(off, batch)
    for key in a.keys():
        assert torch.equal(a[key], b[key]), key
    # and no random draw was added: the next draw is the same
    torch.manual_seed(5)
    off(batch.clone())
    after_off = torch.rand(3)
    torch.manual_seed(5)
    plain(batch.clone())
    assert torch.equal(after_off, torch.rand(3))


def test_the_caps_gradient_reaches_the_actor_only_and_pulls_toward_smoothness():
    batch = make_batch(64, OBS, uuv_spec(), seed=4)
    caps, actor = _loss("v2", caps_temporal=1.0)
    plain, _ = _loss("v2")
    grads = {}
    for name, loss in (("caps", caps), ("plain", plain)):
        out = _out(loss, batch)
        for p in loss.parameters():
            p.grad = None
        out["loss_qvalue"].backward(retain_graph=True)
        q_grad = [p.grad.clone() for p in loss.qvalue_network_params.values(True, True)]
        grads[name] = q_grad
    for a, b in zip(grads["caps"], grads["plain"], strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=0)
    # steps on the CAPS term alone shrink the temporal distance
    net = actor.module[0].module
    opt = torch.optim.SGD(net.parameters(), lr=0.05)
    obs, nxt = batch["observation"], batch["next", "observation"]

    def dist():
        return (torch.tanh(net(obs)[0]) - torch.tanh(net(nxt)[0])).norm(dim=-1).mean()

    before = float(dist().detach())
    for _ in range(20):
        opt.zero_grad()
        (_out(caps, batch)["loss_actor"] - _out(plain, batch)["loss_actor"]).backward()
        opt.step()
    assert float(dist().detach()) < 0.8 * before


def test_caps_options_are_checked():
    with pytest.raises(ValueError, match="caps_temporal"):
        SACAgentConfig(caps_temporal=-1.0)
    with pytest.raises(ValueError, match="caps_sigma"):
        SACAgentConfig(caps_sigma=0.0)
    with pytest.raises(ValueError, match="caps_spatial=0.5 needs fast_loss=True"):
        SACAgentConfig(caps_spatial=0.5, fast_loss=False)


def test_a_batch_off_the_fast_path_is_refused_with_caps():
    caps, _ = _loss("v2", caps_spatial=1.0)
    batch = make_batch(16, OBS, uuv_spec(), seed=1)
    batch["priority_weight"] = torch.ones(16)
    with pytest.raises(ValueError, match="caps_spatial=1.0"):
        caps(batch)
