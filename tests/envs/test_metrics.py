"""Evaluation: the metric functions against naive loops, masking of finished episodes, seeding,
controllers given as poles or as callables, the full horizon against the terminating reading."""

import math

import pytest
import torch

from torchrl_bier.envs import Scenario, make_uuv_env
from torchrl_bier.envs.metrics import (
    episode_rmse,
    evaluate_controller,
    mean_step_rmse,
    normalised_return,
    run_episodes,
    time_to_success,
)

# : level, at rest, zero set point, still water: a PID holds the vehicle within the
# threshold from step 1
STILL = Scenario(
    name="still",
    setpoint=((0.0, 0.0),),
    orientation=((0.0, 0.0),),
    current_speed=((0.0, 0.0),),
)


def test_metrics_against_naive_loops():
    g = torch.Generator().manual_seed(0)
    e = torch.rand(7, 30, generator=g, dtype=torch.float64) * 0.3
    lengths = torch.randint(1, 31, (7,), generator=g)
    mask = torch.arange(30)[None, :] < lengths[:, None]
    rmse = episode_rmse(e, mask)
    rmse_step = mean_step_rmse(e, mask)
    ret = normalised_return(e, mask)
    for i in range(7):
        steps = [float(x) for x in e[i, : int(lengths[i])]]
        assert float(rmse[i]) == pytest.approx(
            math.sqrt(sum(x * x for x in steps) / len(steps)), rel=1e-12
        )
        assert float(rmse_step[i]) == pytest.approx(
            sum(x / math.sqrt(6) for x in steps) / len(steps), rel=1e-12
        )
        assert float(ret[i]) == pytest.approx(
            sum(math.exp(-((10 * x) ** 2)) for x in steps) / len(steps), rel=1e-12
        )
    assert bool(((ret >= 0) & (ret <= 1)).all())


def test_metrics_time_dim_and_validation():
    e = torch.tensor([[0.0, 0.1], [0.2, 0.3]])
    torch.testing.assert_close(episode_rmse(e.T, dim=0), episode_rmse(e))
    torch.testing.assert_close(normalised_return(e, c2=0.0), torch.ones(2))
    with pytest.raises(ValueError, match="mask"):
        episode_rmse(e, torch.tensor([[True, True], [False, False]]))


def test_step_rmse_is_the_mean_of_per_step_rmse_over_six_components():
    g = torch.Generator().manual_seed(1)
    errors = torch.randn(3, 40, 6, generator=g, dtype=torch.float64) * 0.1
    naive = [
        sum(math.sqrt(sum(float(x) ** 2 for x in errors[i, t]) / 6) for t in range(40))
        / 40
        for i in range(3)
    ]
    got = mean_step_rmse(errors.norm(dim=-1))
    assert got.tolist() == pytest.approx(naive, rel=1e-12)
    # reading (b) is never above reading (a) / sqrt(6) (Jensen), equal for a constant error
    assert bool((got <= episode_rmse(errors.norm(dim=-1)) / math.sqrt(6) + 1e-15).all())
    with pytest.raises(ValueError, match="num_components"):
        mean_step_rmse(errors.norm(dim=-1), num_components=0)


def test_time_to_success_against_a_naive_scan():
    g = torch.Generator().manual_seed(2)
    success = torch.rand(20, 15, generator=g) < 0.1
    lengths = torch.randint(1, 16, (20,), generator=g)
    mask = torch.arange(15)[None, :] < lengths[:, None]
    got = time_to_success(success, mask).tolist()
    for i in range(20):
        hits = [t + 1 for t in range(int(lengths[i])) if bool(success[i, t])]
        assert got[i] == (hits[0] if hits else -1)
    torch.testing.assert_close(
        time_to_success(success.T, mask.T, dim=0), time_to_success(success, mask)
    )


def test_constant_error_pairs_rmse_with_return():
    e = torch.full((1, 500), 0.033)
    assert float(episode_rmse(e)) == pytest.approx(0.033)
    assert float(normalised_return(e)) == pytest.approx(math.exp(-(0.33**2)))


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
    assert a["norm_return_std"] == pytest.approx(
        float(a["norm_return"].std(unbiased=False))
    )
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

    evaluate_controller(
        actor,
        scenario="s1",
        num_episodes=2,
        seed=0,
        normalize_observation=True,
        max_episode_steps=3,
    )
    assert len(seen) == 3  # max_episode_steps reached the base env
    assert bool((seen[0] == 0).all())  # normalised mid-range default poles


def test_evaluate_controller_in_chunks():
    out = evaluate_controller(
        torch.full((18,), 1.0), scenario="s1", num_episodes=5, num_envs=2, seed=0
    )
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
    assert (
        not out["rmse"].requires_grad and not out["norm_return"].requires_grad
    )  # run under no_grad


def _naive_episode(env, poles, steps):
    """Reference: a plain loop over ``steps`` steps, lists of floats per vehicle."""
    td = env.reset()
    n = env.batch_size[0]
    e, ins = [[] for _ in range(n)], [[] for _ in range(n)]
    for _ in range(steps):
        td["action"] = poles.expand(n, 18)
        td = env.step(td)
        for i in range(n):
            e[i].append(float(td["next", "e_l2"][i]))
            ins[i].append(int(td["next", "in_threshold_steps"][i]))
        td = env.step_mdp(td)
    return e, ins


def test_a_settling_controller_gets_the_full_horizon_average():
    poles = torch.full((18,), 0.5)  # settles and succeeds on the training distribution
    env = make_uuv_env("train", num_envs=3, seed=3, terminate_on_success=False)
    e, ins = _naive_episode(env, poles, 500)
    first = [next((t + 1 for t, k in enumerate(c) if k >= 100), -1) for c in ins]
    assert all(
        100 <= f < 500 for f in first
    )  # every episode succeeds before the horizon
    full = [sum(math.exp(-((10 * x) ** 2)) for x in ep) / 500 for ep in e]
    until = [
        sum(math.exp(-((10 * x) ** 2)) for x in ep[:f]) / f
        for ep, f in zip(e, first, strict=True)
    ]
    # the default runs a training (terminating) env to the horizon too, with the same result
    for terminating in (True, False):
        env = make_uuv_env(
            "train", num_envs=3, seed=3, terminate_on_success=terminating
        )
        out = run_episodes(env, poles)
        assert out["length"].tolist() == [500] * 3
        assert out["norm_return"].tolist() == pytest.approx(full, rel=1e-5)
        assert out["rmse_step"].tolist() == pytest.approx(
            [sum(ep) / 500 / math.sqrt(6) for ep in e], rel=1e-5
        )
        assert out["success"].all() and out["time_to_success"].tolist() == first
        env.set_seed(3)
        ended = run_episodes(env, poles, terminate_on_success=True)
        assert (
            ended["length"].tolist() == first
            and ended["time_to_success"].tolist() == first
        )
        assert ended["norm_return"].tolist() == pytest.approx(until, rel=1e-5)
        # the training return: tracking rewards, then the bonus alone on the success step
        paid = [
            sum(40 * math.exp(-((10 * x) ** 2)) for x in ep[: f - 1]) + 1000.0
            for ep, f in zip(e, first, strict=True)
        ]
        assert ended["return"].tolist() == pytest.approx(paid, rel=1e-5)
    # the settled steps count: the full-horizon average is the higher one here
    assert all(f > u for f, u in zip(full, until, strict=True))


@pytest.mark.parametrize("horizon,expected", [(99, -1), (100, 100), (140, 100)])
def test_success_and_time_to_success_on_a_constructed_case(horizon, expected):
    # in still water at the set point every |e_i| stays within 0.05: success exactly at step 100
    env = make_uuv_env(
        STILL, num_envs=2, seed=0, max_episode_steps=horizon, terminate_on_success=False
    )
    out = run_episodes(env, torch.full((18,), 0.5))
    assert out["time_to_success"].tolist() == [expected] * 2
    assert (
        out["success"].tolist() == [expected > 0] * 2
        and out["length"].tolist() == [horizon] * 2
    )


def test_evaluate_controller_full_horizon_and_terminating_reading():
    poles = torch.full((18,), 0.5)
    full = evaluate_controller(poles, scenario="s1", num_episodes=3, seed=4)
    ended = evaluate_controller(
        poles, scenario="s1", num_episodes=3, seed=4, terminate_on_success=True
    )
    assert not full["terminate_on_success"] and ended["terminate_on_success"]
    assert full["length"].tolist() == [500] * 3
    # the same episodes: success at the same step under both readings, the episode ends there in one
    torch.testing.assert_close(full["time_to_success"], ended["time_to_success"])
    assert ended["length"].tolist() == ended["time_to_success"].tolist()
    tts = full["time_to_success"].double()
    assert full["success_rate"] == 1.0 and full[
        "time_to_success_mean"
    ] == pytest.approx(float(tts.mean()))
    assert full["rmse_step_mean"] == pytest.approx(
        float(full["rmse_step"].double().mean())
    )
    assert full["rmse_step_std"] == pytest.approx(
        float(full["rmse_step"].double().std(unbiased=False))
    )
    # training return of the terminating reading: the tracking rewards, then 1000 on the
    # success step
    assert float(ended["return"].min()) > 1000.0
    never = evaluate_controller(
        poles, scenario="s1", num_episodes=2, seed=4, max_episode_steps=50
    )
    assert never["success_rate"] == 0.0 and math.isnan(never["time_to_success_mean"])
    assert never["time_to_success"].tolist() == [-1, -1]
    with pytest.raises(TypeError, match="terminate_on_success"):
        evaluate_controller(
            poles, scenario="s1", num_episodes=1, terminate_on_success="yes"
        )
