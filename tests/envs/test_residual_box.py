"""The residual action box's options: a kappa per DoF, and the base poles of a = 0
(``residual_base``: the training-tuned PID, the PID tuned on train-current, their midpoint)."""

import math

import pytest
import torch

from torchrl_bier.envs import fixed_pid_poles, make_uuv_env, residual_base_poles
from torchrl_bier.envs.baseline import RESIDUAL_BASES, SMOOTH_PID_OBJECTIVE
from torchrl_bier.envs.observation import OBSERVATION_LAYOUT
from torchrl_bier.envs.pid import PIDConfig, residual_scales
from torchrl_bier.training.config import ConfigError, apply_overrides, get_preset
from torchrl_bier.training.tasks import make_task_env, uuv_env_kwargs

CFG = PIDConfig()
KAPPA = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]


def _applied_poles(env, action):
    td = env.reset()
    td = env.step(td.set("action", action))
    return td["next", "observation"][:, OBSERVATION_LAYOUT["prev_action"]]


@pytest.mark.parametrize("mode, dim", [("residual", 18), ("residual_dof", 6)])
def test_a_kappa_per_dof_scales_each_dofs_three_poles_by_its_own_kappa(mode, dim):
    env = make_uuv_env("s3", num_envs=2, seed=0, action_mode=mode, residual_scale=KAPPA)
    action = torch.linspace(-1.0, 1.0, dim).expand(2, dim).clone()
    got = _applied_poles(env, action)
    full = action if dim == 18 else action.repeat_interleave(3, dim=-1)
    # naive reference, pole by pole
    base = fixed_pid_poles(torch.float64)
    expected = torch.empty(2, 18, dtype=torch.float64)
    for n in range(2):
        for i in range(18):
            tau = base[i] * math.exp(KAPPA[i // 3] * float(full[n, i]))
            expected[n, i] = min(max(tau, CFG.tau_min), CFG.tau_max)
    torch.testing.assert_close(got.double(), expected, rtol=1e-6, atol=1e-7)


def test_one_kappa_per_pole_and_a_number_are_the_same_box():
    scalar = make_uuv_env(
        "s1", num_envs=2, seed=0, action_mode="residual", residual_scale=0.3
    )
    per_pole = make_uuv_env(
        "s1", num_envs=2, seed=0, action_mode="residual", residual_scale=[0.3] * 18
    )
    action = torch.rand(2, 18, generator=torch.Generator().manual_seed(0)) * 2 - 1
    torch.testing.assert_close(
        _applied_poles(per_pole, action), _applied_poles(scalar, action)
    )


@pytest.mark.parametrize(
    "bad", [[0.1] * 5, [0.1] * 5 + [0.0], [0.1] * 5 + [float("nan")], [0.1] * 7]
)
def test_bad_kappas_are_refused_with_the_argument_named(bad):
    with pytest.raises(ValueError, match="residual_scale must be"):
        residual_scales(bad)
    with pytest.raises(ValueError, match="residual_scale must be"):
        make_uuv_env("train", action_mode="residual", residual_scale=bad)


def test_the_bases_are_the_shipped_pids_and_their_geometric_midpoint():
    tuned = residual_base_poles("tuned")
    current = residual_base_poles("train-current")
    torch.testing.assert_close(tuned, fixed_pid_poles(torch.float64))
    assert not torch.equal(tuned, current)
    mid = residual_base_poles("midpoint")
    for i in range(18):
        assert math.isclose(
            float(mid[i]), math.sqrt(float(tuned[i]) * float(current[i]))
        )
    # a box of half the log-distance around the midpoint holds both PIDs
    half = (current.log() - tuned.log()).abs() / 2
    assert bool(((mid.log() - tuned.log()).abs() <= half + 1e-12).all())
    with pytest.raises(ValueError, match="residual_base must be one of"):
        residual_base_poles("oracle")
    assert RESIDUAL_BASES == (
        "tuned",
        "train-current",
        "midpoint",
        "box-current",
        "smooth",
        "smooth-robust",
    )
    torch.testing.assert_close(
        residual_base_poles("smooth"),
        fixed_pid_poles(torch.float64, objective="smooth"),
    )
    torch.testing.assert_close(
        residual_base_poles("smooth-robust"),
        fixed_pid_poles(torch.float64, objective="smooth_robust"),
    )
    # the tables' smooth PID is the robust record, and it differs from the mean-bound one
    assert SMOOTH_PID_OBJECTIVE == "smooth_robust"
    assert not torch.equal(
        fixed_pid_poles(objective="smooth"), fixed_pid_poles(objective="smooth_robust")
    )


def test_the_box_current_base_is_the_box_oracle_record_and_lies_in_the_midpoint_box():
    import json
    from pathlib import Path

    box = residual_base_poles("box-current")
    record = json.loads(
        (
            Path(__file__).parents[2] / "docs/results/box-oracle/"
            "train-current-ln1.5-midpoint.json"
        ).read_text()
    )
    torch.testing.assert_close(box, torch.tensor(record["poles"], dtype=torch.float64))
    # the record's box is the midpoint box, and its poles lie inside it
    mid = residual_base_poles("midpoint")
    torch.testing.assert_close(
        torch.tensor(record["box"]["base"], dtype=torch.float64), mid, atol=1e-6, rtol=0
    )
    assert bool(((box.log() - mid.log()).abs() <= math.log(1.5) + 1e-6).all())
    # and it is neither of the two PIDs nor their midpoint
    for other in ("tuned", "train-current", "midpoint"):
        assert (box.log() - residual_base_poles(other).log()).abs().max() > 0.05


def test_the_config_builds_the_box_and_zero_action_is_the_base():
    cfg = apply_overrides(
        get_preset("uuv-quick"),
        [
            "residual_base=train-current",
            f"residual_scale_dof={KAPPA}",
            "normalize_observation=false",  # raw poles in the observation
        ],
    )
    kwargs = uuv_env_kwargs(cfg)
    torch.testing.assert_close(
        kwargs["base_poles"], residual_base_poles("train-current")
    )
    assert kwargs["residual_scale"] == KAPPA
    env = make_task_env(cfg, num_envs=2, seed=0)
    got = _applied_poles(env, torch.zeros(2, 18))
    torch.testing.assert_close(
        got, residual_base_poles("train-current", torch.float32).expand(2, 18)
    )


def test_the_default_config_builds_todays_env():
    kwargs = uuv_env_kwargs(get_preset("uuv-quick"))
    assert "base_poles" not in kwargs  # make_uuv_env's default: the tuned PID's
    assert isinstance(kwargs["residual_scale"], float)


@pytest.mark.parametrize(
    "overrides, match",
    [
        (["residual_base=nowhere"], "residual_base must be one of"),
        (["residual_scale_dof=[0.1,0.2]"], "residual_scale_dof must be empty or 6"),
        (["residual_scale_dof=[0.1,0.2,0.3,0.4,0.5,-1.0]"], "residual_scale_dof"),
        (
            ["action_mode=absolute", "residual_base=midpoint"],
            "residual action modes only",
        ),
    ],
)
def test_bad_box_options_are_refused_by_the_config(overrides, match):
    with pytest.raises(ConfigError, match=match):
        apply_overrides(get_preset("uuv-quick"), overrides).validate()
