"""Small geometry helpers of the vehicle model, as pure functions of tensors.

Rotations between the body (FRD) and NED frames, the Euler-rate matrix, the
skew-symmetric cross-product matrix, angle wrapping and a compile-friendly
row-vector-times-matrix. They depend on nothing else of the package, so
:mod:`~torchrl_bier.envs.params`, :mod:`~torchrl_bier.envs.thrusters` and
:mod:`~torchrl_bier.envs.dynamics` can all use them without importing each other.
"""

from __future__ import annotations

import math

import torch

__all__ = ["skew", "wrap_angle", "rotation_matrix", "euler_rate_matrix", "vecmat"]


def skew(a: torch.Tensor) -> torch.Tensor:
    """Skew-symmetric cross-product matrix: ``S(a) b = a x b``; [..., 3] -> [..., 3, 3].

    Examples:
        >>> skew(torch.tensor([1.0, 2.0, 3.0])) @ torch.tensor([4.0, 5.0, 6.0])
        tensor([-3.,  6., -3.])
    """
    a1, a2, a3 = a.unbind(-1)
    z = torch.zeros_like(a1)
    return torch.stack(
        [
            torch.stack([z, -a3, a2], -1),
            torch.stack([a3, z, -a1], -1),
            torch.stack([-a2, a1, z], -1),
        ],
        -2,
    )


def wrap_angle(angle: torch.Tensor) -> torch.Tensor:
    """Wrap angles to (-pi, pi].

    Examples:
        >>> wrap_angle(torch.tensor([3 * math.pi / 2, -math.pi, math.pi]))
        tensor([-1.5708,  3.1416,  3.1416])
    """
    return math.pi - torch.remainder(math.pi - angle, 2 * math.pi)


def rotation_matrix(euler: torch.Tensor) -> torch.Tensor:
    """Body (FRD) to NED rotation ``R = Rz(psi) Ry(theta) Rx(phi)``; euler [..., 3] -> [..., 3, 3].

    Examples:
        >>> r = rotation_matrix(torch.tensor([0.0, 0.0, math.pi / 2]))
        >>> torch.allclose(r @ torch.tensor([1.0, 0, 0]), torch.tensor([0.0, 1, 0]), atol=1e-6)
        True
    """
    s, c = euler.sin(), euler.cos()
    sphi, sth, spsi = s.unbind(-1)
    cphi, cth, cpsi = c.unbind(-1)
    return torch.stack(
        [
            torch.stack(
                [
                    cpsi * cth,
                    -spsi * cphi + cpsi * sth * sphi,
                    spsi * sphi + cpsi * cphi * sth,
                ],
                -1,
            ),
            torch.stack(
                [
                    spsi * cth,
                    cpsi * cphi + sphi * sth * spsi,
                    -cpsi * sphi + sth * spsi * cphi,
                ],
                -1,
            ),
            torch.stack([-sth, cth * sphi, cth * cphi], -1),
        ],
        -2,
    )


def euler_rate_matrix(euler: torch.Tensor) -> torch.Tensor:
    """``T(phi, theta)`` with ``[phi, theta, psi]_dot = T [p, q, r]``; [..., 3] -> [..., 3, 3].

    Singular at theta = +-pi/2 (gimbal lock).

    Examples:
        >>> torch.equal(euler_rate_matrix(torch.zeros(3)), torch.eye(3))
        True
    """
    phi, theta, _ = euler.unbind(-1)
    sphi, cphi, cth, tth = phi.sin(), phi.cos(), theta.cos(), theta.tan()
    one, zero = torch.ones_like(phi), torch.zeros_like(phi)
    return torch.stack(
        [
            torch.stack([one, sphi * tth, cphi * tth], -1),
            torch.stack([zero, cphi, -sphi], -1),
            torch.stack([zero, sphi / cth, cphi / cth], -1),
        ],
        -2,
    )


def vecmat(x: torch.Tensor, m: torch.Tensor) -> torch.Tensor:
    """``x @ m`` for a batch of row vectors x [..., k] and a small matrix m [k, j].

    Eager: one matmul; compiled: a broadcast product and sum that fuses with its
    neighbours.

    Examples:
        >>> vecmat(torch.ones(2, 3), torch.eye(3)).tolist()
        [[1.0, 1.0, 1.0], [1.0, 1.0, 1.0]]
    """
    if torch.compiler.is_compiling():
        return (x.unsqueeze(-1) * m).sum(-2)
    return x @ m
