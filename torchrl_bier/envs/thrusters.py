"""Thrusters as pure functions: allocation matrix from poses, pinv allocation,
saturation, rotor lag (the UUV Simulator's chain: :guide:`docs/design-notes.md#envs-thrusters`).

All functions are batched over leading dimensions and dtype-agnostic.
"""

from __future__ import annotations

import math

import torch

from torchrl_bier.envs.geometry import rotation_matrix, vecmat

__all__ = [
    "thruster_allocation_matrix",
    "allocate",
    "thrust_to_rotor_speed",
    "rotor_speed_to_thrust",
    "rotor_lag",
    "delivered_wrench",
    "mean_thrust",
]


def thruster_allocation_matrix(
    positions: torch.Tensor, rpy: torch.Tensor
) -> torch.Tensor:
    """Thruster allocation matrix from thruster poses: column j is ``[d_j ; r_j x d_j]``,
    ``d_j = R(rpy_j) e_x`` (thrust along the thruster's local +x), in the poses' frame.

    Args:
        positions: thruster positions [n, 3] (m).
        rpy: thruster orientations [n, 3] (roll, pitch, yaw in radians; R = Rz Ry Rx).

    Returns:
        TAM [6, n]: rows Fx, Fy, Fz, Mx, My, Mz per unit thrust.

    Examples:
        >>> import math
        >>> tam = thruster_allocation_matrix(
        ...     torch.tensor([[1.0, 0, 0]]), torch.tensor([[0, 0, math.pi / 2]]))
        >>> torch.allclose(tam[:, 0], torch.tensor([0.0, 1.0, 0.0, 0.0, 0.0, 1.0]), atol=1e-6)
        True
    """
    if positions.shape[-1] != 3 or rpy.shape != positions.shape:
        raise ValueError(
            "positions and rpy must both have shape [n, 3]; got "
            f"{tuple(positions.shape)} and {tuple(rpy.shape)}"
        )
    d = rotation_matrix(rpy)[..., :, 0]  # [n, 3]
    moment = torch.linalg.cross(positions, d, dim=-1)
    return torch.cat([d, moment], dim=-1).transpose(-1, -2)


def allocate(
    wrench: torch.Tensor, tam_pinv: torch.Tensor, max_thrust: float | torch.Tensor
) -> torch.Tensor:
    """Per-thruster thrust for a commanded wrench: ``clip(pinv(TAM) tau, -f_max, f_max)``.

    Args:
        wrench: commanded body wrench [..., 6].
        tam_pinv: ``pinv(TAM)`` [n, 6].
        max_thrust: per-thruster limit (N).

    Returns:
        thrust command [..., n].

    Examples:
        >>> allocate(torch.tensor([1e6, 0, 0, 0, 0, 0.0]), torch.eye(6), 1540.0)[0].item()
        1540.0
    """
    f = vecmat(wrench, tam_pinv.transpose(-1, -2))
    if isinstance(max_thrust, torch.Tensor):
        return torch.maximum(torch.minimum(f, max_thrust), -max_thrust)
    return f.clamp(-max_thrust, max_thrust)


def thrust_to_rotor_speed(
    thrust: torch.Tensor, rotor_constant: float | torch.Tensor
) -> torch.Tensor:
    """Inverse of the thrust curve: ``omega = sign(f) sqrt(|f| / k)``.

    Examples:
        >>> thrust_to_rotor_speed(torch.tensor([-4.0, 9.0]), 1.0)
        tensor([-2.,  3.])
    """
    return thrust.sign() * (thrust.abs() / rotor_constant).sqrt()


def rotor_speed_to_thrust(
    omega: torch.Tensor, rotor_constant: float | torch.Tensor
) -> torch.Tensor:
    """Thrust curve of the UUV Simulator's ``ConversionFunctionBasic``: ``f = k |omega| omega``.

    Examples:
        >>> rotor_speed_to_thrust(torch.tensor([-2.0, 3.0]), 1.0)
        tensor([-4.,  9.])
    """
    return rotor_constant * omega.abs() * omega


def rotor_lag(
    omega: torch.Tensor,
    omega_cmd: torch.Tensor,
    dt: float | torch.Tensor,
    time_constant: float | torch.Tensor,
) -> torch.Tensor:
    """Exact solution of the first-order lag ``T d(omega)/dt = omega_cmd - omega`` over ``dt``:
    ``omega_cmd + (omega - omega_cmd) exp(-dt / T)`` (command held).

    Examples:
        >>> rotor_lag(torch.tensor([0.0]), torch.tensor([1.0]), 0.05, 0.05)
        tensor([0.6321])
    """
    decay = torch.exp(
        torch.as_tensor(-dt / time_constant, dtype=omega.dtype, device=omega.device)
    )
    return omega_cmd + (omega - omega_cmd) * decay


def delivered_wrench(
    omega: torch.Tensor, tam: torch.Tensor, rotor_constant: float | torch.Tensor
) -> torch.Tensor:
    """Body wrench delivered by rotor speeds ``omega`` [..., n]: ``TAM (k |omega| omega)`` [..., 6].

    Examples:
        >>> delivered_wrench(torch.tensor([1.0]), torch.ones(6, 1), 2.0)
        tensor([2., 2., 2., 2., 2., 2.])
    """
    return vecmat(rotor_speed_to_thrust(omega, rotor_constant), tam.transpose(-1, -2))


def mean_thrust(
    omega: torch.Tensor,
    omega_cmd: torch.Tensor,
    dt: float | torch.Tensor,
    time_constant: float | torch.Tensor,
    rotor_constant: float | torch.Tensor,
) -> torch.Tensor:
    """Exact time average over ``[0, dt]`` of ``k |omega(t)| omega(t)`` along the rotor lag
    (the derivation: :guide:`docs/design-notes.md#envs-thrusters`).

    Args:
        omega, omega_cmd: rotor speeds at the start of the step and their command held
            over it [..., n].
        dt: step (s).
        time_constant: lag T (s).
        rotor_constant: k.

    Returns:
        mean thrust per thruster over the step [..., n].

    Examples:
        >>> mean_thrust(torch.tensor([2.0]), torch.tensor([2.0]), 0.05, 0.05, 1.0)  # k w^2
        tensor([4.])
    """
    if isinstance(time_constant, torch.Tensor) or isinstance(dt, torch.Tensor):
        a = torch.exp(
            -torch.as_tensor(dt, dtype=omega.dtype, device=omega.device) / time_constant
        )
    else:
        a = math.exp(-dt / time_constant)
    tau = time_constant
    c, d = omega_cmd, omega - omega_cmd
    w1 = c + d * a
    crosses = (omega * w1) < 0
    cd2, d2h, c2 = 2.0 * c * d, 0.5 * d * d, c * c
    # Phi(x) = -T [c^2 ln x + 2 c D x + D^2 x^2 / 2]: the integral is Phi(x1) - Phi(x0)
    phi_1 = -tau * (cd2 + d2h)
    phi_a = c2 * dt - (tau * a) * (cd2 + d2h * a)
    # only used where the sign changes (then d != 0)
    xs = (-c / d).clamp(min=a, max=1.0)
    phi_s = -tau * (c2 * torch.log(xs) + xs * (cd2 + d2h * xs))
    total = torch.where(
        crosses,
        omega.sign() * (2.0 * phi_s - phi_1 - phi_a),
        (omega + w1).sign() * (phi_a - phi_1),
    )
    return rotor_constant * total / dt
