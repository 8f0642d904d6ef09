"""BIER's two admission rules as pure functions of tensors.

* The **stride rule** of the sequential memory B1: keep one transition out of
  every ``stride`` of each trajectory, the first one of each trajectory included.
  Two ways to say which rows belong to a trajectory are supported:
  :func:`stride_keep_by_stream` (one stream per environment, a flag marks the
  first row of each trajectory) and :func:`stride_keep_by_trajectory`
  (TorchRL collectors' ``("collector", "traj_ids")``).
* The **optimistic rule** of B2: admit a transition when its reward is
  ``>=`` the mean of the previous ``window`` rewards of the stream (all rewards
  counted, admitted or not); with no history the transition is admitted.
  :func:`outgoing_rewards` and :func:`running_mean_admission` evaluate it for a
  batch in time order with one cumulative sum, so the result does not depend on
  how the stream is cut into batches.

Nothing here knows about TorchRL storages: the functions take and return
tensors and plain numbers, and the state they need is passed in and returned.

Examples:
    >>> import torch
    >>> starts = torch.tensor([[True, False, False, True, False]])
    >>> keep, carry = stride_keep_by_stream(starts, torch.zeros(1, dtype=torch.long), stride=2)
    >>> keep
    tensor([[ True, False,  True,  True, False]])
    >>> carry
    tensor([0])
    >>> r = torch.tensor([1.0, 0.0, 2.0, 1.0], dtype=torch.float64)
    >>> out = outgoing_rewards(r, torch.zeros(3, dtype=torch.float64), seen=0, window=3)
    >>> admit, window_sum = running_mean_admission(r, out, window_sum=0.0, seen=0, window=3)
    >>> admit
    tensor([ True, False,  True,  True])
    >>> window_sum  # rewards 0, 2, 1 remain in the window
    3.0
"""
from __future__ import annotations

import torch

__all__ = [
    "stride_keep_by_stream",
    "stride_keep_by_trajectory",
    "outgoing_rewards",
    "running_mean_admission",
]


def stride_keep_by_stream(
    starts: torch.Tensor, carry: torch.Tensor, stride: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """Stride rule for ``[num_envs, T]`` streams.

    Args:
        starts: ``[E, T]`` bool, ``True`` where a row is the first of a trajectory.
        carry: ``[E]`` int64, rows of each environment's current trajectory
            already seen before this batch, modulo ``stride``.
        stride: keep one row out of ``stride``.

    Returns:
        ``(keep, new_carry)``: ``keep[e, t]`` is ``True`` when the row's position in
        its trajectory is a multiple of ``stride``; ``new_carry`` is the carry after
        the batch.
    """
    num_envs, steps = starts.shape
    t = torch.arange(steps, device=starts.device).expand(num_envs, steps)
    minus_one = torch.full_like(t, -1)
    seg_start = torch.where(starts, t, minus_one).cummax(dim=1).values
    count = torch.where(seg_start >= 0, t - seg_start, carry.unsqueeze(1) + t)
    keep = count % stride == 0
    new_carry = (count[:, -1] + 1) % stride
    return keep, new_carry


def stride_keep_by_trajectory(
    traj_ids: torch.Tensor,
    ends: torch.Tensor,
    known_ids: torch.Tensor,
    known_counts: torch.Tensor,
    stride: int,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Stride rule keyed by trajectory id.

    Args:
        traj_ids: ``[n]`` int64 trajectory id of each row, rows in time order.
        ends: ``[n]`` bool, ``True`` when the row ends its trajectory (``("next", "done")``).
        known_ids: sorted ``[m]`` int64 ids of open trajectories seen before.
        known_counts: ``[m]`` int64, rows seen so far of each, modulo ``stride``.
        stride: keep one row out of ``stride``.

    Returns:
        ``(keep, ids, counts)``: the ``[n]`` bool keep mask and the updated table of
        open trajectories. A trajectory whose count is a multiple of ``stride`` or
        that ended is dropped from the table (an unknown id counts from zero).
    """
    n = traj_ids.numel()
    device = traj_ids.device
    sorted_ids, perm = torch.sort(traj_ids, stable=True)
    first = torch.ones(n, dtype=torch.bool, device=device)
    first[1:] = sorted_ids[1:] != sorted_ids[:-1]
    last = torch.ones(n, dtype=torch.bool, device=device)
    last[:-1] = first[1:]
    arange = torch.arange(n, device=device)
    group_start = torch.where(first, arange, torch.zeros_like(arange)).cummax(0).values
    pos = arange - group_start
    group = first.cumsum(0) - 1
    uniq = sorted_ids[first]
    m = known_ids.numel()
    if m:
        loc = torch.searchsorted(known_ids, uniq).clamp(max=m - 1)
        found = known_ids[loc] == uniq
        prior = torch.where(found, known_counts[loc], torch.zeros_like(uniq))
    else:
        found = torch.zeros_like(uniq, dtype=torch.bool)
        prior = torch.zeros_like(uniq)
    keep_sorted = (prior[group] + pos) % stride == 0
    keep = torch.empty_like(keep_sorted)
    keep[perm] = keep_sorted
    sizes = pos[last] + 1
    new_counts = (prior + sizes) % stride
    ended = ends[perm][last]
    stay = (new_counts != 0) & ~ended
    if m:
        old = torch.ones(m, dtype=torch.bool, device=device)
        old[loc[found]] = False
        ids = torch.cat([known_ids[old], uniq[stay]])
        counts = torch.cat([known_counts[old], new_counts[stay]])
        ids, order = torch.sort(ids)
        counts = counts[order]
    else:
        ids, counts = uniq[stay], new_counts[stay]
    return keep, ids, counts


def outgoing_rewards(
    rewards: torch.Tensor, history: torch.Tensor, seen: int, window: int
) -> torch.Tensor:
    """The reward leaving the window as each reward of the batch enters it.

    Args:
        rewards: ``[n]`` float64 rewards of the batch, in time order.
        history: ``[window]`` ring of the previous rewards; stream position ``p``
            lives at ``history[p % window]``.
        seen: rewards seen before this batch.
        window: length of the running window.

    Returns:
        ``[n]`` float64: the reward at stream position ``seen + i - window``, or 0
        when the window is not yet full.
    """
    n = rewards.numel()
    pos = torch.arange(n, device=rewards.device) + (seen - window)
    out = torch.zeros_like(rewards)
    in_history = (pos >= 0) & (pos < seen)
    out[in_history] = history[pos[in_history] % window]
    in_batch = pos >= seen
    out[in_batch] = rewards[pos[in_batch] - seen]
    return out


def running_mean_admission(
    rewards: torch.Tensor,
    outgoing: torch.Tensor,
    window_sum: float,
    seen: int,
    window: int,
    rtol: float = 1e-9,
) -> tuple[torch.Tensor, float]:
    """Optimistic rule: ``reward >= mean of the previous window rewards``.

    The window sum is carried across batches by adding each entering reward and
    subtracting each leaving one, in time order (one sequential cumulative sum),
    so the decisions are the same however the stream is cut. Ties within
    ``rtol`` (relative, floating-point rounding of the running sum) count as ``>=``.

    Args:
        rewards: ``[n]`` float64 rewards in time order.
        outgoing: ``[n]`` float64, from :func:`outgoing_rewards`.
        window_sum: sum of the rewards in the window before this batch.
        seen: rewards seen before this batch.
        window: length of the running window.
        rtol: relative tolerance of the comparison.

    Returns:
        ``(admit, window_sum)``: ``[n]`` bool admission mask and the window sum
        after the batch.
    """
    n = rewards.numel()
    deltas = rewards - outgoing
    sums = torch.cumsum(torch.cat([deltas.new_tensor([window_sum]), deltas]), 0)
    before = sums[:-1]
    counts = (torch.arange(n, device=rewards.device, dtype=torch.float64) + seen).clamp(max=window)
    admit = (counts == 0) | (rewards * counts >= before - rtol * before.abs())
    return admit, float(sums[-1])
