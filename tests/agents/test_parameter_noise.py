"""AdaptiveParameterNoise: the adaptation rule, the distance, what is perturbed, reproducibility."""

import copy
import math

import pytest
import torch
from tensordict import TensorDict
from torch import nn
from torchrl.data import Bounded
from torchrl.envs.utils import ExplorationType, set_exploration_type

from torchrl_bier.agents.parameter_noise import (
    AdaptiveParameterNoise,
    ParameterNoiseConfig,
)
from torchrl_bier.agents.sac import SACAgentConfig, make_actor

LOW, HIGH = 0.025, 3.338


def _actor(seed=0, obs=6, act=4, layer_norm=True):
    torch.manual_seed(seed)
    return make_actor(
        observation_dim=obs,
        action_spec=Bounded(low=LOW, high=HIGH, shape=(act,)),
        config=SACAgentConfig(num_cells=(32, 32), layer_norm=layer_norm),
    )


def _det(module, obs):
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        return module(TensorDict({"observation": obs}, obs.shape[:1]))["action"]


def test_paper_defaults():
    noise = AdaptiveParameterNoise(_actor(), seed=0)
    assert (noise.sigma_init, noise.delta, noise.alpha) == (0.6, 0.1, 1.01)
    assert ParameterNoiseConfig() == ParameterNoiseConfig(
        sigma_init=0.6, delta=0.1, alpha=1.01
    )
    assert (
        noise.sigma == 0.6 and noise.num_resamples == 1
    )  # perturbed from the first step


def test_update_sigma_rule_on_controlled_distances():
    noise = AdaptiveParameterNoise(
        _actor(), sigma_init=0.5, delta=0.1, alpha=1.01, seed=0
    )
    assert noise.update_sigma(0.05) == pytest.approx(0.5 * 1.01)  # d < delta: grow
    assert noise.update_sigma(0.2) == pytest.approx(0.5)  # d > delta: shrink
    assert noise.update_sigma(0.1) == pytest.approx(
        0.5 / 1.01
    )  # d == delta: shrink (not <)
    for _ in range(100):
        noise.update_sigma(0.0)
    assert noise.sigma == pytest.approx(0.5 / 1.01 * 1.01**100, rel=1e-9)
    assert noise.num_adapts == 103 and noise.last_distance == 0.0
    with pytest.raises(ValueError, match="distance"):
        noise.update_sigma(float("nan"))


def test_adapt_grows_tiny_sigma_and_shrinks_huge_sigma():
    obs = torch.randn(256, 6, generator=torch.Generator().manual_seed(0))
    small = AdaptiveParameterNoise(_actor(), sigma_init=1e-6, seed=0)
    d = small.adapt(obs)
    assert d < 0.1 and small.sigma == pytest.approx(1e-6 * 1.01)
    big = AdaptiveParameterNoise(_actor(), sigma_init=5.0, seed=0)
    d = big.adapt(obs)
    assert d > 0.1 and big.sigma == pytest.approx(5.0 / 1.01)
    # d for an unperturbed copy is 0
    assert small.distance(obs, copy.deepcopy(small.actor)) == 0.0


def test_distance_matches_naive_reference_in_tanh_space():
    actor = _actor(1)
    noise = AdaptiveParameterNoise(actor, sigma_init=0.05, seed=3)
    obs = torch.randn(100, 6, generator=torch.Generator().manual_seed(1))
    a, b = _det(actor, obs), _det(noise.policy, obs)
    u_a = 2 * (a - LOW) / (HIGH - LOW) - 1
    u_b = 2 * (b - LOW) / (HIGH - LOW) - 1
    n_dims = a.shape[-1]
    naive = math.sqrt(
        sum(((u_b[:, i] - u_a[:, i]) ** 2).mean().item() for i in range(n_dims))
        / n_dims
    )
    assert noise.distance(obs) == pytest.approx(naive, rel=1e-5)
    action_space = AdaptiveParameterNoise(
        actor, sigma_init=0.05, seed=3, distance_space="action"
    )
    assert action_space.distance(obs) == pytest.approx(
        naive * (HIGH - LOW) / 2, rel=1e-4
    )
    # deterministic actions in tanh space are tanh(loc)
    with torch.no_grad():
        loc = actor.module[0](TensorDict({"observation": obs}, [100]))["loc"]
    torch.testing.assert_close(u_a, torch.tanh(loc), rtol=1e-4, atol=1e-5)


def test_perturbs_linear_layers_only_and_leaves_the_actor_untouched():
    actor = _actor()
    before = {k: v.clone() for k, v in actor.state_dict().items()}
    noise = AdaptiveParameterNoise(actor, sigma_init=0.3, seed=0)
    noise.adapt(torch.randn(32, 6))
    noise.resample()
    assert all(torch.equal(before[k], v) for k, v in actor.state_dict().items())
    src, dst = dict(actor.named_modules()), dict(noise.policy.named_modules())
    n_linear = 0
    for name, module in src.items():
        if isinstance(module, nn.Linear):
            diff = dst[name].weight - module.weight
            # sigma * N(0, 1) on every entry
            assert diff.std().item() == pytest.approx(0.3, rel=0.25)
            assert not torch.equal(dst[name].bias, module.bias)
            n_linear += 1
        elif isinstance(module, nn.LayerNorm):
            assert torch.equal(dst[name].weight, module.weight) and torch.equal(
                dst[name].bias, module.bias
            )
    assert n_linear == 3
    with_ln = AdaptiveParameterNoise(
        actor, sigma_init=0.3, seed=0, perturb_layer_norm=True
    )
    ln = [n for n, m in src.items() if isinstance(m, nn.LayerNorm)][0]
    assert not torch.equal(
        dict(with_ln.policy.named_modules())[ln].weight, src[ln].weight
    )


def test_perturbation_statistics_over_all_weights():
    actor = _actor(obs=64, act=8)
    noise = AdaptiveParameterNoise(actor, sigma_init=0.2, seed=1)
    diffs = torch.cat(
        [
            (p2 - p1).flatten()
            for (n, p1), (_, p2) in zip(
                actor.named_parameters(), noise.policy.named_parameters(), strict=False
            )
            if p1.dim() == 2
        ]
    )
    assert diffs.std().item() == pytest.approx(0.2, rel=0.02)
    assert abs(diffs.mean().item()) < 4 * 0.2 / math.sqrt(diffs.numel())


def test_resample_follows_the_current_actor():
    actor = _actor()
    noise = AdaptiveParameterNoise(actor, sigma_init=1e-8, seed=0)
    with torch.no_grad():
        for p in actor.parameters():
            p.add_(1.0)
    obs = torch.randn(8, 6)
    assert not torch.allclose(_det(noise.policy, obs), _det(actor, obs), atol=1e-4)
    noise.resample()
    torch.testing.assert_close(
        _det(noise.policy, obs), _det(actor, obs), rtol=1e-4, atol=1e-4
    )


def test_same_seed_same_perturbations_and_state_dict_round_trip():
    obs = torch.randn(16, 6, generator=torch.Generator().manual_seed(2))
    a = AdaptiveParameterNoise(_actor(), seed=11)
    b = AdaptiveParameterNoise(_actor(), seed=11)
    assert torch.equal(_det(a.policy, obs), _det(b.policy, obs))
    a.adapt(obs)
    a.resample()
    state = a.state_dict()
    c = AdaptiveParameterNoise(_actor(), seed=999)
    c.load_state_dict(state)
    assert (
        c.sigma == a.sigma
        and c.num_resamples == a.num_resamples == 2
        and c.num_adapts == 1
    )
    assert torch.equal(
        _det(c.policy, obs), _det(a.policy, obs)
    )  # the perturbation in use
    for noise in (a, c):
        noise.adapt(obs)
        noise.resample()
    assert c.sigma == a.sigma
    assert torch.equal(
        _det(c.policy, obs), _det(a.policy, obs)
    )  # the next perturbations too
    with pytest.raises(ValueError, match="missing"):
        c.load_state_dict({"sigma": 1.0})


def test_policy_samples_within_bounds_and_forward_delegates():
    noise = AdaptiveParameterNoise(_actor(), sigma_init=2.0, seed=0)
    td = TensorDict({"observation": 10 * torch.randn(64, 6)}, [64])
    out = noise(td.clone())
    assert bool(((out["action"] >= LOW) & (out["action"] <= HIGH)).all())
    assert "action_log_prob" in out.keys()


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(sigma_init=0.0), "sigma_init"),
        (dict(delta=-0.1), "delta"),
        (dict(alpha=1.0), "alpha"),
        (dict(alpha=0.5), "alpha"),
        (dict(distance_space="raw"), "distance_space"),
    ],
)
def test_bad_arguments(kwargs, field):
    with pytest.raises(ValueError, match=field):
        AdaptiveParameterNoise(_actor(), **kwargs)


def test_adapt_rejects_bad_observations():
    noise = AdaptiveParameterNoise(_actor(), seed=0)
    with pytest.raises(ValueError, match="observations"):
        noise.adapt(torch.zeros(0, 6))


def test_collector_sees_each_new_perturbation():
    from torchrl.collectors import Collector
    from torchrl.envs import GymEnv

    env = GymEnv("Pendulum-v1")
    actor = make_actor(
        observation_dim=3,
        action_spec=env.action_spec,
        config=SACAgentConfig(num_cells=(16, 16)),
    )
    noise = AdaptiveParameterNoise(actor, seed=0)
    collector = Collector(
        env,
        noise.policy,
        frames_per_batch=10,
        total_frames=30,
        auto_register_policy_transforms=False,
    )
    seen = []
    for data in collector:
        assert bool((data["action"].abs() <= 2.0).all())
        seen.append([p.clone() for p in collector.policy.parameters()])
        noise.resample()  # in place: the collector's policy is the same module
        for p_c, p_n in zip(
            collector.policy.parameters(), noise.policy.parameters(), strict=True
        ):
            assert torch.equal(p_c, p_n)
    collector.shutdown()
    assert not torch.equal(seen[0][0], seen[1][0])
