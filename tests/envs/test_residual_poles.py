"""action_mode="residual": the action scales the tuned PID's poles; a = 0 *is* the tuned PID."""

import math

import pytest
import torch
from torchrl.envs.utils import check_env_specs

from torchrl_bier.envs import fixed_pid_poles, make_uuv_env, run_episodes
from torchrl_bier.envs.observation import OBSERVATION_LAYOUT
from torchrl_bier.envs.pid import PIDConfig, residual_poles

CFG = PIDConfig()


def test_zero_action_is_the_tuned_pid_on_the_same_episodes():
    pid = make_uuv_env("train", num_envs=6, seed=11, terminate_on_success=False)
    res = make_uuv_env(
        "train", num_envs=6, seed=11, terminate_on_success=False, action_mode="residual"
    )
    a = run_episodes(pid, fixed_pid_poles())
    b = run_episodes(res, torch.zeros(18))
    for key in a:
        torch.testing.assert_close(
            b[key].double(), a[key].double(), rtol=0, atol=1e-6, msg=key
        )
    assert a["success"].any()  # the episodes are real: the PID settles in some of them


def test_the_applied_poles_are_the_scaled_base_poles_and_the_observation_records_them():
    env = make_uuv_env(
        "s2", num_envs=3, seed=0, action_mode="residual", residual_scale=0.5
    )
    assert env.full_action_spec["action"].space.low.min() == -1.0
    assert env.full_action_spec["action"].space.high.max() == 1.0
    base = fixed_pid_poles()
    td = env.reset()
    # a = 0 before any step: a_{t-1} in the observation is the base poles (raw, not normalised)
    obs_poles = td["observation"][:, OBSERVATION_LAYOUT["prev_action"]]
    torch.testing.assert_close(obs_poles, base.expand(3, 18))
    action = torch.linspace(-1.0, 1.0, 18).expand(3, 18).clone()
    action[2] = 3.0  # outside [-1, 1]: clamped to 1
    td = env.step(td.set("action", action))
    expected = (base * torch.exp(0.5 * action.clamp(-1, 1))).clamp(
        CFG.tau_min, CFG.tau_max
    )
    torch.testing.assert_close(
        td["next", "observation"][:, OBSERVATION_LAYOUT["prev_action"]], expected
    )


def test_residual_poles_pure_function_bounds():
    base = torch.tensor([0.03] * 9 + [3.0] * 9)
    out = residual_poles(
        torch.tensor([-1.0] * 9 + [1.0] * 9),
        base,
        scale=math.log(3),
        tau_min=0.025,
        tau_max=3.338,
    )
    assert out[:9].eq(0.025).all() and out[9:].eq(3.338).all()  # clamped to the bounds


def test_specs_and_validation():
    check_env_specs(make_uuv_env("s1", num_envs=2, seed=0, action_mode="residual"))
    with pytest.raises(ValueError, match="action_mode must be one of"):
        make_uuv_env("s1", action_mode="relative")
    with pytest.raises(ValueError, match="residual_scale"):
        make_uuv_env("s1", action_mode="residual", residual_scale=0.0)
    with pytest.raises(ValueError, match="base_poles must be 18 values"):
        make_uuv_env("s1", action_mode="residual", base_poles=[5.0] * 18)
    with pytest.raises(
        ValueError, match="base_poles is used by the residual action modes only"
    ):
        make_uuv_env("s1", base_poles=[0.5] * 18)
    env = make_uuv_env("s1", num_envs=2, seed=0, action_mode="residual")
    td = env.reset()
    bad = torch.zeros(2, 18)
    bad[1, 3] = float("nan")
    with pytest.raises(
        ValueError, match=r"env rows \[1\].*residual actions in \[-1, 1\]"
    ):
        env.step(td.set("action", bad))


def test_residual_dof_scales_the_three_poles_of_each_dof_together():
    env = make_uuv_env(
        "train",
        num_envs=3,
        seed=0,
        action_mode="residual_dof",
        residual_scale=math.log(1.5),
    )
    assert env.full_action_spec["action"].shape == torch.Size([3, 6])
    a = torch.tensor([[0.0] * 6, [1.0, -1.0, 0.5, 0.0, 0.0, -0.25], [2.0] + [0.0] * 5])
    td = env.step(env.reset().set("action", a))
    base = fixed_pid_poles(torch.float32)
    expected = torch.stack(
        [  # naive: each DoF's three poles times 1.5 ** clamp(a_dof, -1, 1)
            torch.stack(
                [
                    base[3 * d + k] * 1.5 ** max(-1.0, min(1.0, float(row[d])))
                    for d in range(6)
                    for k in range(3)
                ]
            )
            for row in a
        ]
    ).clamp(0.025, 3.338)
    applied = td["next", "observation"][:, OBSERVATION_LAYOUT["prev_action"]]
    torch.testing.assert_close(applied, expected, rtol=1e-5, atol=1e-6)
    with pytest.raises(ValueError, match="residual_dof.*6 values"):
        env.step(env.reset().set("action", torch.zeros(3, 18)))
