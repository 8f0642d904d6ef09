"""make_uuv_env: the whole stack passes check_env_specs, keys pass through, seeds reproduce,
scenarios are selected, bad arguments are refused."""

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from torchrl.envs.utils import check_env_specs

from torchrl_bier.envs import (
    SCENARIOS,
    PolePlacementPID,
    RexROV2Env,
    UUVObservation,
    make_uuv_env,
)


@pytest.mark.parametrize("num_envs", [1, 5])
def test_check_env_specs(num_envs):
    env = make_uuv_env("train", num_envs=num_envs, seed=0)
    check_env_specs(env)
    assert isinstance(env.base_env, RexROV2Env)
    assert isinstance(env.transform[0], PolePlacementPID) and isinstance(
        env.transform[1], UUVObservation
    )
    assert env.batch_size == (num_envs,)


def test_check_env_specs_float64():
    env = make_uuv_env("s6", num_envs=3, seed=0, dtype=torch.float64)
    check_env_specs(env)
    td = env.rollout(2, break_when_any_done=False)
    assert td["next", "observation"].dtype == torch.float64
    assert td["action"].dtype == torch.float64


def test_info_keys_pass_through_under_next():
    env = make_uuv_env("train", num_envs=2, seed=0)
    td = env.rollout(3, break_when_any_done=False)
    for key, size in [
        ("errors", 6),
        ("e_l2", 1),
        ("applied_wrench", 6),
        ("success", 1),
        ("reward", 1),
        ("done", 1),
        ("terminated", 1),
        ("truncated", 1),
        ("observation", 126),
    ]:
        assert td["next", key].shape == (2, 3, size), key
    assert td["action"].shape == (2, 3, 18)
    low, high = (
        env.full_action_spec["action"].space.low,
        env.full_action_spec["action"].space.high,
    )
    assert bool(
        ((td["action"] >= low[:, None]) & (td["action"] <= high[:, None])).all()
    )


def test_same_seed_same_rollout_and_different_seed_differs():
    poles = torch.linspace(0.2, 3.0, 18).expand(3, 18)

    def run(seed):
        env = make_uuv_env("s2", num_envs=3, seed=seed)
        td = env.reset()
        obs = []
        for _ in range(10):
            td["action"] = poles.clone()
            td = env.step(td)
            obs.append(td["next", "observation"])
            td = env.step_mdp(td)
        return torch.stack(obs)

    a, b, c = run(3), run(3), run(4)
    assert torch.equal(a, b)
    assert not torch.allclose(a, c)


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_every_scenario_builds_and_sets_the_setpoint_range(name):
    env = make_uuv_env(name, num_envs=64, seed=0)
    assert env.base_env.scenario is SCENARIOS[name]
    td = env.reset()
    lo = min(a for a, _ in SCENARIOS[name].setpoint)
    hi = max(b for _, b in SCENARIOS[name].setpoint)
    sp = td["setpoint"]
    assert bool(((sp >= lo) & (sp <= hi)).all())


def test_validation():
    with pytest.raises(ValueError, match="scenario"):
        make_uuv_env("s7")
    with pytest.raises(ValueError, match="num_envs"):
        make_uuv_env("train", num_envs=0)
    with pytest.raises(ValueError, match="dtype"):
        make_uuv_env("train", dtype=torch.float16)
    with pytest.raises(TypeError, match="pid_config"):
        make_uuv_env("train", pid_config={"tau_min": 0.1})


def test_stack_survives_torchrl_batching():
    """The PID state lives in the TensorDict, so a SerialEnv of stacks passes the spec check and
    each worker's PID state follows its own vehicles."""
    from torchrl.envs import SerialEnv

    env = SerialEnv(2, lambda: make_uuv_env("train", num_envs=2))
    env.set_seed(0)
    check_env_specs(env)
    td = env.rollout(3, break_when_any_done=False)
    assert td["next", "pid_integral"].shape == (2, 2, 3, 6)
    # integrator = dt * sum of errors seen (no saturation at these slow poles)
    slow = env.full_action_spec["action"].space.high
    td = env.reset()
    errs = []
    for _ in range(3):
        errs.append(td["errors"])
        td["action"] = slow.clone()
        td = env.step_mdp(env.step(td))
    torch.testing.assert_close(
        td["pid_integral"], 0.05 * sum(errs), rtol=1e-5, atol=1e-7
    )
    env.close()


def test_collector_auto_resets_reset_the_transform_state():
    from torchrl.collectors import Collector

    env = make_uuv_env(
        "train", num_envs=3, seed=0, max_episode_steps=4, normalize_observation=True
    )
    collector = Collector(env, policy=None, frames_per_batch=30, total_frames=30)
    data = next(iter(collector))
    collector.shutdown()
    done = data["next", "done"].squeeze(-1)
    restarts = done[:, :-1].nonzero().tolist()
    assert len(restarts) >= 3
    for i, t in restarts:  # the step after an episode end starts a fresh episode
        assert data["step_count"][i, t + 1].item() == 0
        assert bool((data["pid_integral"][i, t + 1] == 0).all())
        assert bool((data["observation"][i, t + 1, 84:] == 0).all())


_S6 = {}


@settings(max_examples=12, deadline=None)
@given(
    st.lists(st.floats(0.025, 3.338), min_size=18, max_size=18),
    st.integers(0, 2**31 - 1),
)
def test_any_poles_in_bounds_keep_the_stack_finite(poles, seed):
    """Extreme scenario (s6: strong backward current, jump), constant poles anywhere in
    the bounds."""
    env = _S6.setdefault("env", make_uuv_env("s6", num_envs=4))
    env.set_seed(seed)
    td = env.reset()
    action = torch.tensor(poles).expand(4, 18)
    p = env.base_env.params
    # the thrusters cannot deliver more than sum_j |TAM_ij| * max_thrust on axis i
    bound = torch.tensor(
        abs(p.thruster_allocation_matrix).sum(1) * p.max_thrust, dtype=torch.float32
    )
    for _ in range(25):
        td["action"] = action
        td = env.step(td)
        nxt = td["next"]
        assert (
            torch.isfinite(nxt["observation"]).all()
            and torch.isfinite(nxt["reward"]).all()
        )
        assert bool((nxt["applied_wrench"].abs() <= 1.001 * bound).all())
        td = env.step_mdp(td)
