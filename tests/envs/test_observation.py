"""UUVObservation: o_t (42) and s_t (126) sizes, contents and history, at reset, step
and partial reset."""

import math

import pytest
import torch

from torchrl_bier.envs import make_uuv_env
from torchrl_bier.envs.observation import (
    OBSERVATION_LAYOUT,
    OBSERVATION_SIZE,
    STATE_SIZE,
    UUVObservation,
    observation_vector,
    state_vector,
)
from torchrl_bier.envs.pid import PIDConfig


def test_layout_covers_42_entries_in_the_papers_order():
    names = list(OBSERVATION_LAYOUT)
    assert names == [
        "prev_action",
        "euler",
        "linear_velocity",
        "angular_velocity",
        "applied_wrench",
        "errors",
        "e_l2",
        "d_rate",
        "delta_chi",
    ]
    sizes = [s.stop - s.start for s in OBSERVATION_LAYOUT.values()]
    assert sizes == [18, 3, 3, 3, 6, 6, 1, 1, 1]
    stops = [s.stop for s in OBSERVATION_LAYOUT.values()]
    starts = [s.start for s in OBSERVATION_LAYOUT.values()]
    assert (
        starts[1:] == stops[:-1]
        and stops[-1] == OBSERVATION_SIZE == 42
        and STATE_SIZE == 126
    )


def test_observation_vector_contents_against_a_naive_assembly():
    g = torch.Generator().manual_seed(3)
    r = lambda *s: torch.randn(*s, generator=g, dtype=torch.float64)  # noqa: E731
    a, eta, nu, w, e = r(5, 18), r(5, 6), r(5, 6), r(5, 6), r(5, 6)
    e_l2, prev = e.norm(dim=-1, keepdim=True), r(5, 1).abs()
    steps = torch.tensor([[0], [10], [99], [100], [250]])
    o = observation_vector(
        prev_action=a,
        eta=eta,
        nu=nu,
        applied_wrench=w,
        errors=e,
        e_l2=e_l2,
        prev_e_l2=prev,
        in_threshold_steps=steps,
        dt=0.05,
        success_steps=100,
    )
    for i in range(5):
        naive = (
            a[i].tolist()
            + eta[i, 3:].tolist()
            + nu[i, :3].tolist()
            + nu[i, 3:].tolist()
            + w[i].tolist()
            + e[i].tolist()
            + [float(e_l2[i])]
            + [(float(e_l2[i]) - float(prev[i])) / 0.05]
            + [min(int(steps[i]) / 100, 1.0)]
        )
        assert o[i].tolist() == pytest.approx(naive, rel=1e-12, abs=1e-12)


def test_state_vector_is_current_previous_and_difference():
    o, p = torch.arange(42.0), torch.arange(42.0).flip(0)
    s = state_vector(o, p)
    assert (
        torch.equal(s[:42], o)
        and torch.equal(s[42:84], p)
        and torch.equal(s[84:], p - o)
    )


def test_constructor_validation():
    with pytest.raises(ValueError, match="dt"):
        UUVObservation(dt=0.0)
    with pytest.raises(ValueError, match="success_steps"):
        UUVObservation(success_steps=0)
    with pytest.raises(ValueError, match="default_action"):
        UUVObservation(default_action=[5.0] * 18)
    with pytest.raises(ValueError, match="wrench_limit"):
        UUVObservation(normalize=True)


# ----------------------------------------------------------------------------- in the full stack
def _o(td):
    return td["observation"][..., :OBSERVATION_SIZE]


def test_reset_observation_uses_default_action_and_equal_history():
    env = make_uuv_env("train", num_envs=3, seed=0)
    td = env.reset()
    s = td["observation"]
    assert s.shape == (3, 126) and s.dtype == torch.float32
    o = _o(td)
    mid = 0.5 * (PIDConfig.tau_min + PIDConfig.tau_max)
    torch.testing.assert_close(o[:, :18], torch.full((3, 18), mid))
    torch.testing.assert_close(s[:, 42:84], o)
    assert bool((s[:, 84:] == 0).all())
    torch.testing.assert_close(o[:, 18:21], td["eta"][:, 3:6])
    torch.testing.assert_close(o[:, 21:27], td["nu"])
    torch.testing.assert_close(o[:, 27:33], td["applied_wrench"])
    torch.testing.assert_close(o[:, 33:39], td["errors"])
    torch.testing.assert_close(o[:, 39:40], td["e_l2"])
    assert bool((o[:, 40] == 0).all())  # no d_rate at a reset
    # at reset the vehicle is at rest, oriented in [-pi/4, pi/4]
    assert bool((o[:, 18:21].abs() <= math.pi / 4 + 1e-6).all())
    assert bool((o[:, 21:27] == 0).all())


def test_step_observation_history_action_and_d_rate():
    env = make_uuv_env("train", num_envs=2, seed=4)
    td = env.reset()
    g = torch.Generator().manual_seed(0)
    for _ in range(4):
        poles = PIDConfig.tau_min + (
            PIDConfig.tau_max - PIDConfig.tau_min
        ) * torch.rand(2, 18, generator=g)
        td["action"] = poles
        prev_o = _o(td).clone()
        td = env.step(td)
        nxt = td["next"]
        o = nxt["observation"][:, :42]
        torch.testing.assert_close(o[:, :18], poles)  # a_{t-1} of the next observation
        torch.testing.assert_close(nxt["observation"][:, 42:84], prev_o)
        torch.testing.assert_close(nxt["observation"][:, 84:], prev_o - o)
        torch.testing.assert_close(o[:, 40:41], (nxt["e_l2"] - prev_o[:, 39:40]) / 0.05)
        torch.testing.assert_close(o[:, 27:33], nxt["applied_wrench"])
        steps = nxt["in_threshold_steps"].to(o.dtype)
        torch.testing.assert_close(o[:, 41:42], (steps / 100).clamp(0, 1))
        td = env.step_mdp(td)


def test_normalized_observation_is_order_one():
    env = make_uuv_env("train", num_envs=2, seed=0, normalize_observation=True)
    td = env.reset()
    assert bool((td["observation"][:, :18] == 0).all())  # mid-range poles -> 0
    td["action"] = torch.full((2, 18), PIDConfig.tau_min)
    td = env.step(td)
    o = td["next", "observation"][:, :42]
    torch.testing.assert_close(o[:, :18], torch.full((2, 18), -1.0))
    assert bool((o[:, 27:33].abs() <= 1.0 + 1e-5).all())


def test_partial_reset_keeps_history_of_the_other_envs():
    env = make_uuv_env("train", num_envs=3, seed=2)
    td = env.reset()
    for _ in range(3):
        td["action"] = torch.full((3, 18), 0.7)
        td = env.step_mdp(env.step(td))
    before = td["observation"].clone()
    td["_reset"] = torch.tensor([[False], [True], [False]])
    td = env.reset(td)
    torch.testing.assert_close(td["observation"][[0, 2]], before[[0, 2]])
    s = td["observation"][1]
    assert bool((s[84:] == 0).all())
    torch.testing.assert_close(
        s[:18], torch.full((18,), 0.5 * (PIDConfig.tau_min + PIDConfig.tau_max))
    )
