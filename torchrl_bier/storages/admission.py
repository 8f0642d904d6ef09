"""BIER's two admission rules, B1's stride rule and B2's optimistic rule, as pure
functions of CPU tensors; the state between batches is :class:`AdmissionState`
(:guide:`docs/design-notes.md#storages-admission`).

Examples:
    >>> import torch
    >>> from torchrl_bier.storages.admission import (
    ...     outgoing_rewards, running_mean_admission, stream_trajectory_keys)
    >>> starts = torch.tensor([[True, False, False, True, False]])
    >>> stream_trajectory_keys(starts, torch.tensor([-1]), next_key=-1)[0]
    tensor([[-1, -1, -1, -2, -2]])
    >>> r = torch.tensor([1.0, 0.0, 2.0, 1.0], dtype=torch.float64)
    >>> out = outgoing_rewards(r, torch.zeros(3, dtype=torch.float64), seen=0, window=3)
    >>> running_mean_admission(r, out, window_sum=0.0, seen=0, window=3)
    (tensor([ True, False,  True,  True]), 3.0)
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
import torch

__all__ = [
    "time_major",
    "AdmissionState",
    "stream_trajectory_keys",
    "stride_keep_with_links",
    "empty_trajectory_table",
    "outgoing_rewards",
    "running_mean_admission",
]


def time_major(x, steps: int):
    """``x`` of batch shape ``[*envs, T]`` (a tensor or a TensorDict) as ``[T * E]``, step
    ``t`` of every environment before step ``t + 1``: row ``(e, t)`` lands at ``t E + e``.

    Examples:
        >>> import torch
        >>> time_major(torch.arange(6).view(2, 3), steps=3)
        tensor([0, 3, 1, 4, 2, 5])
    """
    return x.reshape(-1, steps).transpose(0, 1).reshape(-1)


def empty_trajectory_table() -> dict[str, torch.Tensor]:
    """The table of open trajectories of :func:`stride_keep_with_links` before any row."""
    return {
        name: torch.zeros(0, dtype=torch.long)
        for name in ("key", "number", "count", "last_slot")
    }


def _copy(value: Any) -> Any:
    """A copy of one admission field that shares no tensor with ``value``."""
    if isinstance(value, torch.Tensor):
        return value.clone()
    if isinstance(value, dict):
        return {key: _copy(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [int(item) for item in value]
    return value


#: How a scalar field is read back from a state dict, by its annotation.
_SCALAR_LOADERS = {"int": int, "float": float}


@dataclass
class AdmissionState:
    """What BIER's two admission rules carry from one batch to the next, declared once.

    Index 0 of ``cursors`` / ``lens`` is B1, index 1 is B2.

    Attributes:
        cursors, lens: the slot each memory's next stored row takes; rows it holds.
        reward_seen: rewards B2's running mean has counted (admitted or not).
        reward_sum, reward_history: float64 sum and ``[reward_window]`` ring (or
            ``None``) of the rewards in B2's window.
        traj_table: B1's open trajectories (:func:`empty_trajectory_table`'s columns).
        next_number: the number the next new trajectory gets (never reused).
        env_keys: ``[num_envs]`` int64 key of each environment's open trajectory, for
            data without ``("collector", "traj_ids")`` (or ``None``).
        env_prev_done: ``[num_envs]`` bool, whether each environment's last row ended.
        next_key: the next unused (negative) key of :func:`stream_trajectory_keys`.
        b1_number, b1_prev: ``[cap1]`` int64 trajectory number of every B1 slot (``-1``:
            unused) and slot of the trajectory's previous stored row.

    Examples:
        >>> from torchrl_bier.storages.admission import AdmissionState
        >>> state = AdmissionState()
        >>> state.cursors, state.reward_seen, state.reward_history is None
        ([0, 0], 0, True)
        >>> copy = AdmissionState.from_state_dict(state.state_dict())
        >>> copy == state, copy.traj_table is state.traj_table
        (True, False)
    """

    cursors: list[int] = field(default_factory=lambda: [0, 0])
    lens: list[int] = field(default_factory=lambda: [0, 0])
    reward_seen: int = 0
    reward_sum: float = 0.0
    reward_history: torch.Tensor | None = None
    traj_table: dict[str, torch.Tensor] = field(default_factory=empty_trajectory_table)
    next_number: int = 0
    env_keys: torch.Tensor | None = None
    env_prev_done: torch.Tensor | None = None
    next_key: int = -1
    b1_number: torch.Tensor | None = None
    b1_prev: torch.Tensor | None = None

    def state_dict(self) -> dict[str, Any]:
        """Every field by name, copied (tensors, lists of ints and plain numbers)."""
        return {f.name: _copy(getattr(self, f.name)) for f in dataclasses.fields(self)}

    @classmethod
    def from_state_dict(cls, state: dict[str, Any]) -> AdmissionState:
        """The state saved by :meth:`state_dict` (copied; extra keys are ignored).

        Raises:
            KeyError: a field is missing from ``state``.
        """
        values = {}
        for f in dataclasses.fields(cls):
            load = _SCALAR_LOADERS.get(f.type, _copy)
            values[f.name] = load(state[f.name])
        return cls(**values)

    def clone(self) -> AdmissionState:
        """A deep copy (no tensor shared)."""
        return AdmissionState.from_state_dict(self.state_dict())

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, AdmissionState):
            return NotImplemented
        return all(
            _equal(getattr(self, f.name), getattr(other, f.name))
            for f in dataclasses.fields(self)
        )


def _equal(a: Any, b: Any) -> bool:
    if isinstance(a, torch.Tensor) or isinstance(b, torch.Tensor):
        return (
            isinstance(a, torch.Tensor)
            and isinstance(b, torch.Tensor)
            and torch.equal(a, b)
        )
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_equal(a[k], b[k]) for k in a)
    return a == b


def stream_trajectory_keys(
    starts: torch.Tensor, env_keys: torch.Tensor, next_key: int
) -> tuple[torch.Tensor, torch.Tensor, int]:
    """Trajectory keys of ``[num_envs, T]`` streams split at trajectory starts; new
    trajectories get the keys ``next_key, next_key - 1, ...`` in time-major order.

    Args:
        starts: ``[E, T]`` bool, ``True`` where a row is the first of a trajectory.
        env_keys: ``[E]`` int64, the key of each environment's open trajectory.
        next_key: the next unused key (<= -1).

    Returns:
        ``(keys, env_keys, next_key)``: the ``[E, T]`` int64 key of every row, the key
        of each environment's last trajectory and the next unused key.
    """
    st = starts.numpy()
    num_envs, steps = st.shape
    # enumerate the starts in time-major order
    order = st.T.reshape(-1)
    new_keys = next_key - np.cumsum(order) + 1  # valid where order is True
    key_of_start = np.where(order, new_keys, 0).reshape(steps, num_envs).T
    t = np.broadcast_to(np.arange(steps), (num_envs, steps))
    last_start = np.maximum.accumulate(np.where(st, t, -1), axis=1)
    rows = np.arange(num_envs)[:, None]
    keys = np.where(
        last_start >= 0,
        key_of_start[rows, np.maximum(last_start, 0)],
        env_keys.numpy()[:, None],
    ).astype(np.int64)
    return (
        torch.from_numpy(keys),
        torch.from_numpy(keys[:, -1].copy()),
        int(next_key - order.sum()),
    )


class _Groups(NamedTuple):
    """The rows of a batch grouped by trajectory key (stable sort ``perm``)."""

    perm: np.ndarray
    arange: np.ndarray
    first: np.ndarray
    last: np.ndarray
    group_start: np.ndarray
    pos: np.ndarray
    group: np.ndarray
    uniq: np.ndarray


def _group_by_key(tid: np.ndarray) -> _Groups:
    """Groups the rows by key (stable), with each sorted row's group and position in it."""
    n = tid.shape[0]
    if n < 2 or bool((tid[1:] >= tid[:-1]).all()):
        # a single stream: rows already grouped by trajectory
        perm = np.arange(n)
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
    return _Groups(
        perm, arange, first, last, group_start, pos, group, sorted_ids[first]
    )


class _Prior(NamedTuple):
    """Each group's row of the table before the batch (``found``: it has one)."""

    loc: np.ndarray
    found: np.ndarray
    count: np.ndarray
    number: np.ndarray
    slot: np.ndarray


def _table_lookup(table: dict[str, torch.Tensor], uniq: np.ndarray) -> _Prior:
    """The open trajectories of ``table`` that the keys ``uniq`` continue."""
    kid = table["key"].numpy()
    m, g = kid.shape[0], uniq.shape[0]
    if not m:
        return _Prior(
            np.zeros(g, dtype=np.int64),
            np.zeros(g, dtype=bool),
            np.zeros(g, dtype=np.int64),
            np.full(g, -1, dtype=np.int64),
            np.full(g, -1, dtype=np.int64),
        )
    loc = np.minimum(np.searchsorted(kid, uniq), m - 1)
    found = kid[loc] == uniq
    return _Prior(
        loc,
        found,
        np.where(found, table["count"].numpy()[loc], 0),
        np.where(found, table["number"].numpy()[loc], -1),
        np.where(found, table["last_slot"].numpy()[loc], -1),
    )


def _number_groups(
    groups: _Groups, prior: _Prior, next_number: int
) -> tuple[np.ndarray, int]:
    """Each group's trajectory number: the table's, else a new one (first-row order)."""
    new = ~prior.found
    first_time = groups.perm[groups.first]
    new_order = np.argsort(first_time[new], kind="stable")
    numbers_g = prior.number.copy()
    new_idx = np.flatnonzero(new)[new_order]
    numbers_g[new_idx] = next_number + np.arange(new_idx.shape[0])
    return numbers_g, next_number + int(new_idx.shape[0])


def _row_slots(keep: np.ndarray, cursor: int, capacity: int) -> np.ndarray:
    """Ring slot of every row (``-1``: not kept, or older than the newest ``capacity``)."""
    k = int(keep.sum())
    slot_of_kept = (cursor + np.arange(k)) % capacity
    slot_of_kept[: max(0, k - capacity)] = -1
    row_slot = np.full(keep.shape[0], -1, dtype=np.int64)
    row_slot[keep] = slot_of_kept
    return row_slot


def _stride_keep(
    groups: _Groups, prior: _Prior, stride: int, store: torch.Tensor | None
) -> tuple[np.ndarray, np.ndarray]:
    """The keep mask, sorted by group and in time order: positions ``0, stride, ...``."""
    keep_sorted = (prior.count[groups.group] + groups.pos) % stride == 0
    if store is not None:
        keep_sorted &= store.numpy()[groups.perm]
    keep = np.empty(keep_sorted.shape[0], dtype=bool)
    keep[groups.perm] = keep_sorted
    return keep_sorted, keep


def _kept_links(
    groups: _Groups,
    keep_sorted: np.ndarray,
    keep: np.ndarray,
    row_slot: np.ndarray,
    prior: _Prior,
    numbers_g: np.ndarray,
) -> tuple[torch.Tensor, torch.Tensor, np.ndarray]:
    """The kept rows' numbers and predecessor slots; per sorted row the newest kept one."""
    perm, n = groups.perm, groups.perm.shape[0]
    last_kept = np.maximum.accumulate(np.where(keep_sorted, groups.arange, -1))
    before = np.concatenate(([-1], last_kept[:-1]))
    in_batch = before >= groups.group_start
    prev_slot_sorted = np.where(
        in_batch, row_slot[perm[np.maximum(before, 0)]], prior.slot[groups.group]
    )
    links = np.empty(n, dtype=np.int64)
    links[perm] = prev_slot_sorted
    numbers_row = np.empty(n, dtype=np.int64)
    numbers_row[perm] = numbers_g[groups.group]
    return (
        torch.from_numpy(np.ascontiguousarray(numbers_row[keep])),
        torch.from_numpy(np.ascontiguousarray(links[keep])),
        last_kept,
    )


def _group_columns(
    groups: _Groups,
    prior: _Prior,
    numbers_g: np.ndarray,
    row_slot: np.ndarray,
    last_kept: np.ndarray,
    stride: int,
) -> dict[str, np.ndarray]:
    """The table's columns for every group of the batch, after the batch."""
    last = groups.last
    # per group: the newest kept sorted position (may be another group's: then none)
    newest_kept = last_kept[last]
    has_kept = newest_kept >= groups.group_start[last]
    return {
        "key": groups.uniq,
        "number": numbers_g,
        "count": (prior.count + groups.pos[last] + 1) % stride,
        "last_slot": np.where(
            has_kept, row_slot[groups.perm[np.maximum(newest_kept, 0)]], prior.slot
        ),
    }


def _table_after(
    table: dict[str, torch.Tensor],
    groups: _Groups,
    prior: _Prior,
    columns: dict[str, np.ndarray],
    ends: np.ndarray,
) -> dict[str, torch.Tensor]:
    """The table after the batch: its untouched rows and the groups that did not end."""
    stay = ~ends[groups.perm][groups.last]
    m = table["key"].shape[0]
    if m:
        old = np.ones(m, dtype=bool)
        old[prior.loc[prior.found]] = False
        merged = {
            name: np.concatenate((table[name].numpy()[old], column[stay]))
            for name, column in columns.items()
        }
        order = np.argsort(merged["key"], kind="stable")
        merged = {name: value[order] for name, value in merged.items()}
    else:
        merged = {name: column[stay] for name, column in columns.items()}
    return {
        name: torch.from_numpy(np.ascontiguousarray(value, dtype=np.int64))
        for name, value in merged.items()
    }


def stride_keep_with_links(
    keys: torch.Tensor,
    ends: torch.Tensor,
    table: dict[str, torch.Tensor],
    *,
    stride: int,
    next_number: int,
    cursor: int,
    capacity: int,
    store: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, dict[str, torch.Tensor], int]:
    """B1's stride rule, with the trajectory number and the predecessor of every kept row
    (:guide:`docs/design-notes.md#storages-admission`).

    Args:
        keys, ends: ``[n]`` int64 trajectory key of each row (rows in time order) and
            ``[n]`` bool, ``True`` when the row is the last of its trajectory.
        table: open trajectories before the batch, sorted by ``"key"``: ``[m]`` int64
            ``"key"``, ``"number"``, ``"count"`` (rows seen, modulo ``stride``),
            ``"last_slot"`` (slot of its newest stored row, ``-1``: none).
        stride, next_number: keep one row in ``stride``; the next unused number.
        cursor, capacity: kept rows take the ring slots ``(cursor + j) % capacity``.
        store: optional ``[n]`` bool; ``False`` rows count for the stride phase only.

    Returns:
        ``(keep, numbers, links, table, next_number)``: the ``[n]`` keep mask; the
        ``[k]`` numbers and predecessor slots (``-1``: none) of the kept rows; the
        updated table (ended trajectories leave it); the next unused number.

    Examples:
        >>> import torch
        >>> keep, numbers, links, table, nxt = stride_keep_with_links(
        ...     torch.tensor([7, 8, 7, 8, 7]), torch.zeros(5, dtype=torch.bool),
        ...     empty_trajectory_table(), stride=2, next_number=0, cursor=0, capacity=10)
        >>> keep.tolist(), numbers.tolist(), links.tolist(), table["last_slot"].tolist(), nxt
        ([True, True, False, False, True], [0, 1, 0], [-1, -1, 0], [2, 1], 2)
    """
    groups = _group_by_key(keys.numpy())
    prior = _table_lookup(table, groups.uniq)
    numbers_g, next_number = _number_groups(groups, prior, next_number)
    keep_sorted, keep = _stride_keep(groups, prior, stride, store)
    row_slot = _row_slots(keep, cursor, capacity)
    numbers, links, last_kept = _kept_links(
        groups, keep_sorted, keep, row_slot, prior, numbers_g
    )
    columns = _group_columns(groups, prior, numbers_g, row_slot, last_kept, stride)
    table = _table_after(table, groups, prior, columns, ends.numpy())
    return torch.from_numpy(keep), numbers, links, table, next_number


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
    """Optimistic rule: ``reward >= mean of the previous window rewards``, the same
    however the stream is cut into batches.

    Args:
        rewards: ``[n]`` float64 rewards in time order.
        outgoing: ``[n]`` float64, from :func:`outgoing_rewards`.
        window_sum: sum of the rewards in the window before this batch.
        seen: rewards seen before this batch.
        window: length of the running window.
        rtol: relative tolerance of the comparison (ties within it count as ``>=``).

    Returns:
        ``(admit, window_sum)``: ``[n]`` bool admission mask and the window sum
        after the batch.
    """
    r, out = rewards.numpy(), outgoing.numpy()
    n = r.shape[0]
    sums = np.empty(n + 1, dtype=np.float64)
    sums[0] = window_sum
    np.subtract(r, out, out=sums[1:])
    # sequential: the same additions however the stream is cut
    np.cumsum(sums, out=sums)
    before = sums[:-1]
    if seen >= window:  # steady state: every mean is over a full window
        admit = r * float(window) >= before - rtol * np.abs(before)
    else:
        counts = np.minimum(np.arange(seen, seen + n), window).astype(np.float64)
        admit = (counts == 0) | (r * counts >= before - rtol * np.abs(before))
    return torch.from_numpy(admit), float(sums[-1])
