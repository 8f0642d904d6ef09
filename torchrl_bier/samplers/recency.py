"""Recency rules of BIER's sequential memory, as pure functions.

Every rule draws *ages*: age 0 is the newest row of the memory, age ``n - 1``
the oldest. Each draw costs O(number of samples), never O(n).

* :func:`ere_window` / :func:`sample_ages_window`: Emphasizing Recent Experience
  (Wang & Ross 2019): uniform over the ``c_k`` most recent rows,
  ``c_k = max(n * eta ** (progress * horizon), c_min)`` where ``progress = k / K``
  is the position of the update among the ``K`` updates of the current period.
* :func:`sample_ages_exponential`: ``P(age = a)`` proportional to
  ``2 ** (-a / half_life)`` on ``[0, n)``, by inverse CDF (a truncated geometric law).
* :func:`sample_ages_slices`: contiguous runs of ``slice_len`` successive rows whose
  start is uniform over the most recent ``window`` rows.
* :func:`sample_ages_uniform`: uniform over ``[0, n)`` (ablation).

Examples:
    >>> import torch
    >>> g = torch.Generator().manual_seed(0)
    >>> ere_window(100_000, progress=1.0, eta=0.996, c_min=5000, horizon=1000.0)
    5000
    >>> ages = sample_ages_exponential(1000, 10_000, half_life=100.0, generator=g)
    >>> bool(ages.min() >= 0) and bool(ages.max() < 10_000)
    True
    >>> sample_ages_slices(6, 100, slice_len=3, window=50, generator=g).view(2, 3).diff(dim=1)
    tensor([[-1, -1],
            [-1, -1]])
"""
from __future__ import annotations

import math

import torch

__all__ = [
    "ere_window",
    "sample_ages_window",
    "sample_ages_uniform",
    "sample_ages_exponential",
    "exponential_age_pmf",
    "sample_ages_slices",
]


def ere_window(n: int, *, progress: float, eta: float, c_min: int, horizon: float) -> int:
    """ERE's window ``min(n, max(n * eta ** (progress * horizon), c_min))``."""
    c = max(int(n * eta ** (progress * horizon)), c_min)
    return max(min(c, n), 1)


def sample_ages_window(num: int, window: int, generator: torch.Generator | None = None) -> torch.Tensor:
    """``num`` ages uniform on ``[0, window)``."""
    return torch.randint(window, (num,), generator=generator)


def sample_ages_uniform(num: int, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
    """``num`` ages uniform on ``[0, n)``."""
    return torch.randint(n, (num,), generator=generator)


def sample_ages_exponential(
    num: int, n: int, *, half_life: float, generator: torch.Generator | None = None
) -> torch.Tensor:
    """``num`` ages with ``P(a) ∝ 2 ** (-a / half_life)`` on ``[0, n)`` (inverse CDF).

    ``floor`` of an exponential variable truncated at ``n`` is exactly the
    truncated geometric law above.
    """
    scale = half_life / math.log(2.0)
    u = torch.rand(num, generator=generator, dtype=torch.float64)
    mass = -math.expm1(-n / scale)  # P(continuous age < n)
    ages = u.mul_(-mass).log1p_().mul_(-scale).to(torch.long)  # floor: the values are >= 0
    return ages.clamp_(max=n - 1)


def exponential_age_pmf(n: int, *, half_life: float) -> torch.Tensor:
    """The law :func:`sample_ages_exponential` draws from, as a ``[n]`` float64 tensor."""
    w = torch.pow(2.0, -torch.arange(n, dtype=torch.float64) / half_life)
    return w / w.sum()


def sample_ages_slices(
    num: int, n: int, *, slice_len: int, window: int, generator: torch.Generator | None = None
) -> torch.Tensor:
    """``num`` ages made of contiguous runs, oldest to newest within each run.

    Run starts (their oldest row) are uniform over the ages ``[L - 1, min(window, n))``
    with ``L = min(slice_len, n)``, so every run lies inside the recent window; the
    last run is cut to make ``num`` ages.
    """
    span = max(min(window, n), 1)
    length = min(slice_len, span)
    runs = -(-num // length)
    starts = torch.randint(length - 1, span, (runs, 1), generator=generator)
    ages = starts - torch.arange(length).unsqueeze(0)
    return ages.reshape(-1)[:num]
