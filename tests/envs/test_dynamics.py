"""Fossen model of the RexROV2: helpers against textbook references, and the invariants
of docs/rexrov2.md#invariants-the-tests-check."""

import dataclasses
import math

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from torchrl_bier.envs.dynamics import (
    coriolis_forces,
    coriolis_matrix,
    damping_forces,
    damping_matrix,
    jacobian,
    kinetic_energy,
    restoring_forces,
    rk4_step,
    state_derivative,
)
from torchrl_bier.envs.geometry import (
    euler_rate_matrix,
    rotation_matrix,
    skew,
    wrap_angle,
)
from torchrl_bier.envs.params import RexROV2Params

F64 = torch.float64
P = RexROV2Params()
T64 = P.tensors(dtype=F64)
NO_CURRENT = torch.zeros(3, dtype=F64)


def _gen(seed):
    return torch.Generator().manual_seed(seed)


def _params(**kw):
    return dataclasses.replace(P, **kw)


NEUTRAL = dict(volume=P.mass / P.rho)  # W = B
UNDAMPED = dict(linear_damping=(0.0,) * 6, quadratic_damping=(0.0,) * 6)
CENTRED = dict(r_b_flu=(0.0, 0.0, 0.0))  # r_b = r_g: no restoring moment


def test_skew_is_the_cross_product():
    a, b = torch.randn(2, 10, 3, generator=_gen(0), dtype=F64)
    torch.testing.assert_close(
        (skew(a) @ b.unsqueeze(-1)).squeeze(-1), torch.linalg.cross(a, b, dim=-1)
    )
    torch.testing.assert_close(skew(a), -skew(a).transpose(-1, -2))


def test_wrap_angle_range_and_identity():
    x = torch.linspace(-20, 20, 10001, dtype=F64)
    w = wrap_angle(x)
    assert (w > -math.pi).all() and (w <= math.pi).all()
    torch.testing.assert_close(torch.sin(w), torch.sin(x))
    torch.testing.assert_close(torch.cos(w), torch.cos(x))


def test_rotation_matrix_against_scipy_zyx():
    e = (torch.rand(50, 3, generator=_gen(1), dtype=F64) - 0.5) * 2 * math.pi
    ref = Rotation.from_euler("ZYX", e.flip(-1).numpy()).as_matrix()
    np.testing.assert_allclose(rotation_matrix(e).numpy(), ref, atol=1e-12)


def test_euler_rate_matrix_matches_rotation_kinematics():
    """R(eta + T w dt) ~= R(eta) exp(S(w) dt): the Euler rates produced by T are those
    of R_dot = R S(w)."""
    e = (torch.rand(20, 3, generator=_gen(2), dtype=F64) - 0.5) * torch.tensor(
        [2.0, 2.0, 6.0], dtype=F64
    )
    w = torch.randn(20, 3, generator=_gen(3), dtype=F64)
    dt = 1e-6
    r_next = rotation_matrix(
        e + dt * (euler_rate_matrix(e) @ w.unsqueeze(-1)).squeeze(-1)
    )
    r_ref = rotation_matrix(e) @ torch.linalg.matrix_exp(dt * skew(w))
    torch.testing.assert_close(r_next, r_ref, atol=1e-10, rtol=0)


def test_jacobian_blocks():
    eta = torch.randn(7, 6, generator=_gen(4), dtype=F64)
    j = jacobian(eta)
    torch.testing.assert_close(j[:, :3, :3], rotation_matrix(eta[:, 3:]))
    torch.testing.assert_close(j[:, 3:, 3:], euler_rate_matrix(eta[:, 3:]))
    assert (j[:, :3, 3:] == 0).all() and (j[:, 3:, :3] == 0).all()


@pytest.mark.parametrize(
    "which", ["rigid_body_mass_matrix", "added_mass", "mass_matrix"]
)
def test_coriolis_is_skew_symmetric_and_vector_form_agrees(which):
    """Invariant 1: x^T C(nu) x = 0 for any x, nu (C_RB, C_A and their sum)."""
    m = torch.tensor(getattr(P, which), dtype=F64)
    nu, x = torch.randn(2, 100, 6, generator=_gen(5), dtype=F64)
    c = coriolis_matrix(m, nu)
    torch.testing.assert_close(c, -c.transpose(-1, -2))
    quad = (x.unsqueeze(-2) @ c @ x.unsqueeze(-1)).squeeze()
    assert quad.abs().max() < 1e-9 * (
        m.abs().max() * nu.abs().max() * x.abs().max() ** 2
    )
    torch.testing.assert_close(
        coriolis_forces(m, nu), (c @ nu.unsqueeze(-1)).squeeze(-1)
    )


def test_damping_dissipates():
    """Invariant 5: nu^T D(nu) nu >= 0."""
    nu = torch.randn(1000, 6, generator=_gen(6), dtype=F64) * 3
    d = damping_matrix(nu, T64.linear_damping, T64.quadratic_damping)
    power = (nu.unsqueeze(-2) @ d @ nu.unsqueeze(-1)).squeeze()
    assert (power >= 0).all()
    torch.testing.assert_close(
        damping_forces(nu, T64.linear_damping, T64.quadratic_damping),
        (d @ nu.unsqueeze(-1)).squeeze(-1),
    )


def test_restoring_forces_match_fossen_closed_form():
    g = _gen(7)
    eta = torch.randn(30, 6, generator=g, dtype=F64)
    W, B = 1000.0, 1100.0
    rg, rb = torch.randn(2, 3, generator=g, dtype=F64) * 0.2
    got = restoring_forces(eta, W, B, rg, rb)
    ph, th = eta[:, 3], eta[:, 4]
    sph, cph, sth, cth = ph.sin(), ph.cos(), th.sin(), th.cos()
    xg, yg, zg = rg
    xb, yb, zb = rb
    ref = torch.stack(
        [
            (W - B) * sth,
            -(W - B) * cth * sph,
            -(W - B) * cth * cph,
            -(yg * W - yb * B) * cth * cph + (zg * W - zb * B) * cth * sph,
            (zg * W - zb * B) * sth + (xg * W - xb * B) * cth * cph,
            -(xg * W - xb * B) * cth * sph - (yg * W - yb * B) * sth,
        ],
        -1,
    )
    torch.testing.assert_close(got, ref)


def test_state_derivative_matches_matrix_form_with_current():
    """Fused vector form == M^-1(tau - C(nu_r)nu_r - D(nu_r)nu_r - g) + d/dt nu_c and
    eta_dot = J nu."""
    g = _gen(8)
    n = 64
    eta = torch.randn(n, 6, generator=g, dtype=F64)
    nu = torch.randn(n, 6, generator=g, dtype=F64)
    tau = torch.randn(n, 6, generator=g, dtype=F64) * 500
    vc = torch.randn(n, 3, generator=g, dtype=F64) * 0.5
    eta_dot, nu_dot = state_derivative(eta, nu, tau, vc, P)
    r = rotation_matrix(eta[:, 3:])
    vc_b = (r.transpose(-1, -2) @ vc.unsqueeze(-1)).squeeze(-1)
    nu_r = nu - torch.cat([vc_b, torch.zeros_like(vc_b)], -1)
    m = T64.mass_matrix
    rhs = (
        tau
        - (coriolis_matrix(m, nu_r) @ nu_r.unsqueeze(-1)).squeeze(-1)
        - (
            damping_matrix(nu_r, T64.linear_damping, T64.quadratic_damping)
            @ nu_r.unsqueeze(-1)
        ).squeeze(-1)
        - restoring_forces(
            eta, P.weight, P.buoyancy, torch.tensor(P.r_g), torch.tensor(P.r_b)
        )
    )
    nu_r_dot = torch.linalg.solve(m, rhs.unsqueeze(-1)).squeeze(-1)
    # d/dt (R^T v_c) by finite differences along the rotation kinematics
    h = 1e-5  # central difference, error O(h^2)

    def vc_body(step):
        eta_h = eta + step * (jacobian(eta) @ nu.unsqueeze(-1)).squeeze(-1)
        return (
            rotation_matrix(eta_h[:, 3:]).transpose(-1, -2) @ vc.unsqueeze(-1)
        ).squeeze(-1)

    nu_c_dot = torch.cat(
        [(vc_body(h) - vc_body(-h)) / (2 * h), torch.zeros_like(vc_b)], -1
    )
    torch.testing.assert_close(nu_dot, nu_r_dot + nu_c_dot, atol=1e-7, rtol=1e-7)
    torch.testing.assert_close(eta_dot, (jacobian(eta) @ nu.unsqueeze(-1)).squeeze(-1))


def test_state_derivative_broadcasts_and_float32():
    eta = torch.zeros(6)
    eta[3] = 0.3
    e64, n64 = state_derivative(
        eta.double(),
        torch.ones(6, dtype=F64),
        torch.zeros(6, dtype=F64),
        torch.zeros(3, dtype=F64),
        P,
    )
    e32, n32 = state_derivative(
        eta.expand(4, 6), torch.ones(4, 6), torch.zeros(6), torch.zeros(3), P
    )
    assert n32.shape == (4, 6)
    torch.testing.assert_close(n32, n64.float().expand(4, 6), rtol=1e-5, atol=1e-5)


def _integrate(
    params, eta, nu, steps, dt=0.05, tau=None, current=NO_CURRENT, substeps=1
):
    tau = torch.zeros_like(nu) if tau is None else tau
    tr = [(eta, nu)]
    for _ in range(steps):
        eta, nu = rk4_step(eta, nu, tau, current, params, dt, substeps)
        tr.append((eta, nu))
    return tr


def _random_state(seed, n=8, speed=0.5):
    g = _gen(seed)
    eta = torch.randn(n, 6, generator=g, dtype=F64) * 0.3
    nu = torch.randn(n, 6, generator=g, dtype=F64) * speed
    return eta, nu


def test_kinetic_energy_conserved_without_damping_and_restoring():
    """Invariant 2: D = 0, tau = 0, W = B, r_b = r_g, no current: 1/2 nu^T M nu is constant."""
    p = _params(**UNDAMPED, **NEUTRAL, **CENTRED)
    eta, nu = _random_state(9)
    drift = []
    for substeps in (1, 2, 4):
        tr = _integrate(p, eta, nu, 100, substeps=substeps)
        e = torch.stack([kinetic_energy(n, T64.mass_matrix) for _, n in tr])
        drift.append(float(((e - e[0]).abs() / e[0]).max()))
    # RK4 is not symplectic: the drift is truncation error and vanishes at (at least) 4th order
    assert drift[2] < 1e-8
    assert drift[1] < drift[0] / 16 and drift[2] < drift[1] / 16


def test_total_energy_conserved_with_restoring_forces():
    """Invariant 3: with gravity and buoyancy, 1/2 nu^T M nu + U(eta) is constant."""
    p = _params(**UNDAMPED)
    eta, nu = _random_state(10, speed=0.2)
    tr = _integrate(p, eta, nu, 100, substeps=4)
    rg, rb = torch.tensor(p.r_g), torch.tensor(p.r_b)

    def total(eta, nu):
        r = rotation_matrix(eta[:, 3:])
        z = eta[:, 2]
        u = -p.weight * (z + (r[:, 2, :] * rg).sum(-1)) + p.buoyancy * (
            z + (r[:, 2, :] * rb).sum(-1)
        )
        return kinetic_energy(nu, T64.mass_matrix) + u

    e = torch.stack([total(*s) for s in tr])
    scale = torch.stack([kinetic_energy(n, T64.mass_matrix) for _, n in tr]).amax(0)
    assert ((e - e[0]).abs() / scale).max() < 1e-7


def test_momentum_conserved_in_ned():
    """Invariant 4: g = 0, D = tau = 0: R (M nu)_{1:3} and R (M nu)_{4:6} + p x R (M
    nu)_{1:3} constant."""
    p = _params(**UNDAMPED, **NEUTRAL, **CENTRED)
    eta, nu = _random_state(11)
    tr = _integrate(p, eta, nu, 100, substeps=4)

    def momenta(eta, nu):
        r = rotation_matrix(eta[:, 3:])
        h = nu @ T64.mass_matrix
        lin = (r @ h[:, :3].unsqueeze(-1)).squeeze(-1)
        ang = (r @ h[:, 3:].unsqueeze(-1)).squeeze(-1) + torch.linalg.cross(
            eta[:, :3], lin, dim=-1
        )
        return lin, ang

    lin0, ang0 = momenta(*tr[0])
    for s in tr[1:]:
        lin, ang = momenta(*s)
        torch.testing.assert_close(lin, lin0, atol=1e-7 * lin0.abs().max(), rtol=0)
        torch.testing.assert_close(ang, ang0, atol=1e-7 * ang0.abs().max(), rtol=0)


def test_energy_decreases_with_damping():
    """Invariant 5 along trajectories: with damping and no forcing, energy never increases."""
    p = _params(**NEUTRAL, **CENTRED)
    eta, nu = _random_state(12, speed=1.0)
    e = torch.stack(
        [kinetic_energy(n, T64.mass_matrix) for _, n in _integrate(p, eta, nu, 200)]
    )
    assert (e[1:] <= e[:-1] * (1 + 1e-12)).all()
    assert (e[-1] < 0.5 * e[0]).all()


def test_vehicle_drifts_with_the_current():
    """Invariant 6: tau = 0, W = B, no restoring moment, damping on: nu_r -> 0, the
    vehicle moves with the water."""
    p = _params(**NEUTRAL, **CENTRED)
    vc = torch.tensor([0.3, -0.4, 0.2], dtype=F64)
    eta = torch.zeros(1, 6, dtype=F64)
    eta[0, 3:] = torch.tensor([0.2, -0.1, 1.0])
    nu = torch.zeros(1, 6, dtype=F64)  # at rest in a moving current: nu_r = -nu_c
    tr = _integrate(p, eta, nu, 400, dt=0.5, current=vc)
    eta_end, nu_end = tr[-1]
    vc_b = (
        rotation_matrix(eta_end[:, 3:]).transpose(-1, -2) @ vc.unsqueeze(-1)
    ).squeeze(-1)
    rel0 = vc.norm()
    assert (nu_end[0, :3] - vc_b[0]).norm() < 0.02 * rel0
    assert nu_end[0, 3:].abs().max() < 1e-3
    ground = (rotation_matrix(eta_end[:, 3:]) @ nu_end[:, :3].unsqueeze(-1)).squeeze()
    torch.testing.assert_close(ground, vc, atol=0.02 * float(rel0), rtol=0)


def test_steady_surge_speed():
    """Invariant 7: constant surge force F, no current: d_L u + d_Q u^2 = F in steady state."""
    diag_added = tuple(
        np.diag(np.diag(np.asarray(P.added_mass_frd).reshape(6, 6))).reshape(-1)
    )
    p = _params(added_mass_frd=diag_added, **NEUTRAL, **CENTRED)
    forces = torch.tensor([100.0, 500.0, 1500.0], dtype=F64)
    tau = torch.zeros(3, 6, dtype=F64)
    tau[:, 0] = forces
    tr = _integrate(
        p,
        torch.zeros(3, 6, dtype=F64),
        torch.zeros(3, 6, dtype=F64),
        300,
        dt=0.5,
        tau=tau,
    )
    u = tr[-1][1][:, 0]
    dl, dq = P.linear_damping[0], P.quadratic_damping[0]
    u_ref = (-dl + torch.sqrt(dl * dl + 4 * dq * forces)) / (2 * dq)
    torch.testing.assert_close(u, u_ref, rtol=1e-6, atol=0)
    # (with the full, coupled added mass the surge motion is directionally unstable in yaw, the
    # classical Munk moment (M22 - M11) u v, so the invariant is checked on the decoupled model)


def test_roll_period_matches_linearisation_and_is_about_2_7_s():
    """Invariant 8: undamped small-angle roll oscillation, period about 2.7 s."""
    p = _params(**UNDAMPED, **NEUTRAL)
    eta = torch.zeros(1, 6, dtype=F64)
    eta[0, 3] = 0.01
    dt = 0.01
    tr = _integrate(p, eta, torch.zeros(1, 6, dtype=F64), 1200, dt=dt)
    phi = torch.stack([e[0, 3] for e, _ in tr]).numpy()
    down = np.where((phi[:-1] > 0) & (phi[1:] <= 0))[0]
    t_cross = (down + phi[down] / (phi[down] - phi[down + 1])) * dt
    period = np.diff(t_cross).mean()
    # independent linearisation: M x'' + G x = 0 on (v, phi) with G_phi = -z_b B (rest
    # of g is zero at W = B)
    m = np.asarray(P.mass_matrix)
    idx = [1, 3]  # sway and roll couple through M_A[1, 3]
    g_lin = np.diag([0.0, -P.r_b[2] * p.buoyancy])
    lam = np.linalg.eigvals(np.linalg.solve(m[np.ix_(idx, idx)], g_lin))
    omega = math.sqrt(max(lam.real))
    assert period == pytest.approx(2 * math.pi / omega, rel=5e-3)
    assert 2.6 < period < 2.8


def test_rk4_is_fourth_order():
    # quadratic damping off: |nu_r| is not smooth at zero and would lower the observed order
    p = _params(quadratic_damping=(0.0,) * 6)
    eta, nu = _random_state(13, n=4, speed=0.3)
    tau = torch.randn(4, 6, generator=_gen(14), dtype=F64) * 300
    ref = _integrate(p, eta, nu, 1, dt=0.5, tau=tau, substeps=256)[-1]
    errs = []
    for s in (4, 8, 16):
        got = _integrate(p, eta, nu, 1, dt=0.5, tau=tau, substeps=s)[-1]
        errs.append(float((torch.cat(got, -1) - torch.cat(ref, -1)).abs().max()))
    orders = [math.log2(errs[i] / errs[i + 1]) for i in range(2)]
    assert all(3.7 < o < 4.3 for o in orders), orders


@pytest.mark.parametrize(
    "kwargs", [dict(dt=0.0), dict(dt=-1.0), dict(substeps=0), dict(substeps=1.5)]
)
def test_rk4_bad_arguments(kwargs):
    args = dict(dt=0.05, substeps=1) | kwargs
    with pytest.raises(ValueError, match="dt|substeps"):
        rk4_step(
            torch.zeros(6),
            torch.zeros(6),
            torch.zeros(6),
            torch.zeros(3),
            P,
            args["dt"],
            args["substeps"],
        )
