"""What a training loop tells its replay buffer: three hooks (:class:`TrainerHooks`),
implemented by BIER's and CER's buffers, and one adapter for any other TorchRL buffer
(:class:`TorchRLBufferHooks`); :guide:`docs/design-notes.md#trainer-hooks`."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from tensordict import TensorDictBase
from torchrl.data import PrioritizedSampler

__all__ = ["TrainerHooks", "TorchRLBufferHooks", "trainer_hooks"]


@runtime_checkable
class TrainerHooks(Protocol):
    """The three things a training loop tells its buffer
    (:guide:`docs/design-notes.md#trainer-hooks`)."""

    def on_collected(self, *, steps: int, updates: int) -> None:
        """``steps`` new steps were extended; ``updates`` samples follow (0: none)."""

    def on_episodes_dropped(self) -> None:
        """The episodes in flight were dropped; the next rows start new ones."""

    def on_learned(self, batch: TensorDictBase) -> None:
        """An update learned from ``batch`` (a sample of this buffer)."""


class TorchRLBufferHooks:
    """The hooks of a TorchRL buffer that has none: PER's priorities, else nothing.

    Args:
        buffer: a TorchRL replay buffer; with a
            :class:`~torchrl.data.PrioritizedSampler`, :meth:`on_learned` writes the
            batch's priorities (``buffer.update_tensordict_priority``).

    Examples:
        >>> from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
        >>> from torchrl_bier.trainer_hooks import TorchRLBufferHooks
        >>> hooks = TorchRLBufferHooks(TensorDictReplayBuffer(storage=LazyTensorStorage(10)))
        >>> hooks.on_collected(steps=10, updates=3)  # nothing to do for a uniform buffer
    """

    def __init__(self, buffer) -> None:
        self.buffer = buffer
        self._prioritized = isinstance(buffer.sampler, PrioritizedSampler)

    def on_collected(self, *, steps: int, updates: int) -> None:
        return None

    def on_episodes_dropped(self) -> None:
        return None

    def on_learned(self, batch: TensorDictBase) -> None:
        if self._prioritized:
            self.buffer.update_tensordict_priority(batch)


def trainer_hooks(buffer) -> TrainerHooks:
    """``buffer`` itself when it implements :class:`TrainerHooks`, else its adapter.

    Args:
        buffer: a replay buffer.

    Returns:
        The hooks a training loop calls.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl_bier.replay_buffers import make_replay_buffer
        >>> from torchrl_bier.trainer_hooks import trainer_hooks
        >>> for kind in ("bier", "cer", "per"):
        ...     rb = make_replay_buffer(kind, capacity=1000, batch_size=8)
        ...     hooks = trainer_hooks(rb)
        ...     data = TensorDict({"obs": torch.randn(2, 50, 3),
        ...         ("next", "reward"): torch.randn(2, 50, 1)}, [2, 50])
        ...     _ = rb.extend(data)
        ...     hooks.on_collected(steps=data.numel(), updates=4)
        ...     for _ in range(4):
        ...         batch = rb.sample()
        ...         batch["td_error"] = batch["obs"].abs().sum(-1)  # the loss's, for PER
        ...         hooks.on_learned(batch)
        ...     hooks.on_episodes_dropped()
        ...     print(kind, type(hooks).__name__)
        bier BIERReplayBuffer
        cer CERReplayBuffer
        per TorchRLBufferHooks
    """
    if isinstance(buffer, TrainerHooks):
        return buffer
    return TorchRLBufferHooks(buffer)
