"""The box search of ``tune_fixed_pid`` (``--box-kappa``): the oracle inside the policy's
action box ``tau_pid * exp(kappa * a)``, ``|a| <= 1``."""

import json
import math

import numpy as np
import pytest
import torch

from experiments import box_oracle, tune_fixed_pid
from torchrl_bier.envs import PIDConfig, fixed_pid_poles
from torchrl_bier.envs.pid import residual_poles


def test_expand_in_the_box_is_the_residual_dof_and_residual_modes():
    base = fixed_pid_poles().double().numpy()
    rng = np.random.default_rng(0)
    kappa = math.log(1.5)
    kw = dict(scale=kappa, tau_min=PIDConfig.tau_min, tau_max=PIDConfig.tau_max)
    for structure, dim in (("triple", 6), ("full", 18)):
        r = rng.uniform(-kappa, kappa, size=(5, dim))
        poles = tune_fixed_pid.expand(r, structure, base)
        # the same poles the policy's action a = r / kappa places (the env's own function)
        ref = residual_poles(
            torch.as_tensor(r / kappa), torch.as_tensor(base), **kw
        ).numpy()
        np.testing.assert_allclose(poles, ref, rtol=1e-12)
    np.testing.assert_array_equal(
        tune_fixed_pid.expand(np.zeros(18), "full", base), base
    )
    # far outside: clipped to the PID's bounds, as the residual modes clip
    big = tune_fixed_pid.expand(np.full(18, 50.0), "full", base)
    assert np.all(big == PIDConfig.tau_max)


def test_expand_without_a_base_is_unchanged():
    x = np.log(np.array([[0.1, 0.2, 0.3, 0.4, 0.5, 0.6]]))
    np.testing.assert_allclose(
        tune_fixed_pid.expand(x, "triple"), np.repeat(np.exp(x), 3, axis=-1)
    )


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--box-kappa", "0"], "--box-kappa must be a finite number > 0"),
        (["--box-kappa", "nan"], "--box-kappa must be a finite number > 0"),
        (["--box-base", ",".join(["0.5"] * 18)], "--box-base needs --box-kappa"),
        (["--box-kappa", "0.4"], "--box-kappa needs --out"),
        (
            ["--box-kappa", "0.4", "--out", "x.json", "--box-base", "0.5,0.5"],
            "--box-base must be 18 poles",
        ),
        (
            ["--box-kappa", "0.4", "--out", "x.json", "--init-constants"],
            "--init-poles and --init-constants are not used",
        ),
    ],
)
def test_bad_box_arguments_are_refused_before_tuning(argv, message, capsys):
    with pytest.raises(SystemExit) as err:
        tune_fixed_pid.main(argv)
    assert err.value.code == 2
    assert message in capsys.readouterr().err


def test_a_tiny_box_tuning_stays_in_the_box(tmp_path):
    kappa = 0.1
    base = box_oracle.base_poles("tuned").double()
    out = tmp_path / "box.json"
    record = tune_fixed_pid.main(
        [
            "--scenario", "s6", "--box-kappa", str(kappa), "--out", str(out),
            "--episodes", "2", "--popsize", "1", "--maxiter", "1",
            "--time-budget", "1", "--refine-popsize", "1", "--refine-maxiter", "1",
            "--refine-time-budget", "1", "--final-episodes", "2", "--finalists", "2",
        ]
    )  # fmt: skip
    assert json.loads(out.read_text())["poles"] == record["poles"]
    assert record["box"]["kappa"] == kappa
    ratio = torch.tensor(record["poles"]).double() / base
    # |ln(tau / tau_pid)| <= kappa, up to the 6-decimal rounding of the record
    assert bool((ratio.log().abs() <= kappa + 1e-4).all()), ratio.log()


def test_the_midpoint_base_is_the_geometric_mean_of_the_two_pids():
    tuned = fixed_pid_poles().double()
    current = box_oracle.current_pid_poles().double()
    mid = box_oracle.base_poles("midpoint").double()
    torch.testing.assert_close(
        mid.log(), (tuned.log() + current.log()) / 2, atol=1e-6, rtol=0
    )
