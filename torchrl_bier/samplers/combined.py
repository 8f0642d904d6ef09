"""Combined Experience Replay (Zhang & Sutton 2017), the paper's baseline.

:class:`CombinedSampler` draws a uniform batch and puts the newest transition
in it, replacing a uniformly chosen slot so the batch size is unchanged. With
several environments collected together (``[num_envs, T]`` input, written by
:class:`~torchrl_bier.writers.FlatteningWriter`), the newest transition of each
environment is in every batch. A flat ``[N]`` batch is one stream: its last row
is the newest.

Examples:
    >>> import torch
    >>> from tensordict import TensorDict
    >>> from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
    >>> from torchrl_bier.samplers import CombinedSampler
    >>> from torchrl_bier.writers import FlatteningWriter
    >>> rb = TensorDictReplayBuffer(
    ...     storage=LazyTensorStorage(1000), sampler=CombinedSampler(), writer=FlatteningWriter(), batch_size=32
    ... )
    >>> _ = rb.extend(TensorDict({"x": torch.arange(200).view(2, 100)}, [2, 100]))
    >>> x = rb.sample()["x"]
    >>> bool((x == 99).any()) and bool((x == 199).any()), x.shape
    (True, torch.Size([32]))
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from torchrl.data.replay_buffers.samplers import Sampler

__all__ = ["CombinedSampler"]


class CombinedSampler(Sampler):
    """Uniform sampling with the newest transition(s) always in the batch (CER).

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
        >>> from torchrl_bier.samplers import CombinedSampler
        >>> rb = TensorDictReplayBuffer(storage=LazyTensorStorage(100), sampler=CombinedSampler(), batch_size=4)
        >>> _ = rb.extend(TensorDict({"x": torch.arange(50)}, [50]))
        >>> rb.sampler.newest
        tensor([49])
    """

    requires_shared_state = True

    def __init__(self) -> None:
        self._newest = torch.zeros(0, dtype=torch.long)

    @property
    def newest(self) -> torch.Tensor:
        """Storage rows that every batch contains (one per environment)."""
        return self._newest

    def extend(self, index) -> None:
        if isinstance(index, tuple):
            raise ValueError("CombinedSampler works on one-dimensional storages (ndim=1).")
        index = torch.as_tensor(index, dtype=torch.long)
        newest = index[..., -1].reshape(-1) if index.ndim >= 2 else index.reshape(-1)[-1:]
        self._newest = newest[newest >= 0].clone()

    def add(self, index) -> None:
        self._newest = torch.as_tensor(index, dtype=torch.long).reshape(-1)[-1:].clone()

    def sample(self, storage, batch_size: int) -> tuple[torch.Tensor, dict]:
        if isinstance(batch_size, bool) or not isinstance(batch_size, int) or batch_size < 1:
            raise ValueError(f"batch_size must be an integer >= 1, got {batch_size!r}.")
        if storage.ndim != 1:
            raise ValueError("CombinedSampler works on one-dimensional storages (ndim=1).")
        n = len(storage)
        if n == 0:
            raise RuntimeError("Cannot sample from an empty storage: extend it first.")
        index = torch.randint(n, (batch_size,), generator=self._rng)
        newest = self._newest[self._newest < n]
        k = min(newest.numel(), batch_size)
        if k:
            slots = torch.randperm(batch_size, generator=self._rng)[:k]
            index[slots] = newest[newest.numel() - k :]
        return index, {}

    def state_dict(self) -> dict[str, Any]:
        return {"newest": self._newest.clone()}

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        self._newest = torch.as_tensor(state_dict["newest"], dtype=torch.long).clone()

    def _empty(self) -> None:
        self._newest = torch.zeros(0, dtype=torch.long)

    def dumps(self, path) -> None:
        path = Path(path)
        path.mkdir(exist_ok=True)
        torch.save(self.state_dict(), path / "combined_sampler.pt")

    def loads(self, path) -> None:
        self.load_state_dict(torch.load(Path(path) / "combined_sampler.pt", weights_only=False))

    def __repr__(self) -> str:
        return f"CombinedSampler(newest={self._newest.tolist()})"
