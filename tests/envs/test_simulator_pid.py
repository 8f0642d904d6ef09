"""The UUV Simulator's PID against a naive per-step reference, and its evaluation row."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from torchrl_bier.envs import make_uuv_env
from torchrl_bier.envs.metrics import evaluate_controller
from torchrl_bier.envs.params import RexROV2Params
from torchrl_bier.envs.simulator_pid import (
    SIMULATOR_PID_GAINS,
    SIMULATOR_PID_STATE_KEYS,
    SimulatorPID,
    make_simulator_pid_env,
    simulator_pid_controller,
    simulator_pid_gains,
    simulator_pid_law,
)

DT = 0.05


def naive_simulator_pid(errors, nus, *, dt, saturation=5000.0):
    """The simulator's ``update_pid`` written out per step and per DoF in Python floats.

    ``errors[k]``, ``nus[k]``: the task errors and body velocity the controller sees at
    step k. Velocity DoFs: pose error = trapezoidal integral of the velocity error since
    the reset, velocity error = the task error; attitude DoFs: pose error = the angle
    error, velocity error = the body rate. Integral trapezoidal with a zero previous pose
    error at the reset; no anti-windup; each axis clamped to +-saturation.
    """
    kp, ki, kd = (SIMULATOR_PID_GAINS[k] for k in ("Kp", "Ki", "Kd"))
    position = [0.0, 0.0, 0.0]
    prev_pose = [0.0] * 6
    integral = [0.0] * 6
    out = []
    for k, (e, nu) in enumerate(zip(errors, nus, strict=True)):
        if k > 0:
            position = [
                position[i] + dt * (errors[k - 1][i] + e[i]) / 2 for i in range(3)
            ]
        pose = position + [e[3], e[4], e[5]]
        vel = [e[0], e[1], e[2], nu[3], nu[4], nu[5]]
        tau = []
        for i in range(6):
            integral[i] += dt * (pose[i] + prev_pose[i]) / 2
            raw = -(kp[i] * pose[i] + kd[i] * vel[i] + ki[i] * integral[i])
            tau.append(min(max(raw, -saturation), saturation))
        prev_pose = pose
        out.append(tau)
    return out


def _rollout_with_commands(env, steps):
    """Steps ``env`` with the simulator gains; returns what the controller saw and the
    wrench the base env received at each step."""
    commands = []
    base_step = env.base_env._step

    def spy(td):
        commands.append(td.get("action").clone())
        return base_step(td)

    env.base_env._step = spy
    n = env.batch_size[0]
    td = env.reset()
    seen_e, seen_nu = [], []
    for _ in range(steps):
        seen_e.append(td.get("errors").clone())
        seen_nu.append(td.get("nu").clone())
        td.set("action", simulator_pid_gains(torch.float64).expand(n, 18))
        td = env.step_mdp(env.step(td))
    return torch.stack(seen_e, 1), torch.stack(seen_nu, 1), torch.stack(commands, 1)


@pytest.mark.parametrize("scenario", ["baseline", "s4"])
def test_env_matches_naive_reference(scenario):
    env = make_simulator_pid_env(scenario, num_envs=3, seed=11, dtype=torch.float64)
    errors, nus, commands = _rollout_with_commands(env, 60)
    saturated = 0
    for row in range(3):
        expected = torch.tensor(
            naive_simulator_pid(errors[row].tolist(), nus[row].tolist(), dt=DT),
            dtype=torch.float64,
        )
        torch.testing.assert_close(commands[row], expected, rtol=1e-9, atol=1e-7)
        saturated += int((expected.abs() == 5000.0).sum())
    assert saturated > 0  # the episodes' first steps hit the saturation


def test_integral_keeps_growing_under_saturation():
    """No anti-windup: the integrator moves while the output is clamped."""
    one, z = torch.ones(6), torch.zeros(6)
    kp = torch.full((6,), 1e5)
    w, i1 = simulator_pid_law(one, z, one, z, kp, one, one, dt=0.1)
    assert bool((w == -5000.0).all())
    w2, i2 = simulator_pid_law(one, z, one, i1, kp, one, one, dt=0.1)
    torch.testing.assert_close(i2, torch.full((6,), 0.2))
    assert bool((w2 == -5000.0).all())


def test_same_episodes_as_the_fixed_pid_env():
    sim = make_simulator_pid_env("s3", num_envs=4, seed=5).reset()
    pid = make_uuv_env("s3", num_envs=4, seed=5).reset()
    for key in ("eta", "setpoint", "current_ned", "errors"):
        torch.testing.assert_close(sim.get(key), pid.get(key))


def test_state_zero_at_reset_and_partial_reset():
    env = make_simulator_pid_env("baseline", num_envs=2, seed=0)
    td = env.reset()
    for key in SIMULATOR_PID_STATE_KEYS:
        assert bool((td.get(key) == 0).all())
    for _ in range(3):
        td.set("action", simulator_pid_gains().expand(2, 18))
        td = env.step_mdp(env.step(td))
    before = td.get(SIMULATOR_PID_STATE_KEYS[2]).clone()
    assert bool((before[1] != 0).any())
    td.set("_reset", torch.tensor([[True], [False]]))
    td = env.reset(td)
    after = td.get(SIMULATOR_PID_STATE_KEYS[2])
    assert bool((after[0] == 0).all())
    torch.testing.assert_close(after[1], before[1])


def test_closed_loop_poles_are_not_a_pole_set():
    """The documented reason to run the gains as such: complex velocity-DoF poles and
    every DoF with a time constant above the pole bound tau_max."""
    inertia = RexROV2Params().effective_inertia
    tau_max = 10.0 / math.log(20.0)
    for i in range(6):
        roots = np.roots(
            [
                inertia[i],
                SIMULATOR_PID_GAINS["Kd"][i],
                SIMULATOR_PID_GAINS["Kp"][i],
                SIMULATOR_PID_GAINS["Ki"][i],
            ]
        )
        assert (roots.real < 0).all()
        assert (np.abs(roots.imag) > 1e-9).any() == (i < 3)
        assert (-1.0 / roots.real).max() > tau_max


def test_invalid_arguments():
    with pytest.raises(ValueError, match="saturation"):
        SimulatorPID(saturation=0.0)
    with pytest.raises(ValueError, match="dt"):
        SimulatorPID(dt=-1.0)
    env = make_simulator_pid_env("baseline", num_envs=1, seed=0)
    td = env.reset().set("action", torch.zeros(1, 6))
    with pytest.raises(ValueError, match="18 gains"):
        env.step(td)
    td = env.reset().set("action", torch.full((1, 18), float("nan")))
    with pytest.raises(ValueError, match="action"):
        env.step(td)


def test_evaluate_controller_row():
    gains, kwargs = simulator_pid_controller()
    out = evaluate_controller(gains, scenario="s1", num_episodes=2, seed=3, **kwargs)
    assert out["length"].tolist() == [500, 500]
    assert 0.0 < out["norm_return_mean"] <= 1.0
