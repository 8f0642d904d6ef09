"""experiments.pid_chatter: the linearised surge loop's spectral radius against a step-by-step
simulation of the same recurrences, and the variants' settings."""

import math

import pytest
import torch

from experiments import pid_chatter
from torchrl_bier.envs import RexROV2Params, fixed_pid_poles
from torchrl_bier.envs.pid import pole_placement_gains


def _growth(poles, *, dt=0.05, rotor_lag=0.05, filter_time=0.1, steps=600):
    """The per-step growth of the loop written as plain scalar recurrences."""
    inertia = float(RexROV2Params().effective_inertia[0])
    gains = pole_placement_gains(
        torch.as_tensor(poles, dtype=torch.float64), torch.ones(6)
    )
    k_p, k_i, k_d = (inertia * float(g[0]) for g in gains)
    a = math.exp(-dt / filter_time)
    b = math.exp(-dt / rotor_lag)
    c = rotor_lag / dt * (1 - b)
    u, z, d, e_prev, f = 1e-3, 0.0, 0.0, 0.0, 0.0
    norms = []
    for _ in range(steps):
        z = z + dt * u
        d = a * d + (1 - a) / dt * (u - e_prev)
        cmd = -(k_p * u + k_i * z + k_d * d)
        mean = cmd + (f - cmd) * c
        f = cmd + (f - cmd) * b
        e_prev = u
        u = u + dt * mean / inertia
        norms.append(math.sqrt(u * u + z * z + d * d + f * f / inertia**2))
    return (norms[-1] / norms[-201]) ** (1 / 200)


@pytest.mark.parametrize("factor", [1.0, 1.25, 1.5])
def test_the_spectral_radius_is_the_simulated_growth(factor):
    poles = fixed_pid_poles(torch.float64)
    poles[:3] *= factor
    radius, hz = pid_chatter.surge_loop_radius(poles)
    assert radius == pytest.approx(_growth(poles), abs=0.01)
    assert 0 < hz < 10  # below Nyquist of the 20 Hz loop


def test_the_shipped_surge_loop_is_unstable_and_a_faster_loop_is_not():
    poles = fixed_pid_poles(torch.float64)
    assert pid_chatter.surge_loop_radius(poles)[0] > 1.1
    assert pid_chatter.surge_loop_radius(poles, dt=0.025)[0] < 1.0


def test_variants_change_one_thing_each():
    variants = pid_chatter.variants()
    assert variants["as shipped"] == {}
    assert all(len(v) <= 2 for v in variants.values())
    surge = variants["surge poles x2"]["poles"]
    torch.testing.assert_close(surge[:3], 2 * fixed_pid_poles(torch.float64)[:3])
    torch.testing.assert_close(surge[3:], fixed_pid_poles(torch.float64)[3:])


def test_a_variant_run_agrees_with_evaluate_controller():
    from torchrl_bier.envs.metrics import evaluate_controller

    r = pid_chatter.run_variant({}, scenario="s3", episodes=2, seed=0)
    ref = evaluate_controller(fixed_pid_poles(), scenario="s3", num_episodes=2, seed=0)
    assert r["norm_return"] == pytest.approx(ref["norm_return_mean"], rel=1e-5)
    assert r["dW_surge"] == pytest.approx(ref["wrench_rate_u_mean"], rel=1e-4)
    assert r["dcmd_surge"] >= r["dW_surge"] > 0  # the rotor lag filters the command
    assert 0.0 <= r["saturated"] <= 1.0 and 0.0 <= r["reversals"] <= 1.0
