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

Nothing here knows about TorchRL storages: the functions take and return CPU
tensors and plain numbers, and the state they need is passed in and returned.
They compute on NumPy views of the tensors (no copies): on batches of about a
thousand rows NumPy's per-call cost is a few times lower than torch's, and
``extend`` runs these functions on every collected batch.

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

import numpy as np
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
    st = starts.numpy()
    num_envs, steps = st.shape
    t = np.broadcast_to(np.arange(steps), (num_envs, steps))
    seg_start = np.maximum.accumulate(np.where(st, t, -1), axis=1)
    count = np.where(seg_start >= 0, t - seg_start, carry.numpy()[:, None] + t)
    keep = count % stride == 0
    new_carry = (count[:, -1] + 1) % stride
    return torch.from_numpy(keep), torch.from_numpy(new_carry.astype(np.int64))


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
    tid = traj_ids.numpy()
    n = tid.shape[0]
    presorted = n < 2 or bool((tid[1:] >= tid[:-1]).all())
    if presorted:  # a single collector stream: rows already grouped by trajectory
        perm = None
        sorted_ids = tid
    else:
        perm = np.argsort(tid, kind="stable")
        sorted_ids = tid[perm]
    first = np.ones(n, dtype=bool)
    first[1:] = sorted_ids[1:] != sorted_ids[:-1]
    last = np.ones(n, dtype=bool)
    last[:-1] = first[1:]
    arange = np.arange(n)
    group_start = np.maximum.accumulate(np.where(first, arange, 0))
    pos = arange - group_start
    group = np.cumsum(first) - 1
    uniq = sorted_ids[first]
    kid, kcount = known_ids.numpy(), known_counts.numpy()
    m = kid.shape[0]
    if m:
        loc = np.minimum(np.searchsorted(kid, uniq), m - 1)
        found = kid[loc] == uniq
        prior = np.where(found, kcount[loc], 0)
    else:
        prior = np.zeros(uniq.shape[0], dtype=np.int64)
    keep_sorted = (prior[group] + pos) % stride == 0
    if perm is None:
        keep = keep_sorted
    else:
        keep = np.empty_like(keep_sorted)
        keep[perm] = keep_sorted
    sizes = pos[last] + 1
    new_counts = (prior + sizes) % stride
    end = ends.numpy()
    ended = (end if perm is None else end[perm])[last]
    stay = (new_counts != 0) & ~ended
    if m:
        old = np.ones(m, dtype=bool)
        old[loc[found]] = False
        ids = np.concatenate([kid[old], uniq[stay]])
        counts = np.concatenate([kcount[old], new_counts[stay]])
        order = np.argsort(ids, kind="stable")
        ids, counts = ids[order], counts[order]
    else:
        ids, counts = uniq[stay], new_counts[stay]
    return (
        torch.from_numpy(keep),
        torch.from_numpy(np.ascontiguousarray(ids, dtype=np.int64)),
        torch.from_numpy(np.ascontiguousarray(counts, dtype=np.int64)),
    )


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
    r, h = rewards.numpy(), history.numpy()
    n = r.shape[0]
    if seen >= window and n <= window:  # steady state: a contiguous run of the ring
        start = seen % window
        wrap = max(0, start + n - window)
        return torch.from_numpy(np.concatenate((h[start : start + n], h[:wrap])))
    pos = np.arange(seen - window, seen - window + n)
    from_history = h[np.maximum(pos, 0) % window]
    from_batch = r[np.clip(pos - seen, 0, n - 1)]
    out = np.where(pos >= seen, from_batch, from_history)
    out[pos < 0] = 0.0
    return torch.from_numpy(out)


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
    r, out = rewards.numpy(), outgoing.numpy()
    n = r.shape[0]
    sums = np.empty(n + 1, dtype=np.float64)
    sums[0] = window_sum
    np.subtract(r, out, out=sums[1:])
    np.cumsum(sums, out=sums)  # sequential: the same additions however the stream is cut
    before = sums[:-1]
    if seen >= window:  # steady state: every mean is over a full window
        admit = r * float(window) >= before - rtol * np.abs(before)
    else:
        counts = np.minimum(np.arange(seen, seen + n), window).astype(np.float64)
        admit = (counts == 0) | (r * counts >= before - rtol * np.abs(before))
    return torch.from_numpy(admit), float(sums[-1])
