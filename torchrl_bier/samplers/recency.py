"""Recency rules of BIER's sequential memory, as pure functions drawing *ages* (0: the
newest row, ``n - 1``: the oldest) at O(samples) cost
(:guide:`docs/design-notes.md#samplers-recency`).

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
from typing import NamedTuple

import numpy as np
import torch

__all__ = [
    "ere_window",
    "sample_ages_uniform",
    "sample_ages_exponential",
    "exponential_age_pmf",
    "sample_ages_slices",
    "sample_trajectory_runs",
]


def ere_window(
    n: int, *, progress: float, eta: float, c_min: int, horizon: float
) -> int:
    """ERE's window ``min(n, max(n * eta ** (progress * horizon), c_min))``."""
    c = max(int(n * eta ** (progress * horizon)), c_min)
    return max(min(c, n), 1)


def sample_ages_uniform(
    num: int, n: int, generator: torch.Generator | None = None
) -> torch.Tensor:
    """``num`` ages uniform on ``[0, n)``."""
    return torch.randint(n, (num,), generator=generator)


def sample_ages_exponential(
    num: int, n: int, *, half_life: float, generator: torch.Generator | None = None
) -> torch.Tensor:
    """``num`` ages with ``P(a) ∝ 2 ** (-a / half_life)`` on ``[0, n)`` (inverse CDF)."""
    scale = half_life / math.log(2.0)
    u = torch.rand(num, generator=generator, dtype=torch.float64)
    mass = -math.expm1(-n / scale)  # P(continuous age < n)
    # floor: the values are >= 0
    ages = u.mul_(-mass).log1p_().mul_(-scale).to(torch.long)
    return ages.clamp_(max=n - 1)


def exponential_age_pmf(n: int, *, half_life: float) -> torch.Tensor:
    """The law :func:`sample_ages_exponential` draws from, as a ``[n]`` float64 tensor."""
    w = torch.pow(2.0, -torch.arange(n, dtype=torch.float64) / half_life)
    return w / w.sum()


def sample_ages_slices(
    num: int,
    n: int,
    *,
    slice_len: int,
    window: int,
    generator: torch.Generator | None = None,
) -> torch.Tensor:
    """``num`` ages made of runs of ``slice_len`` contiguous rows (oldest first, the last
    run cut) inside the ``window`` newest rows."""
    span = max(min(window, n), 1)
    length = min(slice_len, span)
    runs = -(-num // length)
    starts = torch.randint(length - 1, span, (runs, 1), generator=generator)
    ages = starts - torch.arange(length).unsqueeze(0)
    return ages.reshape(-1)[:num]


class _Ring(NamedTuple):
    """B1's links as NumPy arrays (cheaper small gathers than torch) and their ring."""

    nums: np.ndarray
    prev: np.ndarray
    newest: int
    n: int
    capacity: int
    length: int


def _walk_runs(
    ages: np.ndarray, run_base: int, ring: _Ring
) -> tuple[np.ndarray, np.ndarray]:
    """``(slots, run_ids)`` of the runs ending at ``ages``, oldest first, from ``run_base``."""
    count, length, newest, capacity = (
        ages.shape[0],
        ring.length,
        ring.newest,
        ring.capacity,
    )
    # walk the links first (one gather per step; a -1 link gathers the last slot, which
    # the checks below reject), then check every step at once
    walk = np.empty((length, count), dtype=np.int64)
    walk[0] = (newest - ages) % capacity
    for step in range(1, length):
        walk[step] = ring.prev[walk[step - 1]]
    # a -1 link gives an age >= n or <= the last one's
    age = (newest - walk) % capacity
    ok = (walk >= 0) & (age < ring.n) & (ring.nums[walk] == ring.nums[walk[0]])
    # an overwritten slot holds a younger row
    ok[1:] &= age[1:] > age[:-1]
    ok[0] = True
    # [count, length], oldest first
    mask = np.logical_and.accumulate(ok, axis=0)[::-1].T
    slots = walk[::-1].T
    run_ids = np.broadcast_to((np.arange(count) + run_base)[:, None], slots.shape)
    return slots[mask], run_ids[mask]


def _joined(parts: list[np.ndarray]) -> torch.Tensor:
    joined = parts[0] if len(parts) == 1 else np.concatenate(parts)
    return torch.from_numpy(np.ascontiguousarray(joined, dtype=np.int64))


def _draw_runs(num: int, sample_ages, ring: _Ring) -> tuple[torch.Tensor, torch.Tensor]:
    """Runs until ``num`` slots are drawn, the last one cut."""
    slots_out, runs_out = [], []
    got, run_base = 0, 0
    while got < num:
        count = -(-(num - got) // ring.length)
        slots, run_ids = _walk_runs(sample_ages(count).numpy(), run_base, ring)
        take = min(num - got, slots.shape[0])
        slots_out.append(slots[:take])
        runs_out.append(run_ids[:take])
        got += take
        run_base += count
    return _joined(slots_out), _joined(runs_out)


def sample_trajectory_runs(
    num: int,
    *,
    n: int,
    cursor: int,
    capacity: int,
    numbers: torch.Tensor,
    previous: torch.Tensor,
    length: int,
    sample_ages,
    generator: torch.Generator | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """``num`` slots made of runs of successive stored rows of one trajectory each.

    A run ends at a row of the age ``sample_ages`` gives and holds up to ``length - 1``
    earlier rows of its trajectory, followed through ``previous``; further runs fill the
    batch, the last one cut (:guide:`docs/design-notes.md#samplers-recency`).

    Args:
        num: slots to draw.
        length: the longest run.
        n, cursor, capacity: rows stored in the ring (ages ``[0, n)``), the slot the
            next row takes (the newest is ``cursor - 1``), the ring's size.
        numbers, previous: ``[capacity]`` int64, each slot's trajectory number and the
            slot of that trajectory's previous stored row (``-1``: none).
        sample_ages: ``sample_ages(count) -> [count]`` int64 ages in ``[0, n)``.
        generator: unused (the ages carry the randomness); kept for symmetry.

    Returns:
        ``(slots, runs)``: ``[num]`` slots (oldest first in a run) and run ids (0, 1,
        ... in drawing order).

    Raises:
        ValueError: ``length < 1``.

    Examples:
        >>> import torch
        >>> numbers = torch.tensor([0, 1, 0, 1, 0, 1])   # two vehicles stored side by side
        >>> previous = torch.tensor([-1, -1, 0, 1, 2, 3])
        >>> slots, runs = sample_trajectory_runs(
        ...     5, n=6, cursor=0, capacity=6, numbers=numbers, previous=previous, length=3,
        ...     sample_ages=lambda k: torch.tensor([0, 1])[:k])
        >>> slots.tolist(), runs.tolist()  # vehicle 1's run (age 0), then vehicle 0's, cut
        ([1, 3, 5, 0, 2], [0, 0, 0, 1, 1])
    """
    del generator
    if length < 1:
        raise ValueError(f"length must be an integer >= 1, got {length!r}.")
    ring = _Ring(numbers.numpy(), previous.numpy(), cursor - 1, n, capacity, length)
    return _draw_runs(num, sample_ages, ring)
