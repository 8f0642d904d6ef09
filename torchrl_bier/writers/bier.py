"""The writer of :class:`~torchrl_bier.storages.BIERStorage`: the storage's admission
rules place the rows (:guide:`docs/design-notes.md#storages-bier`).

Examples:
    >>> import torch
    >>> from tensordict import TensorDict
    >>> from torchrl.data import TensorDictReplayBuffer
    >>> from torchrl_bier.storages import BIERStorage
    >>> from torchrl_bier.writers import BIERWriter
    >>> rb = TensorDictReplayBuffer(storage=BIERStorage(sequential_capacity=10,
    ...     optimistic_capacity=4), writer=BIERWriter())
    >>> rb.extend(TensorDict({("next", "reward"): torch.tensor([[3.0], [1.0], [2.0], [4.0]])}, [4]))
    tensor([ 0, -1,  1, 12])
"""

from __future__ import annotations

from typing import Any

import torch
from tensordict import TensorDictBase
from torchrl.data.replay_buffers.writers import Writer

from torchrl_bier.storages.state_file import JsonStateFile

__all__ = ["BIERWriter"]


class BIERWriter(JsonStateFile, Writer):
    """Writes transitions into a :class:`~torchrl_bier.storages.BIERStorage`.

    The writer only counts the transitions it received (``rb.write_count``, which
    TorchRL collectors read for ``init_random_frames``); cursors and admission
    state live in the storage (and so in its ``state_dict`` / ``dumps``).

    Examples:
        >>> from torchrl.data import TensorDictReplayBuffer
        >>> from torchrl_bier.storages import BIERStorage
        >>> from torchrl_bier.writers import BIERWriter
        >>> rb = TensorDictReplayBuffer(storage=BIERStorage(), writer=BIERWriter())
        >>> rb.writer.state_dict()
        {'_write_count': 0}
    """

    state_file = "metadata.json"  # of dumps / loads (TorchRL's writers' name)

    def __init__(self, compilable: bool = False) -> None:
        super().__init__(compilable=compilable)
        self._write_count = 0

    def register_storage(self, storage) -> None:
        from torchrl_bier.storages.bier import BIERStorage

        if not isinstance(storage, BIERStorage):
            raise ValueError(
                f"BIERWriter writes a BIERStorage, got storage of type {type(storage).__name__}."
            )
        super().register_storage(storage)

    def add(self, data: TensorDictBase) -> torch.Tensor:
        return self.extend(data.unsqueeze(0))[0]

    def extend(self, data: TensorDictBase) -> torch.Tensor:
        if not isinstance(data, TensorDictBase):
            raise ValueError(
                f"BIERWriter writes TensorDicts, got {type(data).__name__}."
            )
        index = self._storage.write_transitions(data)
        self._write_count += index.numel()
        for ent in self._storage._attached_entities_iter():
            ent.mark_update(index)
        return index

    def _empty(self, empty_write_count: bool = True) -> None:
        if empty_write_count:
            self._write_count = 0

    def state_dict(self) -> dict[str, Any]:
        return {"_write_count": self._write_count}

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        self._write_count = int(state_dict["_write_count"])

    def __repr__(self) -> str:
        return f"BIERWriter(write_count={self._write_count})"
