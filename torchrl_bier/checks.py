"""Argument checks shared by every constructor of the package.

The wrong type raises :class:`TypeError`, a value out of range :class:`ValueError`; both
messages name the argument and what is allowed. ``bool`` is no int nor number here.

Examples:
    >>> check_int("batch_size", 256, minimum=1)
    256
    >>> check_int("batch_size", 2.0, minimum=1)
    Traceback (most recent call last):
    ...
    TypeError: batch_size must be an int, got float (2.0).
    >>> check_number("tau", 0.0, low=0.0, high=1.0, low_open=True)
    Traceback (most recent call last):
    ...
    ValueError: tau must be in (0.0, 1.0], got 0.0.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import torch

__all__ = ["check_int", "check_number", "check_choice", "check_bool", "check_finite"]


def check_int(
    name: str, value: Any, *, minimum: int | None = None, maximum: int | None = None
) -> int:
    """``value`` as an int in ``[minimum, maximum]`` (either bound optional)."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise TypeError(
            f"{name} must be an int, got {type(value).__name__} ({value!r})."
        )
    if minimum is not None and value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}.")
    if maximum is not None and value > maximum:
        raise ValueError(f"{name} must be an integer <= {maximum}, got {value!r}.")
    return int(value)


def check_number(
    name: str,
    value: Any,
    *,
    low: float = -math.inf,
    high: float = math.inf,
    low_open: bool = False,
    high_open: bool = False,
) -> float:
    """``value`` as a finite float in the interval from ``low`` to ``high`` (ends open
    or closed)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise TypeError(
            f"{name} must be a number, got {type(value).__name__} ({value!r})."
        )
    value = float(value)
    bad_low = value <= low if low_open else value < low
    bad_high = value >= high if high_open else value > high
    if math.isnan(value) or bad_low or bad_high or math.isinf(value):
        lo, hi = (
            ("(" if low_open or math.isinf(low) else "["),
            (")" if high_open or math.isinf(high) else "]"),
        )
        raise ValueError(f"{name} must be in {lo}{low}, {high}{hi}, got {value!r}.")
    return value


def check_choice(name: str, value: Any, allowed: Iterable[Any]) -> Any:
    """``value`` if it is one of ``allowed``; ``ValueError`` naming the choices otherwise."""
    allowed = tuple(allowed)
    if value not in allowed:
        raise ValueError(f"{name} must be one of {allowed}, got {value!r}.")
    return value


def check_bool(name: str, value: Any) -> bool:
    """``value`` if it is a bool; ``TypeError`` otherwise."""
    if not isinstance(value, bool):
        raise TypeError(
            f"{name} must be a bool, got {type(value).__name__} ({value!r})."
        )
    return value


def check_finite(value: torch.Tensor, *, name: str, allowed: str) -> None:
    """Raises ``ValueError`` if ``value`` holds NaN or inf, naming where; else ``None``.

    One sum and one host read per call (:guide:`docs/benchmarks/env.md`).

    Args:
        value: the tensor to check, ``[k]`` or a batch ``[..., k]``.
        name: the argument's name, for the message.
        allowed: the allowed values, for the message.

    Raises:
        ValueError: ``value`` holds NaN or inf; the message lists the env rows (flattened
            batch indices, ``ndim >= 2``) or the entries (``[k]``) that do.

    Examples:
        >>> check_finite(torch.ones(2, 3), name="action", allowed="any finite value")
        >>> check_finite(torch.tensor([[1.0, 2.0], [float("nan"), 0.0]]), name="action",
        ...              allowed="finite values")
        Traceback (most recent call last):
        ...
        ValueError: action must be finite: env rows [1] (1 of 2) hold NaN or inf;
        allowed: finite values.
    """
    # one pass: a NaN or inf entry makes the sum non-finite
    if math.isfinite(value.sum().item()):
        return
    if bool(torch.isfinite(value).all()):  # finite entries whose sum overflowed
        return
    if value.ndim >= 2:
        bad = ~torch.isfinite(value.detach().reshape(-1, value.shape[-1])).all(-1)
        where = "env rows"
    else:
        bad = ~torch.isfinite(value.detach().reshape(-1))
        where = "entries"
    idx = bad.nonzero().flatten().tolist()
    shown = str(idx[:10])[:-1] + (", ...]" if len(idx) > 10 else "]")
    raise ValueError(
        f"{name} must be finite: {where} {shown} ({len(idx)} of {bad.numel()}) hold NaN or inf; "
        f"allowed: {allowed}."
    )
