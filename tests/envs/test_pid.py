"""PolePlacementPID: gain maths against numpy, the control law against a continuous reference,
anti-windup, derivative filter, angle wrapping, and the transform's state handling in the stack."""

import math

import numpy as np
import pytest
import scipy.linalg
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from torchrl_bier.envs import RexROV2Params, make_uuv_env
from torchrl_bier.envs.pid import (
    PID_STATE_KEYS,
    PIDConfig,
    PolePlacementPID,
    monic_coefficients,
    pid_control,
    pole_placement_gains,
)

TAU_MIN, TAU_MAX = PIDConfig.tau_min, PIDConfig.tau_max
taus = st.floats(TAU_MIN, TAU_MAX, allow_nan=False)


def test_bounds_are_the_papers():
    assert TAU_MIN == 0.025
    assert TAU_MAX == pytest.approx(3.338, abs=5e-4)  # 10 / ln 20


@settings(max_examples=60, deadline=None)
@given(st.lists(taus, min_size=3, max_size=3))
def test_monic_coefficients_match_numpy_poly(tau):
    kd, kp, ki = monic_coefficients(torch.tensor(tau, dtype=torch.float64))
    coeffs = np.poly([-1.0 / t for t in tau])  # [1, c2, c1, c0]
    np.testing.assert_allclose(
        [1.0, float(kd), float(kp), float(ki)], coeffs, rtol=1e-12
    )
    for t in tau:  # every -1/tau_i is a root (checked by value: repeated roots are ill-conditioned)
        lam = -1.0 / t
        terms = [lam**3, float(kd) * lam**2, float(kp) * lam, float(ki)]
        assert abs(sum(terms)) <= 1e-12 * sum(abs(x) for x in terms)


def test_gains_are_dof_major_and_scaled_by_effective_inertia():
    g = torch.Generator().manual_seed(0)
    poles = TAU_MIN + (TAU_MAX - TAU_MIN) * torch.rand(
        4, 18, generator=g, dtype=torch.float64
    )
    inertia = torch.tensor(RexROV2Params().effective_inertia)
    kp, ki, kd = pole_placement_gains(poles, inertia)
    assert kp.shape == ki.shape == kd.shape == (4, 6)
    for b in range(4):
        for d in range(6):
            c = np.poly([-1.0 / float(t) for t in poles[b, 3 * d : 3 * d + 3]])
            m = float(inertia[d])
            np.testing.assert_allclose(
                [float(kd[b, d]), float(kp[b, d]), float(ki[b, d])],
                m * c[1:],
                rtol=1e-12,
            )


def test_effective_inertia_is_the_published_diagonal():
    np.testing.assert_allclose(
        RexROV2Params().effective_inertia,
        [2642.66, 3084.87, 5522.77, 1060.29, 1636.89, 915.55],
        atol=0.01,
    )


@settings(max_examples=40, deadline=None)
@given(st.lists(taus, min_size=3, max_size=3), st.floats(100.0, 6000.0))
def test_closed_loop_poles_of_a_double_integrator_are_the_chosen_ones(tau, inertia):
    """I x'' = u with u = -(k_p x + k_i z + k_d x'), z' = x: eigenvalues are -1/tau_i."""
    kp, ki, kd = pole_placement_gains(
        torch.tensor(tau * 6, dtype=torch.float64),
        torch.full((6,), inertia, dtype=torch.float64),
    )
    kp, ki, kd = float(kp[0]), float(ki[0]), float(kd[0])
    a = np.array(
        [
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            [-ki / inertia, -kp / inertia, -kd / inertia],
        ]
    )
    for t in tau:  # det(A - lambda I) vanishes at every chosen pole
        lam = -1.0 / t
        scale = np.prod(np.abs(np.linalg.eigvals(a)) + abs(lam))
        assert abs(np.linalg.det(a - lam * np.eye(3))) <= 1e-9 * scale
    np.testing.assert_allclose(
        np.sort(np.linalg.eigvals(a).real).sum(), sum(-1.0 / t for t in tau), rtol=1e-9
    )


def _simulate_double_integrator(tau, inertia, dt, steps, x0, v0):
    """Discrete PID on I x'' = u (exact zero-order-hold plant), no filter, no saturation."""
    poles = torch.tensor(list(tau) * 6, dtype=torch.float64).reshape(1, 18)
    kp, ki, kd = pole_placement_gains(
        poles, torch.full((6,), inertia, dtype=torch.float64)
    )
    limit = torch.full((6,), 1e12, dtype=torch.float64)
    mask = torch.zeros(6, dtype=torch.float64)
    x = torch.full((1, 6), x0, dtype=torch.float64)
    v = torch.full((1, 6), v0, dtype=torch.float64)
    z = torch.zeros(1, 6, dtype=torch.float64)
    d = torch.full((1, 6), v0, dtype=torch.float64)
    prev = x - v * dt  # so that the first difference is the true velocity
    out = []
    for _ in range(steps):
        u, z, d = pid_control(
            x,
            z,
            d,
            prev,
            kp,
            ki,
            kd,
            dt=dt,
            filter_alpha=0.0,
            wrench_limit=limit,
            angle_mask=mask,
            anti_windup=False,
        )
        prev = x
        acc = u / inertia
        x = x + v * dt + 0.5 * acc * dt * dt
        v = v + acc * dt
        out.append(float(x[0, 0]))
    return np.array(out)


def test_discrete_law_converges_to_the_continuous_closed_loop():
    tau, inertia, x0 = (0.8, 1.5, 2.5), 1060.29, 0.3
    t_end = 8.0
    ref_a = np.array(
        [
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            [
                -1 / (0.8 * 1.5 * 2.5),
                -(1 / 1.2 + 1 / 2.0 + 1 / 3.75),
                -(1 / 0.8 + 1 / 1.5 + 1 / 2.5),
            ],
        ]
    )
    ref = (scipy.linalg.expm(ref_a * t_end) @ np.array([0.0, x0, 0.0]))[1]
    errs = []
    for dt in (0.01, 0.005):
        traj = _simulate_double_integrator(tau, inertia, dt, round(t_end / dt), x0, 0.0)
        errs.append(abs(traj[-1] - ref))
    assert errs[0] < 0.01 * x0
    assert errs[1] < 0.6 * errs[0]  # first-order convergence in dt


def test_derivative_filter_is_the_exact_first_order_lowpass():
    dt, tf, c = 0.05, 0.1, 0.7
    alpha = math.exp(-dt / tf)
    zeros = torch.zeros(1, 6, dtype=torch.float64)
    ones = torch.ones(1, 6, dtype=torch.float64)
    d = zeros
    prev = zeros
    for k in range(1, 8):
        e = torch.full((1, 6), c * k * dt, dtype=torch.float64)  # ramp, de/dt = c
        _, _, d = pid_control(
            e,
            zeros,
            d,
            prev,
            ones,
            ones,
            ones,
            dt=dt,
            filter_alpha=alpha,
            wrench_limit=torch.full((6,), 1e9, dtype=torch.float64),
            angle_mask=torch.zeros(6, dtype=torch.float64),
        )
        prev = e
        np.testing.assert_allclose(d.numpy(), c * (1 - alpha**k), rtol=1e-12)


def test_angle_differences_are_wrapped():
    dt = 0.05
    prev = torch.tensor([[3.10, 0.0, 0.0, 3.10, -3.10, 3.10]], dtype=torch.float64)
    e = torch.tensor([[-3.10, 0.0, 0.0, -3.10, 3.10, -3.10]], dtype=torch.float64)
    mask = torch.tensor([0.0, 0, 0, 1, 1, 1], dtype=torch.float64)
    one = torch.ones(1, 6, dtype=torch.float64)
    _, _, d = pid_control(
        e,
        0 * one,
        0 * one,
        prev,
        one,
        one,
        one,
        dt=dt,
        filter_alpha=0.0,
        wrench_limit=torch.full((6,), 1e9, dtype=torch.float64),
        angle_mask=mask,
    )
    gap = 2 * math.pi - 6.2
    np.testing.assert_allclose(
        d[0, 3:].numpy(), [gap / dt, -gap / dt, gap / dt], rtol=1e-9
    )
    assert float(d[0, 0]) == pytest.approx(-6.2 / dt)  # a velocity is not wrapped


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(-5.0, 5.0), min_size=6, max_size=6),
    st.lists(taus, min_size=18, max_size=18),
    st.integers(1, 40),
)
def test_output_and_integrator_stay_within_limits(err, poles, steps):
    p = RexROV2Params()
    limit = torch.tensor(p.max_axis_wrench)
    kp, ki, kd = pole_placement_gains(
        torch.tensor(poles, dtype=torch.float64), torch.tensor(p.effective_inertia)
    )
    e = torch.tensor(err, dtype=torch.float64)
    z = torch.zeros(6, dtype=torch.float64)
    d = torch.zeros(6, dtype=torch.float64)
    mask = torch.tensor([0.0, 0, 0, 1, 1, 1], dtype=torch.float64)
    for _ in range(steps):
        w, z, d = pid_control(
            e,
            z,
            d,
            e,
            kp,
            ki,
            kd,
            dt=0.05,
            filter_alpha=0.6,
            wrench_limit=limit,
            angle_mask=mask,
        )
        assert torch.isfinite(w).all() and torch.isfinite(z).all()
        assert bool((w.abs() <= limit * (1 + 1e-12)).all())
        assert bool(((ki * z).abs() <= limit * (1 + 1e-9)).all())


def test_anti_windup_freezes_the_integrator_in_saturation_and_recovers_faster():
    """A persistent error that saturates the output: without anti-windup the integrator winds up
    and the output stays saturated long after the error flips sign."""
    dt = 0.05
    poles = torch.full((18,), 1.0, dtype=torch.float64)
    inertia = torch.full((6,), 1000.0, dtype=torch.float64)
    kp, ki, kd = pole_placement_gains(poles, inertia)
    limit = torch.full((6,), 500.0, dtype=torch.float64)
    mask = torch.zeros(6, dtype=torch.float64)

    def run(anti_windup):
        z = torch.zeros(6, dtype=torch.float64)
        d = torch.zeros(6, dtype=torch.float64)
        prev = torch.zeros(6, dtype=torch.float64)
        outs = []
        for k in range(200):
            e = torch.full((6,), 1.0 if k < 100 else -0.1, dtype=torch.float64)
            w, z, d = pid_control(
                e,
                z,
                d,
                prev,
                kp,
                ki,
                kd,
                dt=dt,
                filter_alpha=0.0,
                wrench_limit=limit,
                angle_mask=mask,
                anti_windup=anti_windup,
            )
            prev = e
            outs.append(float(w[0]))
        return np.array(outs), z

    with_aw, z_aw = run(True)
    without, z_no = run(False)
    assert np.all(with_aw[:100] == -500.0) and np.all(without[:100] == -500.0)
    # with anti-windup the integrator did not grow while saturated (k_p e alone saturates)
    assert float(z_aw[0]) < 0.0  # it then integrated the negative error only
    assert float(z_no[0]) > 4.0
    assert with_aw[101] > 0.0  # leaves saturation right after the flip
    assert without[150] == -500.0  # still wound up 2.5 s later


def test_config_and_constructor_validation():
    with pytest.raises(ValueError, match="tau_min"):
        PIDConfig(tau_min=0.5, tau_max=0.1)
    with pytest.raises(ValueError, match="derivative_filter_time"):
        PIDConfig(derivative_filter_time=-1.0)
    with pytest.raises(ValueError, match="inertia"):
        PolePlacementPID(inertia=[1.0] * 5, wrench_limit=[1.0] * 6)
    with pytest.raises(ValueError, match="wrench_limit"):
        PolePlacementPID(inertia=[1.0] * 6, wrench_limit=[0.0] * 6)
    with pytest.raises(ValueError, match="dt"):
        PolePlacementPID(inertia=[1.0] * 6, wrench_limit=[1.0] * 6, dt=0.0)


# ----------------------------------------------------------------------- the transform in the stack
def test_action_spec_is_bounded_poles_and_wrench_reaches_the_base_env():
    env = make_uuv_env("train", num_envs=3, seed=0)
    spec = env.full_action_spec["action"]
    assert spec.shape == (3, 18)
    assert float(spec.space.low.min()) == pytest.approx(TAU_MIN) and float(
        spec.space.high.max()
    ) == pytest.approx(TAU_MAX)
    assert env.base_env.full_action_spec["action"].shape == (3, 6)
    for key in PID_STATE_KEYS:
        assert (
            key in env.full_state_spec.keys()
            and key in env.full_observation_spec.keys()
        )
    td = env.reset()
    for key in PID_STATE_KEYS[:2]:
        assert bool((td[key] == 0).all())
    assert torch.equal(td["pid_prev_error"], td["errors"])
    td["action"] = torch.full((3, 18), 0.5)
    out = env.step(td.clone())
    assert out["action"].shape == (3, 18)  # the collected data keeps the poles
    # the wrench handed to the base env, against an independent numpy computation of the law
    pid = env.transform[0]
    wrench = pid._inv_call(td.clone())["action"]
    assert wrench.shape == (3, 6)
    p = RexROV2Params()
    c = np.poly([-2.0, -2.0, -2.0])  # three poles at tau = 0.5
    kp, ki = c[2] * p.effective_inertia, c[3] * p.effective_inertia
    e = td["errors"].double().numpy()
    raw = -(
        kp * e + ki * 0.05 * e
    )  # first step: derivative 0 (prev error = reset error)
    sat = np.abs(raw) > p.max_axis_wrench
    raw = np.where(sat, -kp * e, raw)  # conditional integration: frozen where saturated
    expected = np.clip(raw, -p.max_axis_wrench, p.max_axis_wrench)
    np.testing.assert_allclose(wrench.double().numpy(), expected, rtol=1e-5, atol=1e-3)
    np.testing.assert_allclose(
        out["next", "pid_integral"].double().numpy(),
        np.where(sat, 0.0, 0.05 * e),
        rtol=1e-5,
        atol=1e-9,
    )
    torch.testing.assert_close(out["next", "pid_prev_error"], td["errors"])


def test_pid_state_resets_per_env_and_survives_partial_resets():
    env = make_uuv_env("train", num_envs=4, seed=1)
    td = env.reset()
    poles = torch.full((4, 18), 1.0)
    for _ in range(5):
        td["action"] = poles
        td = env.step_mdp(env.step(td))
    before = {k: td[k].clone() for k in PID_STATE_KEYS}
    assert bool((before["pid_integral"].abs().sum(-1) > 0).all())
    td["_reset"] = torch.tensor([[True], [False], [True], [False]])
    td = env.reset(td)
    for k in PID_STATE_KEYS:
        torch.testing.assert_close(td[k][[1, 3]], before[k][[1, 3]])
    assert bool((td["pid_integral"][[0, 2]] == 0).all())
    assert bool((td["pid_derivative"][[0, 2]] == 0).all())
    torch.testing.assert_close(td["pid_prev_error"][[0, 2]], td["errors"][[0, 2]])


def test_float64_stack_keeps_dtype():
    env = make_uuv_env("train", num_envs=2, seed=0, dtype=torch.float64)
    td = env.reset()
    td["action"] = torch.full((2, 18), 1.0, dtype=torch.float64)
    out = env.step(td)
    for k in PID_STATE_KEYS:
        assert out["next", k].dtype == torch.float64


def test_state_dict_round_trip_of_the_transforms():
    env = make_uuv_env("train", num_envs=2, seed=0)
    sd = env.transform.state_dict()
    assert {
        "transforms.0.inertia",
        "transforms.0.wrench_limit",
        "transforms.0.angle_mask",
        "transforms.1.default_action",
    } <= set(sd)
    other = make_uuv_env(
        "train", num_envs=2, seed=0, default_action=torch.full((18,), 2.0)
    )
    other.transform.load_state_dict(sd)
    td_a, td_b = env.reset(), other.reset()
    torch.testing.assert_close(
        td_a["observation"], td_b["observation"]
    )  # default action restored
