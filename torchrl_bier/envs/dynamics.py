"""Fossen's 6-DOF model of the RexROV2 as pure functions (NED world, FRD body, Euler angles).

``eta = [x, y, z, phi, theta, psi]`` (NED position, ZYX Euler angles), ``nu = [u, v, w,
p, q, r]`` (body velocity over ground, FRD), a constant, uniform, irrotational current
``v_c`` (NED) held over a step; batched over leading dimensions, float32 and float64.
The equations and the fused kernel: :guide:`docs/design-notes.md#envs-dynamics`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import torch

from torchrl_bier.envs.geometry import euler_rate_matrix, rotation_matrix, skew
from torchrl_bier.envs.params import RexROV2Params, RexROV2Tensors

__all__ = [
    "jacobian",
    "coriolis_matrix",
    "coriolis_forces",
    "damping_matrix",
    "damping_forces",
    "restoring_forces",
    "kinetic_energy",
    "state_derivative",
    "rk4_step",
]

ParamsLike = RexROV2Params | RexROV2Tensors


def _as_tensors(params: ParamsLike, like: torch.Tensor) -> RexROV2Tensors:
    if isinstance(params, RexROV2Params):
        return params.tensors(dtype=like.dtype, device=like.device)
    if isinstance(params, RexROV2Tensors):
        return params
    raise TypeError(
        f"params must be a RexROV2Params or RexROV2Tensors, got {type(params).__name__}"
    )


def jacobian(eta: torch.Tensor) -> torch.Tensor:
    """``J(eta) = blockdiag(R, T)`` so that ``eta_dot = J(eta) nu``; [..., 6] -> [..., 6, 6].

    Examples:
        >>> jacobian(torch.zeros(6)).equal(torch.eye(6))
        True
    """
    euler = eta[..., 3:6]
    j = torch.zeros(eta.shape + (6,), dtype=eta.dtype, device=eta.device)
    j[..., :3, :3] = rotation_matrix(euler)
    j[..., 3:, 3:] = euler_rate_matrix(euler)
    return j


def coriolis_matrix(mass_matrix: torch.Tensor, nu: torch.Tensor) -> torch.Tensor:
    """Coriolis-centripetal matrix of a symmetric mass matrix (Fossen's ``m2c``) [..., 6, 6].

    ``C(nu) = [[0, -S(a)], [-S(a), -S(b)]]`` with ``[a; b] = M nu``, skew-symmetric.

    Examples:
        >>> m = torch.diag(torch.tensor([2.0, 3.0, 4.0, 1.0, 1.0, 1.0]))
        >>> c = coriolis_matrix(m, torch.tensor([1.0, 2.0, 3.0, 0.1, 0.2, 0.3]))
        >>> torch.allclose(c, -c.transpose(-1, -2))
        True
    """
    h = nu @ mass_matrix.transpose(-1, -2)
    sa, sb = skew(h[..., :3]), skew(h[..., 3:])
    z = torch.zeros_like(sa)
    return torch.cat([torch.cat([z, -sa], -1), torch.cat([-sa, -sb], -1)], -2)


def coriolis_forces(mass_matrix: torch.Tensor, nu: torch.Tensor) -> torch.Tensor:
    """``C(nu) nu`` without forming C: ``[w x a ; v x a + w x b]`` with ``[a; b] = M nu``.

    Examples:
        >>> m = torch.diag(torch.tensor([2.0, 3.0, 4.0, 1.0, 1.0, 1.0]))
        >>> nu = torch.tensor([1.0, 2.0, 3.0, 0.1, 0.2, 0.3])
        >>> torch.allclose(coriolis_forces(m, nu), coriolis_matrix(m, nu) @ nu)
        True
    """
    h = nu @ mass_matrix.transpose(-1, -2)
    v, w = nu[..., :3], nu[..., 3:]
    a, b = h[..., :3], h[..., 3:]
    return torch.cat(
        [
            torch.linalg.cross(w, a, dim=-1),
            torch.linalg.cross(v, a, dim=-1) + torch.linalg.cross(w, b, dim=-1),
        ],
        -1,
    )


def damping_matrix(
    nu_r: torch.Tensor, linear: torch.Tensor, quadratic: torch.Tensor
) -> torch.Tensor:
    """``D(nu_r) = D_L + diag(D_Q |nu_r|)`` (diagonal model of the RexROV2) [..., 6, 6].

    Examples:
        >>> one = torch.ones(6)
        >>> damping_matrix(torch.tensor([1.0, -2, 0, 0, 0, 0]), one, one).diagonal()
        tensor([2., 3., 1., 1., 1., 1.])
    """
    return torch.diag_embed(linear + quadratic * nu_r.abs())


def damping_forces(
    nu_r: torch.Tensor, linear: torch.Tensor, quadratic: torch.Tensor
) -> torch.Tensor:
    """``D(nu_r) nu_r`` [..., 6].

    Examples:
        >>> damping_forces(torch.tensor([1.0, -2, 0, 0, 0, 0]), torch.ones(6), torch.ones(6))
        tensor([ 2., -6.,  0.,  0.,  0.,  0.])
    """
    return nu_r * (linear + quadratic * nu_r.abs())


def restoring_forces(
    eta: torch.Tensor,
    weight: float | torch.Tensor,
    buoyancy: float | torch.Tensor,
    r_g: torch.Tensor,
    r_b: torch.Tensor,
) -> torch.Tensor:
    """Gravity and buoyancy ``g(eta)`` in FRD (Fossen eq. 4.6), submerged vehicle [..., 6].

    ``g = -[f_g + f_b ; r_g x f_g + r_b x f_b]``, ``f_g = R^T [0, 0, W]``, ``f_b = -R^T
    [0, 0, B]``.

    Examples:
        >>> g = restoring_forces(torch.zeros(6), 10.0, 12.0, torch.zeros(3),
        ...     torch.tensor([0.0, 0.0, -0.5]))
        >>> [round(x, 6) + 0.0 for x in g.tolist()]
        [0.0, 0.0, 2.0, 0.0, 0.0, 0.0]
    """
    k = rotation_matrix(eta[..., 3:6])[..., 2, :]  # R^T e3
    arm = weight * r_g - buoyancy * r_b
    return -torch.cat(
        [(weight - buoyancy) * k, torch.linalg.cross(arm.expand_as(k), k, dim=-1)], -1
    )


def kinetic_energy(nu: torch.Tensor, mass_matrix: torch.Tensor) -> torch.Tensor:
    """``1/2 nu^T M nu`` [...].

    Examples:
        >>> kinetic_energy(torch.tensor([1.0, 0, 0, 0, 0, 0]), 2 * torch.eye(6))
        tensor(1.)
    """
    return 0.5 * (nu * (nu @ mass_matrix.transpose(-1, -2))).sum(-1)


def _rotation_coefficients(dtype: torch.dtype, device: torch.device) -> torch.Tensor:
    """Constant [9, 27] ``C`` with ``vec(R) = C m``, ``m`` the monomials of (1, c, s)^3."""
    key = (dtype, device)
    if key not in _ROT_COEF_CACHE:
        c = torch.zeros(3, 3, 3, 9, dtype=torch.float64)
        # index [phi basis, theta basis, psi basis] with basis (1, cos, sin)
        one, cos, sin = 0, 1, 2
        entries = {
            0: [(1, one, cos, cos)],
            1: [(-1, cos, one, sin), (1, sin, sin, cos)],
            2: [(1, sin, one, sin), (1, cos, sin, cos)],
            3: [(1, one, cos, sin)],
            4: [(1, cos, one, cos), (1, sin, sin, sin)],
            5: [(-1, sin, one, cos), (1, cos, sin, sin)],
            6: [(-1, one, sin, one)],
            7: [(1, sin, cos, one)],
            8: [(1, cos, cos, one)],
        }
        for j, terms in entries.items():
            for sign, a, b, g in terms:
                c[a, b, g, j] = sign
        _ROT_COEF_CACHE[key] = (
            c.reshape(27, 9).T.contiguous().to(device=device, dtype=dtype)
        )
    return _ROT_COEF_CACHE[key]


_ROT_COEF_CACHE: dict = {}


def _mm(m: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
    """``m @ x`` for a small ``m`` [j, k] and columns x [k, B] (fusable when compiled)."""
    if torch.compiler.is_compiling():
        # unrolled: pure element-wise code that fuses into one loop
        out = m[:, :1] * x[0]
        for j in range(1, x.shape[0]):
            out = out + m[:, j : j + 1] * x[j]
        return out
    return m @ x


def _rot_apply(r: torch.Tensor, v: torch.Tensor, transpose: bool) -> torch.Tensor:
    """Per-column rotation ``R v`` (or ``R^T v``) with r [3, 3, B] and v [3, B]."""
    if torch.compiler.is_compiling():
        if transpose:
            return r[0] * v[0] + r[1] * v[1] + r[2] * v[2]
        return r[:, 0] * v[0] + r[:, 1] * v[1] + r[:, 2] * v[2]
    if transpose:
        return (r * v.unsqueeze(1)).sum(0)
    return (r * v.unsqueeze(0)).sum(1)


def _cross(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Cross products along dim -2 of component-major [..., 3, B] tensors."""
    if a.shape[-1] <= 64 and not torch.compiler.is_compiling():
        return torch.linalg.cross(a, b, dim=-2)
    a0, a1, a2 = a.unbind(-2)
    b0, b1, b2 = b.unbind(-2)
    return torch.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], -2)


class _Consts(NamedTuple):
    """Per-call constants of :func:`_xdot`, shaped for component-major columns of width B."""

    mass_matrix: torch.Tensor  # [6, 6]
    mass_matrix_inv: torch.Tensor  # [6, 6]
    linear_damping: torch.Tensor  # [6, 1]
    quadratic_damping: torch.Tensor  # [6, 1]
    weight_minus_buoyancy: torch.Tensor  # []
    restoring_moment_arm: torch.Tensor  # [3, B]
    ones: torch.Tensor  # [3, B]
    coef_t: torch.Tensor  # [9, 27]


def _consts(
    p: RexROV2Tensors, width: int, dtype: torch.dtype, device: torch.device
) -> _Consts:
    return _Consts(
        p.mass_matrix,
        p.mass_matrix_inv,
        p.linear_damping.unsqueeze(-1),
        p.quadratic_damping.unsqueeze(-1),
        p.weight_minus_buoyancy,
        p.restoring_moment_arm.unsqueeze(-1).expand(3, width),
        torch.ones(3, width, dtype=dtype, device=device),
        _rotation_coefficients(dtype, device),
    )


def _rotation_columns(s: torch.Tensor, c: torch.Tensor, k: _Consts) -> torch.Tensor:
    """``R`` [3, 3, B] from the sines and cosines [3, B] of the Euler angles."""
    # each [(1, cos, sin), B]; their products are the 27 monomials [3, 3, 3, B]
    b_phi, b_theta, b_psi = torch.stack([k.ones, c, s], 1).unbind(0)
    mono = b_phi.view(3, 1, 1, -1) * b_theta.view(1, 3, 1, -1) * b_psi.view(1, 1, 3, -1)
    return _mm(k.coef_t, mono.view(27, -1)).view(3, 3, -1)


def _xdot(
    x: torch.Tensor, wrench: torch.Tensor, current_ned: torch.Tensor, k: _Consts
) -> torch.Tensor:
    """Fused right-hand side, component-major: ``x = [eta; nu]`` [12, B], wrench [6, B],
    current [3, B] (:guide:`docs/design-notes.md#envs-dynamics`)."""
    euler = x[3:6]
    # s, c [3, B]; r[i, j] = R_ij [3, 3, B], R = Rz Ry Rx
    s, c = euler.sin(), euler.cos()
    r = _rotation_columns(s, c, k)
    v, w = x[6:9], x[9:12]
    # R^T v_c
    vc_b = _rot_apply(r, current_ned, transpose=True)
    v_r = v - vc_b
    nu_r = torch.cat([v_r, w], 0)
    h = _mm(k.mass_matrix, nu_r)
    a = h[:3]
    up = r[2]  # R^T e3
    cr0, cr1, cr2, cr3, cr4 = _cross(
        torch.stack([w, v_r, w, k.restoring_moment_arm, vc_b]),
        torch.stack([a, a, h[3:], up, w]),
    ).unbind(0)
    # C(nu_r) nu_r + g(eta) + D(nu_r) nu_r
    forces = torch.cat(
        [cr0 - k.weight_minus_buoyancy * up, cr1 + cr2 - cr3], 0
    ) + nu_r * (k.linear_damping + k.quadratic_damping * nu_r.abs())
    nu_dot = _mm(k.mass_matrix_inv, wrench - forces)
    # d/dt (R^T v_c) = v_c^b x w
    nu_dot[:3] += cr4
    # R v
    pos_dot = _rot_apply(r, v, transpose=False)
    sphi, sth, _ = s.unbind(0)
    cphi, cth, _ = c.unbind(0)
    pp, q, rr = w.unbind(0)
    t1 = (q * sphi + rr * cphi) / cth
    euler_dot = torch.stack([pp + t1 * sth, q * cphi - rr * sphi, t1], 0)
    return torch.cat([pos_dot, euler_dot, nu_dot], 0)


def _columns(t: torch.Tensor, k: int) -> torch.Tensor:
    """[..., k] -> component-major [k, B] (contiguous)."""
    return t.reshape(-1, k).transpose(0, 1).contiguous()


def state_derivative(
    eta: torch.Tensor,
    nu: torch.Tensor,
    wrench: torch.Tensor,
    current_ned: torch.Tensor,
    params: ParamsLike,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Right-hand side of Fossen's model with a constant irrotational current.

    Args:
        eta: [..., 6] NED position and Euler angles.
        nu: [..., 6] body velocity (FRD).
        wrench: [..., 6] body wrench tau (FRD, N and N m) delivered by the thrusters.
        current_ned: [..., 3] current velocity in NED (m/s), constant in time and space.
        params: :class:`RexROV2Params` or :class:`RexROV2Tensors` of the same dtype.

    Returns:
        ``(eta_dot, nu_dot)``, both [..., 6].

    Examples:
        >>> p = RexROV2Params()
        >>> z = torch.zeros(1, 6)
        >>> eta_dot, nu_dot = state_derivative(z, z, z, torch.zeros(1, 3), p)
        >>> nu_dot[0, 2].item() < 0  # positively buoyant: it rises (NED z decreases)
        True
    """
    p = _as_tensors(params, eta)
    shape = torch.broadcast_shapes(
        eta.shape[:-1], nu.shape[:-1], wrench.shape[:-1], current_ned.shape[:-1]
    )
    x = torch.cat(
        [_columns(eta.expand(*shape, 6), 6), _columns(nu.expand(*shape, 6), 6)], 0
    )
    xd = _xdot(
        x,
        _columns(wrench.expand(*shape, 6), 6),
        _columns(current_ned.expand(*shape, 3), 3),
        _consts(p, x.shape[-1], eta.dtype, eta.device),
    )
    xd = xd.transpose(0, 1).reshape(*shape, 12)
    return xd[..., :6].contiguous(), xd[..., 6:].contiguous()


WrenchLike = torch.Tensor | Callable[[float], torch.Tensor]


def _check_step(dt: float, substeps: int) -> None:
    if not dt > 0:
        raise ValueError(f"dt must be > 0, got {dt}")
    if int(substeps) != substeps or substeps < 1:
        raise ValueError(f"substeps must be an integer >= 1, got {substeps}")


def _wrench_columns(
    wrench: WrenchLike, shape: torch.Size
) -> Callable[[float], torch.Tensor]:
    """``t -> wrench(t)`` as component-major columns [6, B] (computed once if held)."""
    if callable(wrench):

        def f(t: float) -> torch.Tensor:
            return _columns(wrench(t).expand(*shape, 6), 6)

        return f
    held = _columns(wrench.expand(*shape, 6), 6)

    def f(t: float) -> torch.Tensor:
        return held

    return f


def _rk4_columns(
    x: torch.Tensor,
    f: Callable[[float], torch.Tensor],
    cur: torch.Tensor,
    coef: _Consts,
    h: float,
    substeps: int,
) -> torch.Tensor:
    """``substeps`` classical RK4 steps of size ``h`` on the columns ``x`` [12, B]."""
    for i in range(int(substeps)):
        t0 = i * h
        w0, wm, w1 = f(t0), f(t0 + 0.5 * h), f(t0 + h)
        k1 = _xdot(x, w0, cur, coef)
        k2 = _xdot(x + (0.5 * h) * k1, wm, cur, coef)
        k3 = _xdot(x + (0.5 * h) * k2, wm, cur, coef)
        k4 = _xdot(x + h * k3, w1, cur, coef)
        x = x + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
    return x


def rk4_step(
    eta: torch.Tensor,
    nu: torch.Tensor,
    wrench: WrenchLike,
    current_ned: torch.Tensor,
    params: ParamsLike,
    dt: float,
    substeps: int = 1,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Advance ``(eta, nu)`` by ``dt`` with ``substeps`` classical RK4 steps.

    Args:
        eta, nu: state [..., 6].
        wrench: the body wrench [..., 6] held over ``dt``, or a callable ``wrench(t)``
            giving it at time ``t`` in ``[0, dt]`` (e.g. a rotor-lag transient).
        current_ned: [..., 3] current (NED), held over ``dt``.
        params: :class:`RexROV2Params` or :class:`RexROV2Tensors`.
        dt: step (s), > 0.
        substeps: number of RK4 steps in ``dt``, >= 1.

    Returns:
        ``(eta, nu)`` after ``dt`` (angles not wrapped).

    Raises:
        ValueError: ``dt <= 0`` or ``substeps`` not an integer >= 1.

    Examples:
        >>> wrench = torch.tensor([1000.0, 0, 0, 0, 0, 0])
        >>> eta, nu = rk4_step(torch.zeros(6), torch.zeros(6), wrench, torch.zeros(3),
        ...     RexROV2Params(), 0.05)
        >>> nu[0].item() > 0
        True
    """
    _check_step(dt, substeps)
    p = _as_tensors(params, eta)
    shape = torch.broadcast_shapes(
        eta.shape[:-1], nu.shape[:-1], current_ned.shape[:-1]
    )
    x = torch.cat(
        [_columns(eta.expand(*shape, 6), 6), _columns(nu.expand(*shape, 6), 6)], 0
    )
    cur = _columns(current_ned.expand(*shape, 3), 3)
    coef = _consts(p, x.shape[-1], eta.dtype, eta.device)
    f = _wrench_columns(wrench, shape)
    x = _rk4_columns(x, f, cur, coef, dt / substeps, substeps).transpose(0, 1)
    eta, nu = (
        x[:, :6].reshape(*shape, 6).contiguous(),
        x[:, 6:].reshape(*shape, 6).contiguous(),
    )
    return eta, nu
