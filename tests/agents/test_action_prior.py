"""The actor prior toward a = 0 (SACAgentConfig.action_prior): its term, its pull, its limits."""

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

OBS = 126
pytestmark = pytest.mark.filterwarnings("ignore:No target network updater")


def _loss(version: str, prior: float, seed: int = 0):
    torch.manual_seed(seed)
    cfg = SACAgentConfig(
        version=version, num_cells=(32, 32), action_prior=prior, fixed_alpha=True
    )
    actor = make_actor(observation_dim=OBS, action_spec=uuv_spec(), config=cfg)
    qs = [make_qvalue(observation_dim=OBS, action_dim=18, config=cfg) for _ in range(2)]
    value = make_value(observation_dim=OBS, config=cfg) if version == "v1" else None
    loss = make_sac_loss(
        actor=actor,
        qvalue_networks=qs,
        value_network=value,
        config=cfg,
        action_spec=actor.spec,
    )
    loss.make_value_estimator(gamma=0.99)
    return loss, actor


def _actor_loss(loss, batch, seed=1):
    torch.manual_seed(seed)
    return loss(batch.clone())["loss_actor"]


@pytest.mark.parametrize("version", ["v1", "v2"])
def test_the_prior_adds_lambda_times_the_q_scale_times_the_squared_squashed_mean(
    version,
):
    batch = make_batch(64, OBS, uuv_spec(), seed=3)
    plain, actor = _loss(version, 0.0)
    losses = {}
    for lam in (0.5, 1.0):
        with_prior, _ = _loss(version, lam)
        losses[lam] = _actor_loss(with_prior, batch)
    base = _actor_loss(plain, batch)
    # linear in lambda, and the term is lambda x S x mean(tanh(mu)^2) with S > 0
    d1, d05 = losses[1.0] - base, losses[0.5] - base
    torch.testing.assert_close(d05, 0.5 * d1, rtol=1e-4, atol=1e-5)
    with torch.no_grad():
        net = actor.module[0].module  # the actor's MLP + NormalParamExtractor
        loc, _ = net(batch["observation"])
        squashed = torch.tanh(loc).pow(2).mean()
    scale = d1 / squashed  # S = mean|min_j Q_j(s, a_pi)|: positive, finite
    assert 0 < scale.item() < float("inf")


def test_training_on_the_prior_alone_pulls_the_mean_action_to_the_centre():
    loss, actor = _loss("v2", 50.0)
    batch = make_batch(128, OBS, uuv_spec(), seed=4)
    opt = torch.optim.Adam(actor.parameters(), lr=1e-3)
    net = actor.module[0].module

    def centre_distance():
        with torch.no_grad():
            return torch.tanh(net(batch["observation"])[0]).pow(2).mean().item()

    before = centre_distance()
    for step in range(40):
        opt.zero_grad()
        _actor_loss(loss, batch, seed=step).backward()
        opt.step()
    assert centre_distance() < 0.5 * before


def test_the_prior_is_refused_where_it_would_be_lost():
    with pytest.raises(ValueError, match="action_prior.*fast_loss=True"):
        SACAgentConfig(action_prior=0.1, fast_loss=False).validate()
    with pytest.raises(ValueError, match="action_prior must be >= 0|action_prior"):
        SACAgentConfig(action_prior=-1.0).validate()
    loss, _ = _loss("v2", 0.1)
    batch = make_batch(16, OBS, uuv_spec(), seed=0).reshape(4, 4)  # 2-D: stock forward
    with pytest.raises(ValueError, match="no prior term"):
        loss(batch)
