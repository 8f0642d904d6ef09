"""A round-robin writer that stores a ``[*envs, T]`` batch as single transitions, step
``t`` of all environments before step ``t + 1`` (:guide:`docs/design-notes.md#writers-flat`)."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.data.replay_buffers.writers import TensorDictRoundRobinWriter

from torchrl_bier.storages.admission import time_major

__all__ = ["FlatteningWriter"]


class FlatteningWriter(TensorDictRoundRobinWriter):
    """Round-robin writer storing ``[*envs, T]`` input as time-ordered single transitions.

    ``extend`` returns the index shaped like the input; flat ``[N]`` input is written as
    :class:`~torchrl.data.TensorDictRoundRobinWriter` writes it.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
        >>> from torchrl_bier.writers import FlatteningWriter
        >>> rb = TensorDictReplayBuffer(storage=LazyTensorStorage(10), writer=FlatteningWriter())
        >>> rb.extend(TensorDict({"x": torch.arange(6).view(2, 3)}, [2, 3]))
        tensor([[0, 2, 4],
                [1, 3, 5]])
        >>> rb.storage[:]["x"]
        tensor([0, 3, 1, 4, 2, 5])
    """

    def extend(self, data: TensorDictBase) -> torch.Tensor:
        if data.ndim <= 1:
            return super().extend(data)
        shape = data.batch_size
        if shape.numel() == 0:
            raise RuntimeError("Expected at least one element in extend.")
        steps = shape[-1]
        # written time-major by TensorDictRoundRobinWriter.extend
        index = super().extend(time_major(data, steps))
        return index.reshape(steps, -1).t().reshape(shape)
