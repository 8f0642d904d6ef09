"""Control effort and smoothness (torchrl_bier/envs/control_quality.py) against naive loops
and invariants, and their use in run_episodes / evaluate_controller."""

import math

import numpy as np
import pytest
import torch

from torchrl_bier.envs import fixed_pid_poles, make_uuv_env, run_episodes
from torchrl_bier.envs.control_quality import (
    STEADY_STATE_WINDOW,
    frequency_score,
    steady_state,
    thruster_power,
    wrench_effort,
    wrench_rate,
)
from torchrl_bier.envs.metrics import control_quality_summary, evaluate_controller
from torchrl_bier.envs.params import RexROV2Params


def _naive_rate(w: np.ndarray, start: int, stop: int) -> list[float]:
    out = []
    for d in range(6):
        total = 0.0
        for t in range(
            start, stop
        ):  # steps start+1..stop (from 1) against the previous
            total += abs(w[t, d] - w[t - 1, d])
        out.append(total / (stop - start))
    return out


def _naive_score(w: np.ndarray, start: int, stop: int) -> list[float]:
    """The amplitude-weighted mean frequency over Nyquist, with a direct DFT sum."""
    x = w[start - 1 : stop]
    n = len(x)
    hann = [0.5 - 0.5 * math.cos(2 * math.pi * i / (n - 1)) for i in range(n)]
    out = []
    for d in range(6):
        mean = sum(x[:, d]) / n
        y = [(x[i, d] - mean) * hann[i] for i in range(n)]
        num = den = 0.0
        for k in range(1, n // 2 + 1):
            re = sum(y[i] * math.cos(2 * math.pi * k * i / n) for i in range(n))
            im = sum(y[i] * math.sin(2 * math.pi * k * i / n) for i in range(n))
            amp = math.hypot(re, im)
            num += (k / n) * amp
            den += amp
        out.append(num / (0.5 * den))
    return out


def _random_wrench(seed: int, steps: int = 80) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    walk = torch.randn(steps, 6, generator=g, dtype=torch.float64).cumsum(0)
    return walk * torch.tensor([300.0, 200, 100, 20, 30, 40], dtype=torch.float64)


@pytest.mark.parametrize("seed", [0, 1])
def test_against_naive_loops(seed):
    w = _random_wrench(seed)
    start, stop = 11, 70
    a = w.numpy()
    np.testing.assert_allclose(
        wrench_rate(w, (start, stop)).numpy(), _naive_rate(a, start, stop), rtol=1e-12
    )
    np.testing.assert_allclose(
        frequency_score(w, (start, stop)).numpy(),
        _naive_score(a, start, stop),
        rtol=1e-9,
    )
    effort = [sum(abs(a[t, d]) for t in range(len(a))) / len(a) for d in range(6)]
    np.testing.assert_allclose(wrench_effort(w).numpy(), effort, rtol=1e-12)
    params = RexROV2Params()
    pinv = np.linalg.pinv(params.thruster_allocation_matrix)
    power = 0.0
    for t in range(len(a)):
        for j in range(pinv.shape[0]):
            f = sum(pinv[j, i] * a[t, i] for i in range(6))
            power += (abs(f) / params.max_thrust) ** 1.5
    got = thruster_power(w, torch.tensor(pinv), params.max_thrust)
    assert float(got) == pytest.approx(power / len(a), rel=1e-10)


def test_batch_dimensions_match_a_loop_over_traces():
    w = torch.stack([_random_wrench(s) for s in range(3)])
    for fn in (wrench_rate, frequency_score):
        batched = fn(w, (5, 60))
        for i in range(3):
            torch.testing.assert_close(batched[i], fn(w[i], (5, 60)))


def test_a_constant_wrench_has_no_rate_and_the_lowest_score():
    w = torch.tensor([800.0, -120, 40, 3, -7, 11]).expand(500, 6)
    assert torch.equal(wrench_rate(w), torch.zeros(6))
    assert torch.equal(frequency_score(w), torch.zeros(6))
    other = _random_wrench(3, steps=500)
    assert bool((frequency_score(other) > 0).all())


def test_a_faster_sinusoid_scores_higher():
    t = torch.arange(500.0, dtype=torch.float64)[:, None].expand(500, 6)
    freqs = (0.005, 0.02, 0.05, 0.1, 0.2, 0.3, 0.45)
    scores = [float(frequency_score(torch.sin(2 * math.pi * f * t))[0]) for f in freqs]
    assert scores == sorted(scores) and len(set(scores)) == len(scores)
    for f, s in zip(freqs[1:], scores[1:], strict=True):  # about 2 f (f over Nyquist)
        assert s == pytest.approx(2 * f, rel=0.05)
    # a wrench that alternates at every step: the highest score
    alt = torch.tensor([1.0, -1.0]).repeat(250)[:, None].expand(500, 6)
    assert float(frequency_score(alt)[0]) == pytest.approx(1.0, abs=0.01)
    assert float(frequency_score(alt)[0]) > max(scores)


@pytest.mark.parametrize("scale", [1e-3, 7.5, 1e4])
def test_scaling_is_linear_in_effort_and_rate_and_leaves_the_score(scale):
    w = _random_wrench(4, steps=500)
    pinv = torch.eye(6, dtype=torch.float64)
    torch.testing.assert_close(wrench_effort(scale * w), scale * wrench_effort(w))
    torch.testing.assert_close(wrench_rate(scale * w), scale * wrench_rate(w))
    torch.testing.assert_close(frequency_score(scale * w), frequency_score(w))
    torch.testing.assert_close(
        thruster_power(scale * w, pinv, 1.0), scale**1.5 * thruster_power(w, pinv, 1.0)
    )


def test_window_and_shape_validation():
    w = torch.zeros(10, 6)
    assert steady_state(w, (1, 10)).shape == (10, 6)
    with pytest.raises(ValueError, match="window stop"):
        steady_state(w, (3, 11))
    with pytest.raises(ValueError, match="window stop"):
        wrench_rate(w, (4, 4))
    with pytest.raises(ValueError, match="window start"):
        frequency_score(w, (0, 5))
    with pytest.raises(ValueError, match=r"\[\.\.\., T, 6\]"):
        wrench_effort(torch.zeros(10, 5))
    with pytest.raises(ValueError, match="max_thrust"):
        thruster_power(w, torch.eye(6), 0.0)
    assert STEADY_STATE_WINDOW == (200, 500)


def test_run_episodes_reports_the_delivered_wrench_metrics():
    env = make_uuv_env("s3", num_envs=3, seed=5)
    env.set_seed(5)
    out = run_episodes(env, fixed_pid_poles(), max_steps=60, smoothness_window=(20, 60))
    # the reference: the delivered wrench recorded by a plain loop
    env.set_seed(5)
    td = env.reset()
    action = fixed_pid_poles().expand(3, 18).contiguous()
    rec = []
    for _ in range(60):
        td.set("action", action)
        td = env.step(td)
        rec.append(td.get(("next", "applied_wrench")).clone())
        td = env.step_mdp(td)
    w = torch.stack(rec, 1)
    torch.testing.assert_close(out["effort"], w.abs().mean(1))
    torch.testing.assert_close(
        out["wrench_rate"], (w[:, 20:60] - w[:, 19:59]).abs().mean(1)
    )
    torch.testing.assert_close(out["frequency_score"], frequency_score(w, (20, 60)))
    # episodes that do not reach the window have no steady state
    short = run_episodes(env, fixed_pid_poles(), max_steps=40)
    assert bool(short["wrench_rate"].isnan().all()) and bool(
        short["frequency_score"].isnan().all()
    )
    assert bool(torch.isfinite(short["effort"]).all())
    with pytest.raises(ValueError, match="smoothness_window stop"):
        run_episodes(env, fixed_pid_poles(), max_steps=5, smoothness_window=(3, 3))


def test_effort_is_averaged_over_the_episode_s_own_steps():
    env = make_uuv_env("train", num_envs=4, seed=2, terminate_on_success=True)
    out = run_episodes(env, fixed_pid_poles(), max_steps=500, terminate_on_success=True)
    assert bool((out["length"] < 500).all())  # all end at success
    assert bool(out["wrench_rate"].isnan().all())
    # the reference: the delivered wrench up to each episode's success step
    env.set_seed(2)
    td = env.reset()
    rec = []
    for _ in range(int(out["length"].max())):
        td.set("action", fixed_pid_poles().expand(4, 18).contiguous())
        td = env.step(td)
        rec.append(td.get(("next", "applied_wrench")).clone())
        td = env.step_mdp(td)
    w = torch.stack(rec, 1)
    for i, n in enumerate(out["length"].tolist()):
        torch.testing.assert_close(out["effort"][i], w[i, :n].abs().mean(0))


def test_evaluate_controller_summary_matches_its_episodes():
    res = evaluate_controller(fixed_pid_poles(), scenario="s1", num_episodes=3)
    again = control_quality_summary(res)
    for k, v in again.items():
        assert res[k] == v
    rate = res["wrench_rate"].double().mean(0)
    assert res["wrench_rate_u_mean"] == pytest.approx(float(rate[0]))
    assert res["wrench_rate_force_max"] == pytest.approx(float(rate[:3].max()))
    assert res["effort_moment_mean"] == pytest.approx(
        float(res["effort"].double().mean(0)[3:].mean())
    )
    assert 0 < res["frequency_score_mean"] < 1
