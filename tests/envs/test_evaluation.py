"""Evaluation: the metric functions against naive loops, masking of finished episodes, seeding,
controllers given as poles or as callables."""
import math

import pytest
import torch

from torchrl_bier.envs import make_uuv_env
from torchrl_bier.envs.evaluation import (
    episode_rmse,
    evaluate_controller,
    normalised_return,
    run_episodes,
)


def test_metrics_against_naive_loops():
    g = torch.Generator().manual_seed(0)
    e = torch.rand(7, 30, generator=g, dtype=torch.float64) * 0.3
    lengths = torch.randint(1, 31, (7,), generator=g)
    mask = torch.arange(30)[None, :] < lengths[:, None]
    rmse = episode_rmse(e, mask)
    ret = normalised_return(e, mask)
    for i in range(7):
        steps = [float(x) for x in e[i, : int(lengths[i])]]
        assert float(rmse[i]) == pytest.approx(math.sqrt(sum(x * x for x in steps) / len(steps)), rel=1e-12)
        assert float(ret[i]) == pytest.approx(sum(math.exp(-((10 * x) ** 2)) for x in steps) / len(steps),
                                              rel=1e-12)
    assert bool(((ret >= 0) & (ret <= 1)).all())


def test_metrics_time_dim_and_validation():
    e = torch.tensor([[0.0, 0.1], [0.2, 0.3]])
    torch.testing.assert_close(episode_rmse(e.T, dim=0), episode_rmse(e))
    torch.testing.assert_close(normalised_return(e, c2=0.0), torch.ones(2))
    with pytest.raises(ValueError, match="mask"):
        episode_rmse(e, torch.tensor([[True, True], [False, False]]))


def test_constant_error_pairs_rmse_with_return():
    e = torch.full((1, 500), 0.033)
    assert float(episode_rmse(e)) == pytest.approx(0.033)
    assert float(normalised_return(e)) == pytest.approx(math.exp(-0.33**2))


def test_run_episodes_masks_steps_after_the_end():
    env = make_uuv_env("train", num_envs=3, seed=5, max_episode_steps=12)
    poles = torch.full((18,), 0.9)
    out = run_episodes(env, poles, max_steps=20)
    assert out["length"].tolist() == [12, 12, 12]
    # reference: a plain rollout of exactly one episode with the same seed
    env.set_seed(5)
    td = env.reset()
    e = []
    for _ in range(12):
        td["action"] = poles.expand(3, 18)
        td = env.step(td)
        e.append(td["next", "e_l2"].reshape(3))
        td = env.step_mdp(td)
    e = torch.stack(e, -1)
    torch.testing.assert_close(out["rmse"], episode_rmse(e))
    torch.testing.assert_close(out["norm_return"], normalised_return(e))


def test_evaluate_controller_poles_and_callable_agree_and_seed_reproduces():
    poles = torch.full((18,), 0.8)

    def actor(td):
        td["action"] = poles.expand(td.batch_size[0], 18).clone()
        return td

    kw = dict(scenario="s2", num_episodes=6, seed=11)
    a = evaluate_controller(poles, **kw)
    b = evaluate_controller(actor, **kw)
    c = evaluate_controller(poles, scenario="s2", num_episodes=6, seed=12)
    torch.testing.assert_close(a["rmse"], b["rmse"])
    torch.testing.assert_close(a["norm_return"], b["norm_return"])
    assert not torch.equal(a["rmse"], c["rmse"])
    assert a["num_episodes"] == 6 and a["rmse"].shape == (6,)
    assert a["rmse_mean"] == pytest.approx(float(a["rmse"].mean()))
    assert a["norm_return_std"] == pytest.approx(float(a["norm_return"].std(unbiased=False)))
    assert 0.0 <= a["success_rate"] <= 1.0


def test_scenarios_with_the_same_distribution_get_new_draws():
    poles = torch.full((18,), 1.0)
    base = evaluate_controller(poles, scenario="baseline", num_episodes=4, seed=0)
    s2 = evaluate_controller(poles, scenario="s2", num_episodes=4, seed=0)
    assert not torch.allclose(base["rmse"], s2["rmse"])


def test_env_kwargs_reach_the_environment():
    seen = []

    def actor(td):
        seen.append(td["observation"][:, :18].clone())
        td["action"] = torch.full((td.batch_size[0], 18), 1.0)
        return td

    evaluate_controller(actor, scenario="s1", num_episodes=2, seed=0, normalize_observation=True,
                        max_episode_steps=3)
    assert len(seen) == 3  # max_episode_steps reached the base env
    assert bool((seen[0] == 0).all())  # normalised mid-range default poles


def test_evaluate_controller_in_chunks():
    out = evaluate_controller(torch.full((18,), 1.0), scenario="s1", num_episodes=5, num_envs=2, seed=0)
    assert out["rmse"].shape == (5,) and torch.isfinite(out["rmse"]).all()


def test_evaluate_controller_validation():
    with pytest.raises(ValueError, match="num_episodes"):
        evaluate_controller(torch.ones(18), scenario="s1", num_episodes=0)
    with pytest.raises(ValueError, match="poles"):
        evaluate_controller(torch.full((18,), 10.0), scenario="s1", num_episodes=1)
    with pytest.raises(ValueError, match="scenario"):
        evaluate_controller(torch.ones(18), scenario="s9", num_episodes=1)


def test_evaluate_a_torchrl_actor_reading_the_observation():
    from tensordict.nn import TensorDictModule

    from torchrl_bier.envs import PIDConfig

    torch.manual_seed(0)
    net = torch.nn.Sequential(torch.nn.Linear(126, 18), torch.nn.Sigmoid())
    lo, hi = PIDConfig.tau_min, PIDConfig.tau_max

    class Scale(torch.nn.Module):
        def forward(self, obs):
            return lo + (hi - lo) * net(obs * 1e-3)

    actor = TensorDictModule(Scale(), in_keys=["observation"], out_keys=["action"])
    out = evaluate_controller(actor, scenario="s1", num_episodes=3, seed=0)
    assert torch.isfinite(out["rmse"]).all() and out["rmse"].shape == (3,)
    assert not out["rmse"].requires_grad and not out["norm_return"].requires_grad  # run under no_grad
