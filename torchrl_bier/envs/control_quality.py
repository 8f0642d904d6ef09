"""Control effort and smoothness of a wrench trace, as pure functions (no env, no TorchRL).

Every function takes the delivered body wrench ``W`` ``[..., T, 6]`` (FRD; N for ``[X, Y,
Z]``, N m for ``[K, M, N]``; time along ``-2``, step ``t = 1..T``) and returns one value per
DoF ``[..., 6]`` (or per trace ``[...]``):

- :func:`wrench_effort`: mean ``|W|`` over the steps;
- :func:`thruster_power`: a thruster-power proxy, the mean over the steps of
  ``sum_j (|f_j| / f_max)^1.5`` for the thrusts ``f = TAM^+ W`` (momentum theory: the
  ideal power of a propeller is ``|f|^1.5 / sqrt(2 rho A)``);
- :func:`wrench_rate`: the steady-state mean ``|W_t - W_{t-1}|`` per step;
- :func:`frequency_score`: the steady-state amplitude-weighted mean frequency of ``W``'s
  fluctuation, over the Nyquist frequency (in [0, 1], per DoF, scale-free).

The steady state is the window of steps ``start..stop`` (from 1, both included; default
:data:`STEADY_STATE_WINDOW`, the 300 step-to-step changes from step 200 to step 500); the
definitions and their reasons: :guide:`docs/design-notes.md#metrics-control-quality`.
"""

from __future__ import annotations

import torch

from torchrl_bier.checks import check_int

__all__ = [
    "FORCE_DOFS",
    "MOMENT_DOFS",
    "STEADY_STATE_WINDOW",
    "frequency_score",
    "steady_state",
    "thruster_power",
    "wrench_effort",
    "wrench_rate",
]

#: Steps ``(start, stop)`` (from 1, both included) of the steady-state window.
STEADY_STATE_WINDOW = (200, 500)
#: Indices of the force DoFs ``[X, Y, Z]`` (N) and of the moment DoFs ``[K, M, N]`` (N m).
FORCE_DOFS = (0, 1, 2)
MOMENT_DOFS = (3, 4, 5)


def _check_wrench(wrench: torch.Tensor, *, min_steps: int = 1) -> None:
    if wrench.ndim < 2 or wrench.shape[-1] != 6 or wrench.shape[-2] < min_steps:
        raise ValueError(
            f"wrench must have shape [..., T, 6] with T >= {min_steps}, got "
            f"{tuple(wrench.shape)}"
        )


def steady_state(
    wrench: torch.Tensor, window: tuple[int, int] = STEADY_STATE_WINDOW
) -> torch.Tensor:
    """The steps ``start..stop`` (from 1, both included) of ``wrench`` ``[..., T, 6]``.

    Raises:
        ValueError: ``window`` not ``1 <= start < stop <= T``.

    Examples:
        >>> w = torch.arange(10.0)[:, None].expand(10, 6)
        >>> steady_state(w, (3, 5))[:, 0].tolist()  # steps 3, 4, 5
        [2.0, 3.0, 4.0]
    """
    _check_wrench(wrench, min_steps=2)
    start, stop = window
    check_int("window start", start, minimum=1)
    check_int("window stop", stop, minimum=start + 1, maximum=wrench.shape[-2])
    return wrench[..., start - 1 : stop, :]


def wrench_effort(wrench: torch.Tensor) -> torch.Tensor:
    """Mean ``|W|`` over the steps, per DoF ``[..., 6]`` (N, N m).

    Examples:
        >>> w = torch.tensor([[100.0, 0, 0, 0, 0, -3.0], [-300.0, 0, 0, 0, 0, 1.0]])
        >>> wrench_effort(w).tolist()
        [200.0, 0.0, 0.0, 0.0, 0.0, 2.0]
    """
    _check_wrench(wrench)
    return wrench.abs().mean(-2)


def thruster_power(
    wrench: torch.Tensor, tam_pinv: torch.Tensor, max_thrust: float
) -> torch.Tensor:
    """Thruster-power proxy ``mean_t sum_j (|f_j(t)| / f_max)^1.5``, ``f = TAM^+ W`` ``[...]``.

    In units of one thruster at full thrust (1.0: the power of one thruster at
    ``f_max``). With the RexROV2's square allocation matrix ``f`` is exactly the mean
    thrust of each thruster over the step.

    Args:
        wrench: ``[..., T, 6]``.
        tam_pinv: ``pinv(TAM)`` ``[n_thrusters, 6]``.
        max_thrust: ``f_max`` (N), > 0.

    Examples:
        >>> w = torch.tensor([[[400.0, 0, 0, 0, 0, 0]]])
        >>> float(thruster_power(w, torch.eye(6), 400.0))  # one thruster at f_max
        1.0
    """
    _check_wrench(wrench)
    if not max_thrust > 0:
        raise ValueError(f"max_thrust must be > 0, got {max_thrust}")
    thrust = wrench @ tam_pinv.to(wrench).transpose(-1, -2)
    return (thrust.abs() / max_thrust).pow(1.5).sum(-1).mean(-1)


def wrench_rate(
    wrench: torch.Tensor, window: tuple[int, int] = STEADY_STATE_WINDOW
) -> torch.Tensor:
    """Steady-state mean ``|W_t - W_{t-1}|`` per step, per DoF ``[..., 6]`` (N, N m).

    The changes between consecutive steps of the window (``stop - start`` of them).

    Examples:
        >>> w = torch.zeros(6, 6)
        >>> w[:, 0] = torch.tensor([0.0, 0, 10, 0, 10, 0])  # steps 1..6
        >>> wrench_rate(w, (3, 6))[0].item()  # |0-10|, |10-0|, |0-10| over steps 3..6
        10.0
    """
    return steady_state(wrench, window).diff(dim=-2).abs().mean(-2)


def frequency_score(
    wrench: torch.Tensor, window: tuple[int, int] = STEADY_STATE_WINDOW
) -> torch.Tensor:
    """Steady-state amplitude-weighted mean frequency over Nyquist, per DoF ``[..., 6]``.

    Over the window's ``n`` samples, with ``M_k = |rfft(h (W - mean W))_k|`` (``h`` a Hann
    window against leakage) at the frequencies ``f_k = k / n`` (cycles per step, ``k = 1
    .. n // 2``): ``sum_k f_k M_k / (0.5 sum_k M_k)``. It is CAPS's smoothness measure ``Sm``
    (Mysore et al. 2021) divided by the spectrum's mass and by Nyquist (0.5 cycles per
    step): about 1 for a wrench alternating at every step, about ``2 f`` for a sinusoid of ``f``
    cycles per step, 0 for a constant wrench (no fluctuation). It does not change when
    ``W`` is scaled, so forces and moments are comparable.

    Examples:
        >>> t = torch.arange(500.0)[:, None].expand(500, 6)
        >>> slow, fast = torch.sin(0.02 * torch.pi * t), torch.sin(0.5 * torch.pi * t)
        >>> round(float(frequency_score(slow)[0]), 2), round(float(frequency_score(fast)[0]), 2)
        (0.02, 0.5)
        >>> float(frequency_score(torch.ones(500, 6))[0])
        0.0
    """
    x = steady_state(wrench, window).double()
    n = x.shape[-2]
    hann = torch.hann_window(n, periodic=False, dtype=torch.float64, device=x.device)
    fluctuation = (x - x.mean(-2, keepdim=True)) * hann[:, None]
    amplitude = torch.fft.rfft(fluctuation, dim=-2).abs()[..., 1:, :]
    freq = torch.arange(1, amplitude.shape[-2] + 1, dtype=torch.float64) / n
    freq = freq.to(amplitude.device)[:, None]
    mass = amplitude.sum(-2)
    # a constant wrench: no fluctuation, round-off only; its score is 0
    scale = x.abs().amax(-2).clamp_min(1e-300)
    flat = mass <= 1e-9 * n * scale
    score = (freq * amplitude).sum(-2) / (0.5 * torch.where(flat, 1.0, mass))
    return torch.where(flat, 0.0, score).to(wrench.dtype)
