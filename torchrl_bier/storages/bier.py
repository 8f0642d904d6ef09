"""BIER's two memories in one TorchRL storage: B1 in physical rows ``[0, cap1)``, B2 in
``[cap1, cap1 + cap2)``, both rings, admitted by the rules of
:mod:`torchrl_bier.storages.admission` (:guide:`docs/design-notes.md#storages-bier`). Extend it
from one process only (:mod:`torchrl_bier.sharing` forwards the others' writes)."""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.data.replay_buffers.storages import LazyTensorStorage, Storage

from torchrl_bier.checks import check_choice, check_int
from torchrl_bier.storages.admission import (
    AdmissionState,
    empty_trajectory_table,
    outgoing_rewards,
    running_mean_admission,
    stream_trajectory_keys,
    stride_keep_with_links,
    time_major,
)
from torchrl_bier.storages.defaults import (
    BIER_DEFAULTS,
    DONE_KEY,
    IS_INIT_KEY,
    REWARD_KEY,
    STORAGE_FIELDS,
    TRAJ_ID_KEY,
    StorageSettings,
    settings_from,
)

__all__ = ["BIERStorage", "BIERMemory", "SEQUENTIAL", "OPTIMISTIC"]

#: Memory id of B1 (the value of the sampled ``"memory"`` key).
SEQUENTIAL = 0
#: Memory id of B2.
OPTIMISTIC = 1
_MEMORIES = ("both", "sequential", "optimistic")
_STATE_FILE = "bier_state.pt"


def _checked_key(name: str, key: Any) -> Any:
    """``key`` if it is a TensorDict key (a str or a non-empty tuple of str)."""
    if not isinstance(key, (str, tuple)) or (
        isinstance(key, tuple) and (not key or not all(isinstance(k, str) for k in key))
    ):
        raise TypeError(f"{name} must be a str or a tuple of str, got {key!r}.")
    return key


def _row_flags(data: TensorDictBase, key, shape: torch.Size) -> torch.Tensor:
    """A per-row bool flag (``done``, ``is_init``) reshaped to ``shape``, on the CPU (where
    the admission state lives, whatever the data's device); zeros when absent."""
    value = data.get(key, None)
    if value is None:
        return torch.zeros(shape, dtype=torch.bool)
    if value.numel() != shape.numel():
        raise ValueError(
            f"BIERStorage expects one {key!r} flag per row ({shape.numel()}), got "
            f"shape {tuple(value.shape)}."
        )
    return value.reshape(shape).to(device="cpu", dtype=torch.bool)


def _collector_keys(traj_ids: torch.Tensor, shape: torch.Size) -> torch.Tensor:
    """A collector's ``("collector", "traj_ids")`` as ``shape`` int64 trajectory keys."""
    if traj_ids.numel() != shape.numel():
        raise ValueError(
            f"BIERStorage expects one {TRAJ_ID_KEY!r} per row, got shape "
            f"{tuple(traj_ids.shape)}."
        )
    keys = traj_ids.reshape(shape).to("cpu", torch.long)
    if bool((keys < 0).any()):
        raise ValueError(
            f"BIERStorage expects {TRAJ_ID_KEY!r} >= 0 (TorchRL collectors' ids)."
        )
    return keys


class BIERMemory(Storage):
    """A read-only view of one BIER memory (B1 or B2) as a TorchRL storage.

    Indices are relative to the memory (``0 <= i < len(memory)``), in physical slot
    order; :meth:`read_in_order` reads the rows oldest first.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import TensorDictReplayBuffer
        >>> from torchrl_bier.storages import BIERStorage
        >>> from torchrl_bier.writers import BIERWriter
        >>> storage = BIERStorage(sequential_capacity=3, optimistic_capacity=2, stride=1)
        >>> rb = TensorDictReplayBuffer(storage=storage, writer=BIERWriter())
        >>> _ = rb.extend(TensorDict({"x": torch.arange(5), ("next",
        ...     "reward"): torch.zeros(5, 1)}, [5]))
        >>> storage.sequential[:]["x"], storage.sequential.read_in_order()["x"]
        (tensor([3, 4, 2]), tensor([2, 3, 4]))
        >>> len(storage.optimistic), storage.optimistic.capacity
        (2, 2)
    """

    def __init__(self, parent: BIERStorage, memory: int) -> None:
        super().__init__(max_size=max(parent._capacities[memory], 1))
        self._parent = parent
        self._memory = memory

    @property
    def capacity(self) -> int:
        """Rows this memory can hold (0 when the memory is disabled)."""
        return self._parent._capacities[self._memory]

    @property
    def offset(self) -> int:
        """First physical row of this memory in the parent storage."""
        return 0 if self._memory == SEQUENTIAL else self._parent._capacities[SEQUENTIAL]

    @property
    def cursor(self) -> int:
        """Slot (relative) that the next stored row will take."""
        return self._parent.admission.cursors[self._memory]

    def __len__(self) -> int:
        return self._parent.admission.lens[self._memory]

    def physical_index(self, index) -> Any:
        """Maps relative indices (int, slice, tensor) to rows of the parent storage."""
        n = len(self)
        if isinstance(index, slice):
            return torch.arange(n)[index] + self.offset
        index = torch.as_tensor(index, dtype=torch.long)
        if index.numel() and (index.min() < -n or index.max() >= n):
            raise IndexError(f"index out of range for a memory holding {n} rows.")
        return torch.where(index < 0, index + n, index) + self.offset

    def get(self, index) -> Any:
        if not self._parent.initialized:
            raise RuntimeError("Cannot read rows of an empty BIER memory.")
        return self._parent._storage[self.physical_index(index)]

    def read_in_order(self) -> TensorDictBase:
        """All stored rows, oldest first."""
        n, cap = len(self), self.capacity
        start = (self.cursor - n) % cap if cap else 0
        return self.get((torch.arange(n) + start) % max(cap, 1))

    def set(self, cursor, data, *, set_cursor: bool = True):
        raise RuntimeError(
            "BIER memories are read-only views: write through the replay buffer (rb.extend)."
        )

    def state_dict(self) -> dict[str, Any]:
        return {}

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        return

    def _empty(self):
        raise RuntimeError(
            "Empty the BIER memories through the replay buffer (rb.empty())."
        )

    def dumps(self, path):
        raise RuntimeError(
            "Save the BIER memories through the replay buffer (rb.dumps(path))."
        )

    def loads(self, path):
        raise RuntimeError(
            "Load the BIER memories through the replay buffer (rb.loads(path))."
        )

    def __repr__(self) -> str:
        name = "sequential" if self._memory == SEQUENTIAL else "optimistic"
        return f"BIERMemory({name}, len={len(self)}, capacity={self.capacity})"


class BIERStorage(LazyTensorStorage):
    """The two memories of Bio-Inspired Experience Replay (Chaffre et al. 2023).

    Write through :class:`~torchrl_bier.writers.BIERWriter`. A row kept by both memories
    is stored twice; ``len(storage)`` is ``len(B1) + len(B2)``.

    Keyword Args:
        sequential_capacity (int): capacity of B1. Defaults to 1,000,000.
        settings (StorageSettings, optional): the admission settings (a
            :class:`~torchrl_bier.storages.defaults.BIERSettings` also fits; ``None``:
            the paper's). Read back as ``storage.settings``.
        reward_key (NestedKey): the reward B2 reads. Defaults to ``("next", "reward")``.
        memories (str): ``"both"`` (default), ``"sequential"`` or ``"optimistic"``.
        device (torch.device): storage device. Defaults to ``"cpu"``.
        compilable (bool): TorchRL's (tensor length and cursor). Defaults to ``False``.
        **overrides: :class:`~torchrl_bier.storages.defaults.StorageSettings` fields
            (``stride=``, ``reward_window=``, ...) applied on top of ``settings``.

    Raises:
        TypeError, ValueError: a setting or argument of the wrong type or out of range.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import TensorDictReplayBuffer
        >>> from torchrl_bier.storages import BIERStorage
        >>> from torchrl_bier.writers import BIERWriter
        >>> storage = BIERStorage(sequential_capacity=1000, optimistic_capacity=100)
        >>> rb = TensorDictReplayBuffer(storage=storage, writer=BIERWriter())
        >>> data = TensorDict({"obs": torch.randn(2, 50, 3)}, [2, 50])
        >>> data["next", "reward"] = torch.randn(2, 50, 1)
        >>> rb.extend(data).shape, len(storage.sequential), storage.settings.stride
        (torch.Size([2, 50]), 50, 2)
    """

    def __init__(
        self,
        *,
        sequential_capacity: int = BIER_DEFAULTS.sequential_capacity,
        settings: StorageSettings | None = None,
        reward_key=REWARD_KEY,
        memories: str = "both",
        device: torch.device | str = "cpu",
        compilable: bool = False,
        **overrides: Any,
    ) -> None:
        self.settings = settings_from(
            StorageSettings, settings, overrides, owner="BIERStorage"
        )
        self.memories = check_choice("memories", memories, _MEMORIES)
        cap1 = check_int("sequential_capacity", sequential_capacity, minimum=1)
        cap2 = self.settings.optimistic_capacity
        self.reward_key = _checked_key("reward_key", reward_key)
        if memories == "sequential":
            cap2 = 0
        elif memories == "optimistic":
            cap1 = 0
        self._capacities = (cap1, cap2)
        super().__init__(max_size=cap1 + cap2, device=device, compilable=compilable)
        self._reset_state()
        self.sequential = BIERMemory(self, SEQUENTIAL)
        self.optimistic = BIERMemory(self, OPTIMISTIC)

    def __getattr__(self, name: str) -> Any:
        # the settings read as attributes, as before they were grouped (storage.stride)
        settings = self.__dict__.get("settings")
        if settings is not None and name in STORAGE_FIELDS:
            return getattr(settings, name)
        raise AttributeError(
            f"{type(self).__name__!r} object has no attribute {name!r}"
        )

    # ------------------------------------------------------------------ state
    @property
    def admission(self) -> AdmissionState:
        """The admission state (cursors, B2's reward window, B1's trajectories; read-only)."""
        return self._state

    def _reset_state(self) -> None:
        self._state = AdmissionState()
        self._len = 0

    def _saved_settings(self) -> dict[str, Any]:
        """The settings a saved admission state records and a loaded one must match."""
        return {
            "capacities": list(self._capacities),
            "stride": self.settings.stride,
            "reward_window": self.settings.reward_window,
        }

    def _admission_state(self) -> dict[str, Any]:
        """What ``state_dict()["bier"]`` and ``dumps`` save."""
        return {**self._state.state_dict(), **self._saved_settings()}

    def _load_admission_state(self, state: dict[str, Any]) -> None:
        if "traj_table" not in state:
            raise ValueError(
                "This BIERStorage state was written by an older torchrl-bier (before B1 "
                "kept its trajectory links) and cannot be loaded: B1's sequence replay "
                "needs them."
            )
        for name, mine in self._saved_settings().items():
            theirs = list(state[name]) if name == "capacities" else state[name]
            if theirs != mine:
                raise ValueError(
                    f"Cannot load a BIERStorage state with {name}={theirs} into one with "
                    f"{name}={mine}."
                )
        self._state = AdmissionState.from_state_dict(state)
        self._len = sum(self._state.lens)
        # the rows may live in new tensors now
        self.__dict__.pop("_dest_leaves", None)

    def end_trajectories(self) -> None:
        """Ends every open trajectory: the next rows of every environment start new ones.

        Call it when the environments restart their episodes without the data saying so
        (after a resume); the stored rows are unchanged
        (:guide:`docs/design-notes.md#storages-bier`).

        Examples:
            >>> import torch
            >>> from tensordict import TensorDict
            >>> from torchrl.data import TensorDictReplayBuffer
            >>> from torchrl_bier.storages import BIERStorage
            >>> from torchrl_bier.writers import BIERWriter
            >>> rb = TensorDictReplayBuffer(storage=BIERStorage(sequential_capacity=10,
            ...     stride=2), writer=BIERWriter())
            >>> _ = rb.extend(TensorDict({("next", "reward"): torch.zeros(3, 1)},
            ...     [3]))  # positions 0, 1, 2
            >>> rb.storage.end_trajectories()
            >>> rb.extend(TensorDict({("next", "reward"): torch.zeros(2, 1)},
            ...     [2]))[0]  # position 0 again: kept
            tensor(2)
        """
        state = self._state
        state.traj_table = empty_trajectory_table()
        if state.env_prev_done is not None:
            state.env_prev_done = torch.ones_like(state.env_prev_done)

    def check_forwarded(self, data, *, name: str = "BIERStorage") -> None:
        """Raises ``ValueError`` unless ``data``, a batch another process writes through
        the owner of a shared buffer (:mod:`torchrl_bier.sharing`), carries the
        collectors' trajectory ids: B1 counts its stride per trajectory, and without the
        ids the environment streams of different processes could not be told apart
        (:guide:`docs/design-notes.md#sharing`). ``name`` names the buffer in the message.

        Examples:
            >>> import torch
            >>> from tensordict import TensorDict
            >>> storage = BIERStorage(sequential_capacity=10)
            >>> storage.check_forwarded(TensorDict({("collector", "traj_ids"):
            ...     torch.zeros(3, dtype=torch.long)}, [3]))  # accepted: no error
            >>> storage.check_forwarded(TensorDict({}, [3]), name="rb")
            Traceback (most recent call last):
            ValueError: rb: a batch written from another process (pid ...) must carry ...
        """
        if not self.sequential_capacity:  # B2 alone keys no trajectory
            return
        keys = data.keys(include_nested=True) if hasattr(data, "keys") else ()
        if TRAJ_ID_KEY not in keys:
            raise ValueError(
                f"{name}: a batch written from another process (pid {os.getpid()}) must "
                f"carry {TRAJ_ID_KEY!r} (TorchRL collectors add it): B1 counts its stride "
                "per trajectory, and without the ids the environment streams of different "
                "processes could not be told apart. Nothing was stored."
            )

    def state_dict(self) -> dict[str, Any]:
        state = super().state_dict()
        state["bier"] = self._admission_state()
        return state

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        super().load_state_dict(state_dict)
        self._load_admission_state(state_dict["bier"])

    def dumps(self, path) -> None:
        path = Path(path)
        super().dumps(path)
        torch.save(self._admission_state(), path / _STATE_FILE)

    def loads(self, path) -> None:
        path = Path(path)
        super().loads(path)
        self._load_admission_state(torch.load(path / _STATE_FILE, weights_only=True))

    def _empty(self) -> None:
        super()._empty()
        self._reset_state()

    def __len__(self) -> int:
        return self._state.lens[0] + self._state.lens[1]

    @property
    def sequential_capacity(self) -> int:
        """B1's capacity (0 when disabled)."""
        return self._capacities[SEQUENTIAL]

    @property
    def optimistic_capacity(self) -> int:
        """B2's capacity (0 when disabled)."""
        return self._capacities[OPTIMISTIC]

    @property
    def _is_full(self) -> bool:
        return list(self._state.lens) == list(self._capacities)

    # ------------------------------------------------------------------ reads
    def stored_rows(self) -> torch.Tensor:
        """Physical rows holding data: B1's then B2's, each in slot order."""
        n1, n2 = self._state.lens
        cap1 = self._capacities[SEQUENTIAL]
        return torch.cat([torch.arange(n1), torch.arange(cap1, cap1 + n2)])

    def get(self, index) -> Any:
        """Reads rows: an int or tensor index is a physical row (B1 in ``[0, cap1)``, B2 in
        ``[cap1, cap1 + cap2)``, what ``rb.extend`` and the sampler return); a slice
        runs over
        :meth:`stored_rows`, so ``storage[:]`` reads every stored row."""
        if not self.initialized:
            raise RuntimeError("Cannot get elements out of an empty BIERStorage.")
        if isinstance(index, slice):
            index = self.stored_rows()[index]
        return self._storage[index]

    def _rand_given_ndim(self, batch_size: int) -> torch.Tensor:
        # uniform over every stored row of both memories (used by TorchRL's
        # RandomSampler)
        n1, n2 = self._state.lens
        if n1 + n2 == 0:
            raise RuntimeError("Cannot sample from an empty BIERStorage.")
        r = torch.randint(n1 + n2, (batch_size,), generator=self._rng)
        return torch.where(r < n1, r, r - n1 + self._capacities[0])

    def set(self, cursor, data, *, set_cursor: bool = True):
        """In-place update of existing rows (``set_cursor=False``); new rows come
        through BIERWriter."""
        if set_cursor:
            raise RuntimeError(
                "BIERStorage decides which rows each memory keeps: write it with "
                "torchrl_bier.writers.BIERWriter (TensorDictReplayBuffer(storage=BIERStorage(...), "
                "writer=BIERWriter(), ...)) or build the buffer with "
                "torchrl_bier.BIERReplayBuffer(...)."
            )
        return super().set(cursor, data, set_cursor=False)

    # ----------------------------------------------------------------- writes
    def _sequential_plan(
        self,
        data: TensorDictBase,
        num_envs: int,
        steps: int,
        store: torch.Tensor | None,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, dict]:
        """``(keep, numbers, links, state)`` of B1's stride rule, no state changed."""
        shape = torch.Size([num_envs, steps])
        done = _row_flags(data, DONE_KEY, shape)
        traj_ids = data.get(TRAJ_ID_KEY, None)
        if traj_ids is not None:
            keys, ends, state = _collector_keys(traj_ids, shape), done, {}
        else:
            keys, ends, state = self._stream_keys(data, done, shape)
        keep, numbers, links, table, next_number = stride_keep_with_links(
            time_major(keys, steps).contiguous(),
            time_major(ends, steps).contiguous(),
            self._state.traj_table,
            stride=self.settings.stride,
            next_number=self._state.next_number,
            cursor=self._state.cursors[SEQUENTIAL],
            capacity=self._capacities[SEQUENTIAL],
            store=store,
        )
        state.update(traj_table=table, next_number=next_number)
        return keep, numbers, links, state

    def _stream_keys(
        self, data: TensorDictBase, done: torch.Tensor, shape: torch.Size
    ) -> tuple[torch.Tensor, torch.Tensor, dict]:
        """``(keys, ends, state)`` of the streams split after ``done`` and at ``"is_init"``."""
        num_envs = shape[0]
        starts = _row_flags(data, IS_INIT_KEY, shape).clone()
        env_keys, prev_done = self._state.env_keys, self._state.env_prev_done
        if env_keys is None:
            env_keys = torch.full((num_envs,), -1, dtype=torch.long)
            prev_done = torch.ones(num_envs, dtype=torch.bool)
        elif env_keys.numel() != num_envs:
            raise ValueError(
                f"BIERStorage counts the stride per environment: got {num_envs} environments "
                f"after {env_keys.numel()} in earlier batches. Keep the [num_envs, T] "
                f"layout or provide {TRAJ_ID_KEY!r} (TorchRL collectors do)."
            )
        starts[:, 0] |= prev_done
        starts[:, 1:] |= done[:, :-1]
        keys, last_keys, next_key = stream_trajectory_keys(
            starts, env_keys, self._state.next_key
        )
        # a trajectory also ends where the next one starts
        ends = done.clone()
        ends[:, :-1] |= starts[:, 1:]
        state = dict(
            env_keys=last_keys, env_prev_done=done[:, -1].clone(), next_key=next_key
        )
        return keys, ends, state

    def _rewards_time_major(
        self, data: TensorDictBase, num_envs: int, steps: int, required: bool
    ) -> torch.Tensor | None:
        """The batch's rewards as float64 in time-major order ``[T * E]`` (``None`` when absent)."""
        reward = data.get(self.reward_key, None)
        if reward is None:
            if required:
                raise ValueError(
                    f"BIERStorage's optimistic memory needs the reward at key {self.reward_key!r} "
                    f"(argument reward_key), which the data does not hold."
                )
            return None
        n = num_envs * steps
        if reward.numel() != n:
            raise ValueError(
                f"BIERStorage expects one scalar reward per row at {self.reward_key!r} ({n}), "
                f"got shape {tuple(reward.shape)}."
            )
        return time_major(reward, steps).to("cpu", torch.float64)

    def _optimistic_plan(self, rewards: torch.Tensor) -> tuple[torch.Tensor, dict]:
        """B2's running-mean rule over ``rewards`` (time order), without changing any state."""
        window = self.settings.reward_window
        history = self._state.reward_history
        if history is None:
            history = torch.zeros(window, dtype=torch.float64)
        seen = self._state.reward_seen
        out = outgoing_rewards(rewards, history, seen, window)
        admit, reward_sum = running_mean_admission(
            rewards,
            out,
            self._state.reward_sum,
            seen,
            window,
            self.settings.reward_tie_rtol,
        )
        return admit, {"rewards": rewards, "reward_sum": reward_sum, "history": history}

    def _commit_optimistic(self, plan: dict) -> None:
        """Writes the batch's rewards into B2's reward ring and moves the running sum on."""
        rewards, history = plan["rewards"], plan["history"]
        n, window, seen = (
            rewards.shape[0],
            self.settings.reward_window,
            self._state.reward_seen,
        )
        tail = min(n, window)
        start = (seen + n - tail) % window
        head = min(tail, window - start)
        history[start : start + head] = rewards[n - tail : n - tail + head]
        history[: tail - head] = rewards[n - tail + head :]
        state = self._state
        state.reward_history = history
        state.reward_sum = plan["reward_sum"]
        state.reward_seen = seen + n

    def _set_links(
        self, slots: torch.Tensor, numbers: torch.Tensor, links: torch.Tensor
    ) -> None:
        """Records the trajectory number and predecessor slot of the B1 rows just stored."""
        state = self._state
        if state.b1_number is None:
            cap1 = self._capacities[SEQUENTIAL]
            state.b1_number = torch.full((cap1,), -1, dtype=torch.long)
            state.b1_prev = torch.full((cap1,), -1, dtype=torch.long)
        kept = slots.numel()
        if kept:
            state.b1_number[slots] = numbers[numbers.numel() - kept :]
            state.b1_prev[slots] = links[links.numel() - kept :]

    def trajectory_links(self) -> tuple[torch.Tensor, torch.Tensor]:
        """``(numbers, previous)``, ``[cap1]`` int64: each B1 slot's trajectory number and the
        slot of its trajectory's previous stored row (``-1``: none, or not yet written).

        Examples:
            >>> import torch
            >>> from tensordict import TensorDict
            >>> from torchrl.data import TensorDictReplayBuffer
            >>> from torchrl_bier.storages import BIERStorage
            >>> from torchrl_bier.writers import BIERWriter
            >>> storage = BIERStorage(sequential_capacity=6, optimistic_capacity=1, stride=1)
            >>> rb = TensorDictReplayBuffer(storage=storage, writer=BIERWriter())
            >>> td = TensorDict({("next", "reward"): torch.zeros(2, 3, 1)}, [2, 3])  # two vehicles
            >>> _ = rb.extend(td)
            >>> numbers, previous = storage.trajectory_links()
            >>> # stored time-major: vehicle 0, 1 at t = 0, then t = 1...
            >>> numbers.tolist(), previous.tolist()
            ([0, 1, 0, 1, 0, 1], [-1, -1, 0, 1, 2, 3])
        """
        cap1 = self._capacities[SEQUENTIAL]
        if self._state.b1_number is None:
            empty = torch.full((cap1,), -1, dtype=torch.long)
            return empty, empty.clone()
        return self._state.b1_number, self._state.b1_prev

    def _assign(
        self, memory: int, mask_tm: torch.Tensor, tm_to_flat: torch.Tensor | None
    ):
        """``(sources, slots, segments)``: input row, physical row, contiguous runs filled."""
        cap = self._capacities[memory]
        pos = np.flatnonzero(mask_tm.numpy())
        k = pos.shape[0]
        if k > cap:  # only the newest ``cap`` rows survive this batch
            pos = pos[k - cap :]
        kept = pos.shape[0]
        cursors, lens = self._state.cursors, self._state.lens
        first = (cursors[memory] + k - kept) % cap
        offset = 0 if memory == SEQUENTIAL else self._capacities[SEQUENTIAL]
        head = min(kept, cap - first)
        slots = np.arange(offset + first, offset + first + kept)
        if head < kept:
            slots[head:] -= cap
        segments = [(offset + first, 0, head)]
        if head < kept:
            segments.append((offset, head, kept))
        cursors[memory] = (cursors[memory] + k) % cap
        lens[memory] = min(lens[memory] + k, cap)
        sources = pos if tm_to_flat is None else tm_to_flat[pos]
        return torch.from_numpy(sources), torch.from_numpy(slots), segments

    def _leaf_pairs(self, flat: TensorDictBase):
        """(storage leaf, input leaf) per key when the input matches the storage's
        schema, else None."""
        cached = self.__dict__.get("_dest_leaves")
        dest = cached[1] if cached is not None and cached[0] is self._storage else None
        if dest is None:
            dest = {
                key: value
                for key, value in self._storage.items(
                    include_nested=True, leaves_only=True
                )
                if key != "index"
            }
            if not all(isinstance(v, torch.Tensor) for v in dest.values()):
                return None
            self.__dict__["_dest_leaves"] = (self._storage, dest)
        keys = [
            key
            for key in flat.keys(include_nested=True, leaves_only=True)
            if key != "index"
        ]
        if len(keys) != len(dest):
            return None
        pairs = []
        for key in keys:
            target = dest.get(key)
            value = flat.get(key)
            if (
                target is None
                or not isinstance(value, torch.Tensor)
                or value.dtype != target.dtype
                or value.shape[1:] != target.shape[1:]
                or value.device != target.device
            ):
                return None
            pairs.append((target, value))
        return pairs

    def _write(self, flat: TensorDictBase, writes, sources, slots) -> None:
        """Copies the kept input rows into their physical rows (one pass per leaf and run)."""
        pairs = self._leaf_pairs(flat) if self.initialized else None
        if pairs is None:
            rows = (
                flat[sources.to(flat.device)]
                if flat.device is not None
                else flat[sources]
            )
            if "index" in rows.keys():
                rows = rows.exclude("index")
            super().set(slots, rows, set_cursor=False)
            self.__dict__.pop("_dest_leaves", None)
        else:
            for src, _, segments in writes:
                for first, begin, end in segments:
                    rows = src[begin:end].to(pairs[0][0].device)
                    for target, value in pairs:
                        torch.index_select(
                            value, 0, rows, out=target[first : first + end - begin]
                        )
            self._bump_mutation_revision()
        self._set_last_cursor(slots)

    def _finite_rewards(
        self, rewards: torch.Tensor, tm_to_flat, batch_shape: torch.Size
    ) -> torch.Tensor | None:
        """The mask of finite rewards (``None``: all are); raises for ``"raise"``."""
        finite_tm = torch.isfinite(rewards)
        if bool(finite_tm.all()):
            return None
        if self.settings.nonfinite_rewards == "raise":
            bad = np.flatnonzero(~finite_tm.numpy())
            rows = bad if tm_to_flat is None else tm_to_flat[bad]
            where = [
                tuple(int(i) for i in np.unravel_index(r, tuple(batch_shape) or (1,)))
                for r in rows[:5]
            ]
            raise ValueError(
                f"BIERStorage: non-finite reward at {self.reward_key!r} in "
                f"{len(rows)} row(s) of the "
                f"batch (first: {where}); nothing was stored. Pass "
                "nonfinite_rewards='drop' to drop "
                f"such rows from both memories and from B2's running mean."
            )
        return finite_tm

    def _optimistic_admit(
        self, rewards: torch.Tensor, finite: torch.Tensor | None
    ) -> tuple[torch.Tensor, dict]:
        """B2's plan; rows of non-finite reward are not admitted nor counted in the mean."""
        if finite is None:
            return self._optimistic_plan(rewards)
        admit_finite, b2_state = self._optimistic_plan(rewards[finite].contiguous())
        admit = torch.zeros(rewards.shape[0], dtype=torch.bool)
        admit[finite] = admit_finite
        return admit, b2_state

    def _plans(
        self, data: TensorDictBase, num_envs: int, steps: int, tm_to_flat, batch_shape
    ) -> dict:
        """Both memories' plans: every check and decision first, no state changed."""
        rewards = self._rewards_time_major(
            data, num_envs, steps, required=bool(self._capacities[OPTIMISTIC])
        )
        finite = None
        if rewards is not None:
            finite = self._finite_rewards(rewards, tm_to_flat, batch_shape)
        plans = {}
        if self._capacities[OPTIMISTIC]:
            plans[OPTIMISTIC] = self._optimistic_admit(rewards, finite)
        if self._capacities[SEQUENTIAL]:
            plans[SEQUENTIAL] = self._sequential_plan(data, num_envs, steps, finite)
        return plans

    def _commit(self, plans: dict, tm_to_flat) -> list:
        """Commits the plans' state and assigns the slots: one ``_assign`` tuple per memory."""
        writes = []
        if OPTIMISTIC in plans:
            admit, b2_state = plans[OPTIMISTIC]
            self._commit_optimistic(b2_state)
            writes.append(self._assign(OPTIMISTIC, admit, tm_to_flat))
        if SEQUENTIAL in plans:
            keep, numbers, links, b1_state = plans[SEQUENTIAL]
            self._state = dataclasses.replace(self._state, **b1_state)
            write = self._assign(SEQUENTIAL, keep, tm_to_flat)
            self._set_links(write[1], numbers, links)
            writes.append(write)
        return writes

    def write_transitions(self, data: TensorDictBase) -> torch.Tensor:
        """Applies both admission rules to a batch and writes the kept rows.

        Args:
            data: transitions with batch shape ``[]``, ``[N]`` or ``[*envs, T]``.

        Returns:
            The physical row of each input row, shaped like ``data.batch_size``:
            its B1 row when B1 keeps it, else its B2 row when B2 admits it, else ``-1``.
        """
        batch_shape = data.batch_size
        if len(batch_shape) == 0:
            data = data.unsqueeze(0)
        steps = data.batch_size[-1]
        n = data.batch_size.numel()
        if n == 0:
            raise RuntimeError("Expected at least one transition in extend.")
        num_envs = n // steps
        flat = data.reshape(-1) if data.ndim > 1 else data
        tm_to_flat = (
            None if num_envs == 1 else time_major(torch.arange(n), steps).numpy()
        )
        writes = self._commit(
            self._plans(data, num_envs, steps, tm_to_flat, batch_shape), tm_to_flat
        )
        sources = torch.cat([w[0] for w in writes]) if len(writes) > 1 else writes[0][0]
        slots = torch.cat([w[1] for w in writes]) if len(writes) > 1 else writes[0][1]
        index = torch.full((n,), -1, dtype=torch.long)
        # B1 written last: a row in both memories reports its B1 row
        index[sources] = slots
        if sources.numel():
            self._write(flat, writes, sources, slots)
        self._len = len(self)
        return index.reshape(batch_shape)

    def __repr__(self) -> str:
        return (
            f"BIERStorage(memories={self.memories!r}, "
            f"sequential={len(self.sequential)}/{self._capacities[0]}, "
            f"optimistic={len(self.optimistic)}/{self._capacities[1]}, "
            f"stride={self.settings.stride}, "
            f"reward_window={self.settings.reward_window}, reward_key={self.reward_key!r}, "
            f"nonfinite_rewards={self.settings.nonfinite_rewards!r}, device={self.device})"
        )
