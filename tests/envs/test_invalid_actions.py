"""Non-finite actions are refused before any state changes; out-of-range poles are clamped.

Each test runs two environments built with the same seed: one receives the bad call (which must
raise), then both take the same valid steps, which must agree bit for bit (so the bad call left no
trace: physics, PID state, current, generator).
"""

import math

import gymnasium
import numpy as np
import pytest
import torch

import torchrl_bier  # noqa: F401  (registers the Gymnasium environment)
from torchrl_bier.checks import check_finite
from torchrl_bier.envs import GYM_ENV_ID, RexROV2Env, Scenario, make_uuv_env
from torchrl_bier.envs.pid import PID_STATE_KEYS, PIDConfig

TAU_MIN, TAU_MAX = PIDConfig.tau_min, PIDConfig.tau_max
BAD = [math.nan, math.inf, -math.inf]
# A current that varies as a Gauss-Markov process: a step draws from the env's generator.
GAUSS_MARKOV = Scenario(
    name="gm", gauss_markov_mu=0.5, gauss_markov_noise=(0.05, 0.1, 0.1)
)


def _poles(n: int, k: int) -> torch.Tensor:
    """A deterministic, in-range, step-dependent pole schedule ``[n, 18]``."""
    g = torch.Generator().manual_seed(1000 + k)
    return TAU_MIN + (TAU_MAX - TAU_MIN) * torch.rand(n, 18, generator=g)


def _assert_same_td(a, b):
    assert set(a.keys(True, True)) == set(b.keys(True, True))
    for key in a.keys(True, True):
        assert torch.equal(a[key], b[key]), key


def _advance(env, td, k):
    td["action"] = _poles(env.batch_size[0], k)
    out = env.step(td)
    return out, env.step_mdp(out)


@pytest.mark.parametrize("bad", BAD)
def test_non_finite_pole_raises_before_any_state_change(bad):
    n = 4
    a, b = (
        make_uuv_env("s6", num_envs=n, seed=3),
        make_uuv_env("s6", num_envs=n, seed=3),
    )
    td_a, td_b = a.reset(), b.reset()
    for k in range(3):
        _, td_a = _advance(a, td_a, k)
        _, td_b = _advance(b, td_b, k)
    state_before = {k: v.clone() for k, v in a.base_env.state_dict().items()}
    poles = _poles(n, 3)
    poles[2, 5] = bad
    poles[0, 17] = bad
    td_bad = td_a.clone()
    td_bad["action"] = poles
    with pytest.raises(
        ValueError, match=r"'action' must be finite: env rows \[0, 2\] \(2 of 4\)"
    ) as info:
        a.step(td_bad)
    msg = str(info.value)
    assert "0.025" in msg and "3.338" in msg and "clamped" in msg  # the allowed range
    for key, value in a.base_env.state_dict().items():
        assert torch.equal(value, state_before[key]), key
    for k in range(
        3, 8
    ):  # the next valid steps are exactly those of the env that never saw the bad call
        out_a, td_a = _advance(a, td_a, k)
        out_b, td_b = _advance(b, td_b, k)
        _assert_same_td(out_a, out_b)
    assert bool(torch.isfinite(out_a["next", "observation"]).all())


def test_the_check_runs_outside_the_kernels():
    """The PID's and the base env's kernels (``torch.compile``-d with ``compile=True``) are never
    reached by a non-finite action: the check sits in front of them."""
    env = make_uuv_env("train", num_envs=2, seed=0)
    pid = env.transform[0]

    def must_not_run(*args, **kwargs):
        raise AssertionError("the kernel ran on a non-finite action")

    pid._kernel = must_not_run
    env.base_env._kernel = must_not_run
    td = env.reset()
    td["action"] = torch.full((2, 18), math.nan)
    with pytest.raises(ValueError, match="must be finite"):
        env.step(td)
    with pytest.raises(ValueError, match="must be finite"):
        env.base_env.step(
            env.base_env.reset().set("action", torch.full((2, 6), math.inf))
        )


def test_out_of_range_poles_are_clamped_and_recorded_clamped():
    n = 3
    a, b = (
        make_uuv_env("train", num_envs=n, seed=5),
        make_uuv_env("train", num_envs=n, seed=5),
    )
    td_a, td_b = a.reset(), b.reset()
    poles = _poles(n, 0)
    poles[0, :6] = torch.tensor([-5.0, 0.0, 1e-9, TAU_MIN / 2, -1e30, 0.02])
    poles[1, 6:12] = torch.tensor([4.0, 1e3, 1e30, TAU_MAX * 1.5, 3.34, 100.0])
    poles[2] = 3e38  # finite, though their sum overflows float32
    clamped = poles.clamp(TAU_MIN, TAU_MAX)
    assert not torch.equal(clamped, poles)
    for k in range(
        2
    ):  # twice: o_t holds a_{t-1}, so the second step checks the first's poles
        td_a["action"], td_b["action"] = poles, clamped
        out_a, out_b = a.step(td_a), b.step(td_b)
        obs = out_a["next", "observation"]
        assert torch.equal(obs[:, :18], clamped)  # a_{t-1} in o_t is the clamped value
        assert torch.equal(out_a["next", "pid_integral"], out_b["next", "pid_integral"])
        assert torch.equal(
            obs, out_b["next", "observation"]
        )  # same as giving the clamped poles
        assert torch.equal(out_a["next", "reward"], out_b["next", "reward"])
        if k == 1:
            assert torch.equal(obs[:, 42:60], clamped)  # o_{t-1}'s a_{t-2} as well
        td_a, td_b = a.step_mdp(out_a), b.step_mdp(out_b)


@pytest.mark.parametrize("bad", BAD)
def test_raw_env_non_finite_wrench_raises_and_leaves_the_env_untouched(bad):
    n = 3
    a = RexROV2Env(num_envs=n, scenario=GAUSS_MARKOV, seed=11)
    b = RexROV2Env(num_envs=n, scenario=GAUSS_MARKOV, seed=11)
    td_a, td_b = a.reset(), b.reset()
    wrench = torch.tensor(
        [[100.0, 0, 0, 0, 0, 0], [0, 50.0, 0, 0, 0, 10.0], [-80.0, 0, 20.0, 0, 0, 0]]
    )
    for _ in range(2):
        td_a = a.step_mdp(a.step(td_a.set("action", wrench)))
        td_b = b.step_mdp(b.step(td_b.set("action", wrench)))
    before = {k: v.clone() for k, v in a.state_dict().items()}
    bad_wrench = wrench.clone()
    bad_wrench[1, 3] = bad
    with pytest.raises(
        ValueError,
        match=r"'action' \(body wrench, N and N m\) must be finite: env rows \[1\]",
    ) as info:
        a.step(td_a.clone().set("action", bad_wrench))
    assert "1540" in str(info.value)
    for key, value in a.state_dict().items():  # the generator state included
        assert torch.equal(value, before[key]), key
    for _ in range(3):
        out_a, out_b = (
            a.step(td_a.set("action", wrench)),
            b.step(td_b.set("action", wrench)),
        )
        _assert_same_td(out_a, out_b)
        td_a, td_b = a.step_mdp(out_a), b.step_mdp(out_b)


@pytest.mark.parametrize("bad", BAD)
def test_gym_non_finite_action_raises_and_the_next_step_is_unaffected(bad):
    a, b = (
        gymnasium.make(GYM_ENV_ID, scenario="s3"),
        gymnasium.make(GYM_ENV_ID, scenario="s3"),
    )
    a.reset(seed=4)
    b.reset(seed=4)
    poles = np.linspace(0.3, 2.5, 18).astype(np.float32)
    a.step(poles)
    b.step(poles)
    bad_poles = poles.copy()
    bad_poles[[3, 11]] = bad
    with pytest.raises(
        ValueError, match=r"action must be finite: entries \[3, 11\]"
    ) as info:
        a.step(bad_poles)
    assert "0.025" in str(info.value) and "3.338" in str(info.value)
    for _ in range(3):
        ra, rb = a.step(poles), b.step(poles)
        np.testing.assert_array_equal(ra[0], rb[0])
        assert ra[1:4] == rb[1:4]
        for key in ra[4]:
            np.testing.assert_array_equal(ra[4][key], rb[4][key])
    a.close()
    b.close()


def test_gym_clips_out_of_range_actions_and_the_observation_records_the_clipped_poles():
    env = gymnasium.make(GYM_ENV_ID, scenario="train")
    env.reset(seed=0)
    poles = np.linspace(-1.0, 5.0, 18)  # float64, partly outside [0.025, 3.338]
    poles[0] = 1e300  # finite in float64, inf in float32: clipped, not refused
    obs, *_ = env.step(poles)
    low, high = env.action_space.low, env.action_space.high
    np.testing.assert_array_equal(
        obs[:18], np.clip(poles, low, high).astype(np.float32)
    )
    assert np.isfinite(obs).all()
    env.close()


def test_check_finite_names_rows_or_entries():
    check_finite(torch.zeros(3, 2), name="x", allowed="anything finite")
    check_finite(
        torch.full((4, 18), 3e38), name="x", allowed="finite"
    )  # the sum overflows: still finite
    x = torch.zeros(15, 2)
    x[3:15, 1] = math.nan
    with pytest.raises(
        ValueError,
        match=r"x must be finite: env rows \[3, 4, 5, 6, 7, 8, 9, 10, 11, 12, \.\.\.\] "
        r"\(12 of 15\) hold NaN or inf; allowed: a range\.",
    ):
        check_finite(x, name="x", allowed="a range")
    with pytest.raises(ValueError, match=r"entries \[1\] \(1 of 3\)"):
        check_finite(torch.tensor([0.0, math.inf, 1.0]), name="y", allowed="a range")


def test_pid_state_keys_unchanged_by_a_refused_step():
    """The refused call does not write into the TensorDict it was given either."""
    env = make_uuv_env("train", num_envs=2, seed=0)
    td = env.reset()
    td["action"] = torch.full((2, 18), 1.0)
    td = env.step_mdp(env.step(td))
    td["action"] = torch.full((2, 18), math.nan)
    snapshot = td.clone()
    with pytest.raises(ValueError):
        env.step(td)
    for key in (*PID_STATE_KEYS, "observation"):
        assert torch.equal(td[key], snapshot[key]), key
    assert bool(td["action"].isnan().all())
    assert "next" not in td.keys()
