"""Ocean current models as pure functions (UUV Simulator's ``UnderwaterCurrentPlugin``).

A uniform, irrotational current of speed ``v_c`` (m/s), horizontal angle ``h_c`` and
vertical angle ``j_c`` (rad), as the ``SetCurrentVelocity`` service gives it, and the
plugin's optional Gauss-Markov variation (:guide:`docs/design-notes.md#envs-current`).
"""

from __future__ import annotations

import torch

__all__ = ["current_velocity_ned", "gauss_markov_step"]


def current_velocity_ned(
    speed: torch.Tensor, horizontal_angle: torch.Tensor, vertical_angle: torch.Tensor
) -> torch.Tensor:
    """Current velocity in NED from the service's (speed, horizontal angle, vertical angle).

    Args:
        speed, horizontal_angle, vertical_angle: broadcastable [...] (m/s, rad, rad).

    Returns:
        [..., 3] current velocity in NED (m/s).

    Examples:
        >>> import math
        >>> t = torch.tensor
        >>> [x + 0.0 for x in current_velocity_ned(t(1.0), t(0.0), t(0.0)).tolist()]
        [0.0, 1.0, 0.0]
        >>> up = current_velocity_ned(t(2.0), t(0.0), t(math.pi / 2))
        >>> [round(x, 6) + 0.0 for x in up.tolist()]
        [0.0, 0.0, -2.0]
    """
    cj = vertical_angle.cos()
    return torch.stack(
        torch.broadcast_tensors(
            speed * horizontal_angle.sin() * cj,
            speed * horizontal_angle.cos() * cj,
            -speed * vertical_angle.sin(),
        ),
        -1,
    )


def gauss_markov_step(
    value: torch.Tensor,
    uniform: torch.Tensor,
    *,
    mu: float | torch.Tensor,
    noise: float | torch.Tensor,
    dt: float,
    lower: float | torch.Tensor,
    upper: float | torch.Tensor,
) -> torch.Tensor:
    """One step of the plugin's Gauss-Markov process: ``clip((1 - dt mu) x + noise (U - 0.5))``.

    Args:
        value: current value x [...].
        uniform: U[0, 1) samples, same shape (drawn by the caller from its generator).
        mu: decay rate (1/s).
        noise: amplitude.
        dt: step (s).
        lower, upper: clip bounds.

    Examples:
        >>> gauss_markov_step(torch.tensor([1.0]), torch.tensor([0.5]), mu=0.0, noise=1.0,
        ...     dt=0.05, lower=0.0, upper=2.0)
        tensor([1.])
    """
    x = (1.0 - dt * mu) * value + noise * (uniform - 0.5)
    return torch.minimum(
        torch.maximum(x, torch.as_tensor(lower, dtype=x.dtype, device=x.device)),
        torch.as_tensor(upper, dtype=x.dtype, device=x.device),
    )
