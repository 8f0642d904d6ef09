"""The environment step for a few vehicles in float64 Python arithmetic (fast at small N).

:func:`task_step_scalar` is :func:`~torchrl_bier.envs.rexrov2.task_step` written out as
scalar arithmetic on Python floats, one vehicle at a time, in the same order of
operations, in float64 whatever the env's dtype (:guide:`docs/design-notes.md#envs-rexrov2`,
kernels). ``tests/envs/test_scalar_step.py`` checks it against the tensor kernel.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import torch

from torchrl_bier.envs.params import RexROV2Params
from torchrl_bier.envs.state import StepResult, VehicleState
from torchrl_bier.envs.task import UUVTaskConfig

__all__ = ["SCALAR_MAX_ENVS", "ScalarConstants", "scalar_constants", "task_step_scalar"]

#: Largest batch for which ``RexROV2Env(kernel="auto")`` takes the scalar step (its
#: cost is linear in N; see
#: :guide:`docs/benchmarks.md#figures-formerly-in-the-packages-docstrings`).
SCALAR_MAX_ENVS = 8

_TWO_PI = 2.0 * math.pi


class ScalarConstants(NamedTuple):
    """The model's constants as Python floats (rows of the matrices as tuples), computed
    in float64."""

    mass_matrix: tuple  # 6 rows of 6
    mass_matrix_inv: tuple  # 6 rows of 6
    linear_damping: tuple  # 6
    quadratic_damping: tuple  # 6
    weight_minus_buoyancy: float
    restoring_moment_arm: tuple  # 3
    tam: tuple  # 6 rows of n
    tam_pinv: tuple  # n rows of 6
    rotor_constant: float
    max_thrust: float


def scalar_constants(params: RexROV2Params) -> ScalarConstants:
    """:class:`ScalarConstants` of ``params`` (from its float64 tensors).

    Examples:
        >>> k = scalar_constants(RexROV2Params())
        >>> len(k.tam_pinv), len(k.tam_pinv[0])  # 6 thrusters, 6 wrench components
        (6, 6)
    """
    t = params.tensors(dtype=torch.float64)

    def rows(m):
        return tuple(tuple(r) for r in m.tolist())

    return ScalarConstants(
        rows(t.mass_matrix),
        rows(t.mass_matrix_inv),
        tuple(t.linear_damping.tolist()),
        tuple(t.quadratic_damping.tolist()),
        float(t.weight_minus_buoyancy),
        tuple(t.restoring_moment_arm.tolist()),
        rows(t.tam),
        rows(t.tam_pinv),
        float(t.rotor_constant),
        float(t.max_thrust),
    )


def _mv6(m, x0, x1, x2, x3, x4, x5):
    """``M x`` for a 6 x 6 matrix given as rows."""
    return [
        r[0] * x0 + r[1] * x1 + r[2] * x2 + r[3] * x3 + r[4] * x4 + r[5] * x5 for r in m
    ]


def _xdot(x, wrench, cur, k: ScalarConstants):
    """Fossen's right-hand side of one vehicle, ``x = eta + nu`` (12 floats) -> 12 floats."""
    phi, theta, psi = x[3], x[4], x[5]
    sphi, cphi = math.sin(phi), math.cos(phi)
    sth, cth = math.sin(theta), math.cos(theta)
    spsi, cpsi = math.sin(psi), math.cos(psi)
    # R = Rz(psi) Ry(theta) Rx(phi), body -> NED
    r00, r10, r20 = cth * cpsi, cth * spsi, -sth
    r01 = -cphi * spsi + sphi * sth * cpsi
    r02 = sphi * spsi + cphi * sth * cpsi
    r11 = cphi * cpsi + sphi * sth * spsi
    r12 = -sphi * cpsi + cphi * sth * spsi
    r21, r22 = sphi * cth, cphi * cth
    u, v, w, p, q, r = x[6], x[7], x[8], x[9], x[10], x[11]
    c0, c1, c2 = cur
    # body current R^T v_c and relative linear velocity
    vb0 = r00 * c0 + r10 * c1 + r20 * c2
    vb1 = r01 * c0 + r11 * c1 + r21 * c2
    vb2 = r02 * c0 + r12 * c1 + r22 * c2
    ur, vr, wr = u - vb0, v - vb1, w - vb2
    h0, h1, h2, h3, h4, h5 = _mv6(k.mass_matrix, ur, vr, wr, p, q, r)
    wb = k.weight_minus_buoyancy
    ra0, ra1, ra2 = k.restoring_moment_arm
    # up = R^T e3 = (r20, r21, r22)
    f0 = (q * h2 - r * h1) - wb * r20
    f1 = (r * h0 - p * h2) - wb * r21
    f2 = (p * h1 - q * h0) - wb * r22
    # v_r x a + w x h[3:] - arm x up
    f3 = (vr * h2 - wr * h1) + (q * h5 - r * h4) - (ra1 * r22 - ra2 * r21)
    f4 = (wr * h0 - ur * h2) + (r * h3 - p * h5) - (ra2 * r20 - ra0 * r22)
    f5 = (ur * h1 - vr * h0) + (p * h4 - q * h3) - (ra0 * r21 - ra1 * r20)
    ld, qd = k.linear_damping, k.quadratic_damping
    nr = (ur, vr, wr, p, q, r)
    f = (f0, f1, f2, f3, f4, f5)
    rhs = [wrench[i] - (f[i] + nr[i] * (ld[i] + qd[i] * abs(nr[i]))) for i in range(6)]
    nd = _mv6(k.mass_matrix_inv, *rhs)
    # d/dt (R^T v_c) = v_c^b x w
    nd[0] += vb1 * r - vb2 * q
    nd[1] += vb2 * p - vb0 * r
    nd[2] += vb0 * q - vb1 * p
    t1 = (q * sphi + r * cphi) / cth
    return [
        r00 * u + r01 * v + r02 * w,
        r10 * u + r11 * v + r12 * w,
        r20 * u + r21 * v + r22 * w,
        p + t1 * sth,
        q * cphi - r * sphi,
        t1,
    ] + nd


def _rk4(x, wrench, cur, k: ScalarConstants, dt: float, substeps: int):
    """``substeps`` classical RK4 steps over ``dt`` with the wrench held."""
    h = dt / substeps
    hh, h6 = 0.5 * h, h / 6.0
    for _ in range(substeps):
        k1 = _xdot(x, wrench, cur, k)
        k2 = _xdot([a + hh * b for a, b in zip(x, k1, strict=True)], wrench, cur, k)
        k3 = _xdot([a + hh * b for a, b in zip(x, k2, strict=True)], wrench, cur, k)
        k4 = _xdot([a + h * b for a, b in zip(x, k3, strict=True)], wrench, cur, k)
        x = [
            a + h6 * (b1 + 2.0 * (b2 + b3) + b4)
            for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4, strict=True)
        ]
    return x


def _sign(x: float) -> float:
    return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)


def _mean_thrust(
    omega: float,
    omega_cmd: float,
    dt: float,
    tau: float,
    a: float,
    rotor_constant: float,
) -> float:
    """:func:`torchrl_bier.envs.thrusters.mean_thrust` for one rotor (``a = exp(-dt / T)``)."""
    c, d = omega_cmd, omega - omega_cmd
    w1 = c + d * a
    cd2, d2h, c2 = 2.0 * c * d, 0.5 * d * d, c * c
    phi_1 = -tau * (cd2 + d2h)
    phi_a = c2 * dt - (tau * a) * (cd2 + d2h * a)
    if omega * w1 < 0:  # the rotor reverses inside the step (then d != 0)
        xs = min(max(-c / d, a), 1.0)
        phi_s = -tau * (c2 * math.log(xs) + xs * (cd2 + d2h * xs))
        total = _sign(omega) * (2.0 * phi_s - phi_1 - phi_a)
    else:
        total = _sign(omega + w1) * (phi_a - phi_1)
    return rotor_constant * total / dt


def _wrap(a: float) -> float:
    """:func:`torchrl_bier.envs.geometry.wrap_angle` (Python's ``%`` has
    ``torch.remainder``'s sign rule)."""
    return math.pi - (math.pi - a) % _TWO_PI


def _thrusters(om: list, wcmd: list, k: ScalarConstants, dt: float, tc: float, decay):
    """One vehicle's thrusters over a step: pinv allocation, clip, rotor-speed command,
    exact mean thrust; returns ``(omega_cmd, applied wrench)``."""
    fmax, kr = k.max_thrust, k.rotor_constant
    omega_cmd = []
    for row in k.tam_pinv:
        fi = (
            row[0] * wcmd[0]
            + row[1] * wcmd[1]
            + row[2] * wcmd[2]
            + row[3] * wcmd[3]
            + row[4] * wcmd[4]
            + row[5] * wcmd[5]
        )
        fi = fmax if fi > fmax else (-fmax if fi < -fmax else fi)
        omega_cmd.append(_sign(fi) * math.sqrt(abs(fi) / kr))
    n_thr = len(k.tam_pinv)
    thrust = [
        _mean_thrust(om[j], omega_cmd[j], dt, tc, decay, kr) for j in range(n_thr)
    ]
    applied = [sum(r[j] * thrust[j] for j in range(n_thr)) for r in k.tam]
    return omega_cmd, applied


def _success(thr: int, steps: int, was_paid: bool, errors: list, task: UUVTaskConfig):
    """:func:`~torchrl_bier.envs.task.success_outcome` for one vehicle: ``(thr, success,
    paid, terminated, truncated)``."""
    thr = thr + 1 if all(abs(a) <= task.success_threshold for a in errors) else 0
    success = thr >= task.success_steps
    if task.success_mode == "continue":
        paid, terminated = thr == task.success_steps and not was_paid, False
        truncated = steps >= task.max_episode_steps
    else:  # "terminate" and "terminal_value"
        paid, terminated = success, success
        truncated = steps >= task.max_episode_steps and not success
    return thr, success, paid, terminated, truncated


def _reward(e_l2: float, paid: bool, steps: int, task: UUVTaskConfig) -> float:
    """:func:`~torchrl_bier.envs.task.tracking_reward` for one vehicle."""
    reward_scale = task.reward_scale
    z = task.error_scale * e_l2
    # z * z, not z**2: an overflow gives inf (exp -> 0), never OverflowError
    reward = reward_scale * math.exp(-(z * z))
    bonus = task.success_bonus
    if task.success_mode == "terminal_value":
        left = task.max_episode_steps - steps
        g = float(task.terminal_discount)
        if g == 1.0:
            bonus = bonus + reward_scale * left
        else:
            bonus = bonus + reward_scale * g * (1.0 - g**left) / (1.0 - g)
    if task.success_reward == "add":
        reward = reward + bonus * paid
    elif paid:
        reward = bonus
    return reward


def _rate_cost(applied: list, prev: list, steps: int, task: UUVTaskConfig) -> float:
    """:func:`~torchrl_bier.envs.task.wrench_rate_cost` for one vehicle (``steps``: the
    steps taken before this one)."""
    c, b = task.wrench_rate_penalty, task.wrench_rate_bound
    if c == 0 or steps == 0:
        return 0.0
    excess = [
        max(0.0, abs(a - p) / b - 1.0) for a, p in zip(applied, prev, strict=True)
    ]
    return c * sum(excess) / len(excess)


def _vehicle_step(row: tuple, k: ScalarConstants, task, substeps: int, tc: float):
    """One vehicle's step from its state row; returns its 15 output rows (the order of
    :func:`_stack_result`)."""
    e, v, om, cur, jcur, (jstep,), (sp,), (steps,), (thr,), wcmd, (was_paid,), prev = (
        row
    )
    if steps == jstep:
        cur = jcur
    dt = task.control_dt
    decay = math.exp(-dt / tc)
    omega_cmd, applied = _thrusters(om, wcmd, k, dt, tc, decay)
    rate_cost = _rate_cost(applied, prev, steps, task)
    x = _rk4(e + v, applied, cur, k, dt, substeps)
    new_omega = [c + (o - c) * decay for o, c in zip(om, omega_cmd, strict=True)]
    new_eta = x[:3] + [_wrap(a) for a in x[3:6]]
    new_nu = x[6:]
    steps += 1
    errors = [new_nu[0] - sp, new_nu[1], new_nu[2]] + [_wrap(a) for a in new_eta[3:6]]
    e_l2 = math.sqrt(sum(a * a for a in errors))
    thr, success, paid, terminated, truncated = _success(
        thr, steps, was_paid, errors, task
    )
    reward = _reward(e_l2, paid, steps, task) - rate_cost
    return (
        new_eta,
        new_nu,
        new_omega,
        cur,
        applied,
        [steps],
        [thr],
        errors,
        [e_l2],
        [success],
        [reward],
        [terminated],
        [truncated],
        [terminated or truncated],
        [was_paid or paid],
    )


def _stack_result(state: VehicleState, columns: list) -> StepResult:
    """The :class:`~torchrl_bier.envs.state.StepResult` of the vehicles' output rows."""
    dtype, device = state.eta.dtype, state.eta.device

    def f(rows):
        return torch.tensor(rows, dtype=dtype, device=device)

    def i(rows):
        return torch.tensor(rows, dtype=torch.int64, device=device)

    def b(rows):
        return torch.tensor(rows, dtype=torch.bool, device=device)

    (eta, nu, omega, cur, applied, step, thr, err, l2, succ, rew, term, trunc, done,
     paid) = columns  # fmt: skip
    after = state._replace(
        eta=f(eta),
        nu=f(nu),
        omega=f(omega),
        current_ned=f(cur),
        applied_wrench=f(applied),
        step_count=i(step),
        in_threshold_steps=i(thr),
        errors=f(err),
        e_l2=f(l2),
        success=b(succ),
        bonus_paid=b(paid),
    )
    return StepResult(after, f(rew), b(term), b(trunc), b(done))


def task_step_scalar(
    state: VehicleState,
    action: torch.Tensor,
    constants: ScalarConstants,
    task: UUVTaskConfig,
    *,
    substeps: int,
    time_constant: float,
) -> StepResult:
    """:func:`~torchrl_bier.envs.rexrov2.task_step` in float64 Python, vehicle by vehicle.

    Same arguments and result (tensors in the dtype of ``state.eta``), except
    ``constants`` (:func:`scalar_constants`) instead of the parameter tensors.

    Examples:
        >>> from torchrl_bier.envs.rexrov2 import task_step
        >>> p, f64 = RexROV2Params(), torch.float64
        >>> s = VehicleState.zeros(1, num_thrusters=6, dtype=f64)
        >>> s = s._replace(setpoint=torch.full((1, 1), 0.3, dtype=f64))
        >>> wrench = torch.tensor([[500.0, 0, 0, 0, 0, 0]], dtype=f64)
        >>> kw = dict(substeps=2, time_constant=0.05)
        >>> fast = task_step_scalar(s, wrench, scalar_constants(p), UUVTaskConfig(), **kw)
        >>> ref = task_step(s, wrench, p.tensors(dtype=f64), UUVTaskConfig(), **kw)
        >>> torch.allclose(fast.state.nu, ref.state.nu, rtol=0, atol=1e-12), fast.reward.dtype
        (True, torch.float64)
    """
    rows = zip(
        state.eta.tolist(),
        state.nu.tolist(),
        state.omega.tolist(),
        state.current_ned.tolist(),
        state.jump_current_ned.tolist(),
        state.jump_step.tolist(),
        state.setpoint.tolist(),
        state.step_count.tolist(),
        state.in_threshold_steps.tolist(),
        action.tolist(),
        state.bonus_paid.tolist(),
        state.applied_wrench.tolist(),
        strict=True,
    )
    per_vehicle = [
        _vehicle_step(row, constants, task, substeps, time_constant) for row in rows
    ]
    return _stack_result(
        state, [list(column) for column in zip(*per_vehicle, strict=True)]
    )
