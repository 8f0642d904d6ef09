"""Thrusters: allocation, saturation, thrust curve, exact rotor lag and its exact mean thrust."""

import math

import numpy as np
import pytest
import torch

from torchrl_bier.envs.params import RexROV2Params
from torchrl_bier.envs.rexrov2 import plant_step
from torchrl_bier.envs.thrusters import (
    allocate,
    delivered_wrench,
    mean_thrust,
    rotor_lag,
    rotor_speed_to_thrust,
    thrust_to_rotor_speed,
    thruster_allocation_matrix,
)

P = RexROV2Params()
T64 = P.tensors(dtype=torch.float64)


def test_allocation_matrix_columns_are_unit_force_and_moment_arms():
    g = torch.Generator().manual_seed(0)
    pos = torch.randn(5, 3, generator=g, dtype=torch.float64)
    rpy = torch.rand(5, 3, generator=g, dtype=torch.float64) * 2 * math.pi - math.pi
    tam = thruster_allocation_matrix(pos, rpy)
    torch.testing.assert_close(tam[:3].norm(dim=0), torch.ones(5, dtype=torch.float64))
    torch.testing.assert_close(tam[3:], torch.linalg.cross(pos, tam[:3].T, dim=-1).T)
    # d = first column of Rz Ry Rx, checked against scipy
    from scipy.spatial.transform import Rotation

    d_ref = Rotation.from_euler("ZYX", rpy.flip(-1).numpy()).as_matrix()[:, :, 0]
    np.testing.assert_allclose(tam[:3].T.numpy(), d_ref, atol=1e-12)


def test_allocation_reproduces_feasible_wrench_and_saturates_per_thruster():
    g = torch.Generator().manual_seed(1)
    lim = torch.tensor(P.max_axis_wrench, dtype=torch.float64)
    small = (
        (torch.rand(64, 6, generator=g, dtype=torch.float64) - 0.5) * lim / 6
    )  # inside the polytope
    f = allocate(small, T64.tam_pinv, P.max_thrust)
    torch.testing.assert_close(f @ T64.tam.T, small)
    big = torch.randn(64, 6, generator=g, dtype=torch.float64) * 1e5
    fb = allocate(big, T64.tam_pinv, P.max_thrust)
    assert fb.abs().max() <= P.max_thrust
    assert (fb.abs() == P.max_thrust).any(-1).all()
    naive = np.clip(
        big.numpy() @ np.linalg.pinv(P.thruster_allocation_matrix).T, -1540, 1540
    )
    np.testing.assert_allclose(fb.numpy(), naive, rtol=1e-12)


def test_thrust_curve_round_trip():
    f = torch.linspace(-1540, 1540, 101, dtype=torch.float64)
    omega = thrust_to_rotor_speed(f, P.rotor_constant)
    torch.testing.assert_close(rotor_speed_to_thrust(omega, P.rotor_constant), f)
    assert omega[-1].item() == pytest.approx(math.sqrt(1540 / P.rotor_constant))


def test_rotor_lag_is_the_exact_exponential():
    w0, wc = (
        torch.tensor([3.0, -5.0], dtype=torch.float64),
        torch.tensor([-2.0, 7.0], dtype=torch.float64),
    )
    # semigroup property of an exact solution
    torch.testing.assert_close(
        rotor_lag(rotor_lag(w0, wc, 0.02, 0.05), wc, 0.03, 0.05),
        rotor_lag(w0, wc, 0.05, 0.05),
    )
    # it solves T w' = wc - w (central difference in time)
    h = 1e-6
    dwdt = (rotor_lag(w0, wc, 0.02 + h, 0.05) - rotor_lag(w0, wc, 0.02 - h, 0.05)) / (
        2 * h
    )
    torch.testing.assert_close(
        dwdt, (wc - rotor_lag(w0, wc, 0.02, 0.05)) / 0.05, atol=1e-6, rtol=1e-6
    )


def test_mean_thrust_is_exact_time_average_including_sign_changes():
    g = torch.Generator().manual_seed(2)
    w0 = torch.randn(400, generator=g, dtype=torch.float64) * 200
    wc = torch.randn(400, generator=g, dtype=torch.float64) * 200
    w0[:10] = 0.0
    wc[10:20] = 0.0
    wc[20:30] = w0[20:30]
    t = torch.linspace(0, 0.05, 20001, dtype=torch.float64)
    omega = wc[:, None] + (w0 - wc)[:, None] * torch.exp(-t / 0.05)
    ref = torch.trapezoid(P.rotor_constant * omega.abs() * omega, t, dim=-1) / 0.05
    got = mean_thrust(w0, wc, 0.05, 0.05, P.rotor_constant)
    assert (
        (w0 * rotor_lag(w0, wc, 0.05, 0.05)) < 0
    ).sum() > 50  # many sign changes exercised
    torch.testing.assert_close(
        got, ref, atol=2e-5, rtol=1e-8
    )  # trapezoid error ~1e-5 N on ~5e3 N


def test_plant_step_delivers_commanded_wrench_after_rotor_transient():
    cmd = torch.tensor(
        [[800.0, -300.0, 500.0, 100.0, -200.0, 300.0]], dtype=torch.float64
    )
    eta, nu, om = (
        torch.zeros(1, 6, dtype=torch.float64),
        torch.zeros(1, 6, dtype=torch.float64),
        torch.zeros(1, 6, dtype=torch.float64),
    )
    eta[:, 2] = 40.0
    applied = []
    for _ in range(20):
        eta, nu, om, w = plant_step(
            eta,
            nu,
            om,
            cmd,
            torch.zeros(1, 3, dtype=torch.float64),
            T64,
            dt=0.05,
            substeps=1,
            time_constant=0.05,
        )
        applied.append(w)
    # first step: rotors spin up from rest, less than commanded; later: converged (lag e^-20)
    assert (applied[0].abs() < cmd.abs()).all()
    torch.testing.assert_close(applied[-1], cmd, atol=1e-3, rtol=0)
    torch.testing.assert_close(
        delivered_wrench(om, T64.tam, T64.rotor_constant), cmd, atol=1e-3, rtol=0
    )


def test_plant_step_saturated_command_delivers_clipped_allocation():
    cmd = torch.tensor([[1e5, 0.0, 0.0, 0.0, 0.0, 0.0]], dtype=torch.float64)
    z = torch.zeros(1, 6, dtype=torch.float64)
    om = thrust_to_rotor_speed(
        allocate(cmd, T64.tam_pinv, P.max_thrust), T64.rotor_constant
    )
    _, _, om2, w = plant_step(
        z,
        z,
        om,
        cmd,
        torch.zeros(1, 3, dtype=torch.float64),
        T64,
        dt=0.05,
        substeps=1,
        time_constant=0.05,
    )
    clipped = np.clip(
        np.linalg.pinv(P.thruster_allocation_matrix) @ cmd[0].numpy(), -1540, 1540
    )
    np.testing.assert_allclose(
        w[0].numpy(), P.thruster_allocation_matrix @ clipped, rtol=1e-9, atol=1e-9
    )
    torch.testing.assert_close(om2, om)
