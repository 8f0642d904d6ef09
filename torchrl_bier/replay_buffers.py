"""Ready-made replay buffers: BIER (and its ablations), CER, uniform and PER.

Every constructor returns a :class:`~torchrl.data.TensorDictReplayBuffer` (BIER's and
CER's are subclasses of it) that accepts ``rb.extend(collector_output)`` (flat ``[N]``
or ``[num_envs, T]``) and whose ``rb.sample()`` is a flat ``[batch_size]`` TensorDict
usable by TorchRL's SAC and TD3 losses. Only BIER's batches carry ``"memory"``.

Examples:
    >>> import torch
    >>> from tensordict import TensorDict
    >>> from torchrl_bier.replay_buffers import make_replay_buffer
    >>> data = TensorDict({"observation": torch.randn(2, 100, 3), ("next",
    ...     "reward"): torch.randn(2, 100, 1)}, [2, 100])
    >>> for kind in ("bier", "b1", "b2", "cer", "uniform", "per"):
    ...     rb = make_replay_buffer(kind, capacity=1000, batch_size=16)
    ...     _ = rb.extend(data)
    ...     print(kind, rb.sample()["observation"].shape, "memory" in rb.sample().keys())
    bier torch.Size([16, 3]) True
    b1 torch.Size([16, 3]) True
    b2 torch.Size([16, 3]) True
    cer torch.Size([16, 3]) False
    uniform torch.Size([16, 3]) False
    per torch.Size([16, 3]) False
"""

from __future__ import annotations

import dataclasses
from typing import Any

import torch
from torchrl.data import LazyTensorStorage, RandomSampler, TensorDictReplayBuffer

from torchrl_bier.checks import check_int, check_number
from torchrl_bier.samplers import BIERSampler, CombinedSampler
from torchrl_bier.samplers.prioritized import TensorStatePrioritizedSampler
from torchrl_bier.sharing import ProcessOwnedBuffer
from torchrl_bier.storages import BIERStorage
from torchrl_bier.storages.defaults import (
    BIER_DEFAULTS,
    BIER_SETTINGS,
    REWARD_KEY,
    BIERSettings,
)
from torchrl_bier.writers import BIERWriter, FlatteningWriter

__all__ = [
    "BIERReplayBuffer",
    "CERReplayBuffer",
    "TensorStatePrioritizedSampler",  # defined in torchrl_bier.samplers.prioritized
    "make_replay_buffer",
    "REPLAY_BUFFER_KINDS",
]

#: The kinds :func:`make_replay_buffer` builds.
REPLAY_BUFFER_KINDS = ("bier", "b1", "b2", "cer", "uniform", "per")


def _bier_settings(
    settings: BIERSettings | None, overrides: dict[str, Any]
) -> BIERSettings:
    if settings is None:
        settings = BIER_SETTINGS
    elif not isinstance(settings, BIERSettings):
        raise TypeError(
            f"settings must be a BIERSettings, got {type(settings).__name__}."
        )
    unknown = sorted(set(overrides) - set(BIERSettings.__dataclass_fields__))
    if unknown:
        raise TypeError(
            f"BIERReplayBuffer got unexpected keyword argument(s) {unknown}; BIER's settings are "
            f"{sorted(BIERSettings.__dataclass_fields__)}."
        )
    return dataclasses.replace(settings, **overrides) if overrides else settings


class BIERReplayBuffer(ProcessOwnedBuffer, TensorDictReplayBuffer):
    """A BIER replay buffer with the paper's defaults (a ``TensorDictReplayBuffer``).

    Storage :class:`~torchrl_bier.storages.BIERStorage`, sampler
    :class:`~torchrl_bier.samplers.BIERSampler`, writer
    :class:`~torchrl_bier.writers.BIERWriter`. ``rb.extend`` takes flat ``[N]`` or
    ``[num_envs, T]`` data; ``rb.sample()`` is a flat ``[batch_size]`` TensorDict whose
    ``"memory"`` (0 = B1, 1 = B2) tells where each row came from.

    Keyword Args:
        sequential_capacity (int): B1's capacity. Defaults to 1,000,000.
        memories (str): ``"both"`` (default), ``"sequential"`` (B1 only), ``"optimistic"``.
        settings (BIERSettings, optional): every storage and sampler setting (the paper's).
        reward_key (NestedKey): the reward B2 reads. Defaults to ``("next", "reward")``.
        batch_size (int): default ``rb.sample()`` size. Defaults to 256.
        generator, device: the buffer's ``torch.Generator`` (optional); storage device.
        **overrides: ``BIERSettings`` fields (``recency=``, ``sequence_length=``, ...)
            applied on top of ``settings``.

    Raises:
        TypeError: ``settings`` is not a ``BIERSettings``, or an unknown override.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl_bier.replay_buffers import BIERReplayBuffer
        >>> rb = BIERReplayBuffer(sequential_capacity=10_000, batch_size=64)
        >>> _ = rb.extend(TensorDict({("next", "reward"): torch.randn(500, 1)}, [500]))
        >>> rb.sample()["memory"].bincount().tolist(), rb.settings.recency
        ([32, 32], 'sequences')
    """

    def __init__(
        self,
        *,
        sequential_capacity: int = BIER_DEFAULTS.sequential_capacity,
        memories: str = "both",
        settings: BIERSettings | None = None,
        reward_key=REWARD_KEY,
        batch_size: int = BIER_DEFAULTS.batch_size,
        generator: torch.Generator | None = None,
        device: torch.device | str = "cpu",
        **overrides: Any,
    ) -> None:
        batch_size = check_int("batch_size", batch_size, minimum=1)
        settings = _bier_settings(settings, overrides)
        storage = BIERStorage(
            sequential_capacity=sequential_capacity,
            memories=memories,
            reward_key=reward_key,
            device=device,
            **settings.storage_kwargs(),
        )
        sampler = BIERSampler(**settings.sampler_kwargs())
        super().__init__(
            storage=storage,
            sampler=sampler,
            writer=BIERWriter(),
            batch_size=batch_size,
            generator=generator,
        )
        self.settings = settings


class CERReplayBuffer(ProcessOwnedBuffer, TensorDictReplayBuffer):
    """A Combined Experience Replay buffer (Zhang & Sutton 2017), the paper's baseline.

    A :class:`~torchrl.data.TensorDictReplayBuffer` over a
    :class:`~torchrl.data.LazyTensorStorage` with a
    :class:`~torchrl_bier.samplers.CombinedSampler` (the samples after an ``extend``
    take the new steps in time order) and a
    :class:`~torchrl_bier.writers.FlatteningWriter`.

    Keyword Args:
        capacity (int): rows kept (FIFO). Defaults to 1,000,000.
        batch_size (int): default ``rb.sample()`` size. Defaults to 256.
        generator (torch.Generator, optional): the buffer's random generator.
        device: storage device. Defaults to ``"cpu"``.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl_bier.replay_buffers import CERReplayBuffer
        >>> rb = CERReplayBuffer(capacity=1000, batch_size=8)
        >>> _ = rb.extend(TensorDict({"x": torch.arange(300)}, [300]))
        >>> rb.sampler.set_period(300)  # 300 updates follow: update t holds transition t
        >>> [bool((rb.sample()["x"] == t).any()) for t in range(3)]
        [True, True, True]
    """

    def __init__(
        self,
        *,
        capacity: int = BIER_DEFAULTS.cer_capacity,
        batch_size: int = BIER_DEFAULTS.batch_size,
        generator: torch.Generator | None = None,
        device: torch.device | str = "cpu",
    ) -> None:
        capacity = check_int("capacity", capacity, minimum=1)
        batch_size = check_int("batch_size", batch_size, minimum=1)
        super().__init__(
            storage=LazyTensorStorage(capacity, device=device),
            sampler=CombinedSampler(),
            writer=FlatteningWriter(),
            batch_size=batch_size,
            generator=generator,
        )


def make_replay_buffer(
    kind: str,
    *,
    capacity: int = BIER_DEFAULTS.sequential_capacity,
    batch_size: int = BIER_DEFAULTS.batch_size,
    generator: torch.Generator | None = None,
    device: torch.device | str = "cpu",
    **kwargs: Any,
) -> TensorDictReplayBuffer:
    """The replay buffer of an experiment, by name.

    Args:
        kind (str): ``"bier"`` (B1 + B2), ``"b1"`` (B1 only), ``"b2"`` (B2 only),
            ``"cer"``, ``"uniform"`` (TorchRL's ``LazyTensorStorage`` +
            ``RandomSampler``) or ``"per"`` (TorchRL's ``PrioritizedSampler``, alpha
            0.6, beta 0.4, priority key ``"td_error"``, as
            :class:`TensorStatePrioritizedSampler` so that its state dict holds tensors
            only).

    Keyword Args:
        capacity (int): B1's capacity for the BIER kinds, the buffer's otherwise
            (B2's is ``optimistic_capacity``, default 10,000). Defaults to 1,000,000.
        batch_size (int): default ``rb.sample()`` size. Defaults to 256.
        generator (torch.Generator, optional): the buffer's random generator.
        device: storage device. Defaults to ``"cpu"``.
        **kwargs: passed to :func:`BIERReplayBuffer` for the BIER kinds; ``alpha``,
            ``beta`` for ``"per"``.

    Raises:
        ValueError: an unknown ``kind``, or extra ``kwargs`` for a kind that takes none.

    Examples:
        >>> from torchrl_bier.replay_buffers import make_replay_buffer
        >>> rb = make_replay_buffer("per", capacity=100, batch_size=4)
        >>> type(rb.sampler).__name__, rb.priority_key
        ('TensorStatePrioritizedSampler', 'td_error')
    """
    if kind not in REPLAY_BUFFER_KINDS:
        raise ValueError(f"kind must be one of {REPLAY_BUFFER_KINDS}, got {kind!r}.")
    capacity = check_int("capacity", capacity, minimum=1)
    batch_size = check_int("batch_size", batch_size, minimum=1)
    if kind in ("bier", "b1", "b2"):
        memories = {"bier": "both", "b1": "sequential", "b2": "optimistic"}[kind]
        return BIERReplayBuffer(
            sequential_capacity=capacity,
            memories=memories,
            batch_size=batch_size,
            generator=generator,
            device=device,
            **kwargs,
        )
    if kind == "cer":
        if kwargs:
            raise ValueError(
                f"make_replay_buffer('cer') takes no extra arguments, got {sorted(kwargs)}."
            )
        return CERReplayBuffer(
            capacity=capacity, batch_size=batch_size, generator=generator, device=device
        )
    storage = LazyTensorStorage(capacity, device=device)
    if kind == "uniform":
        if kwargs:
            raise ValueError(
                f"make_replay_buffer('uniform') takes no extra arguments, got {sorted(kwargs)}."
            )
        return TensorDictReplayBuffer(
            storage=storage,
            sampler=RandomSampler(),
            writer=FlatteningWriter(),
            batch_size=batch_size,
            generator=generator,
        )
    alpha = kwargs.pop("alpha", BIER_DEFAULTS.per_alpha)
    beta = kwargs.pop("beta", BIER_DEFAULTS.per_beta)
    if kwargs:
        raise ValueError(
            f"make_replay_buffer('per') takes alpha and beta, got {sorted(kwargs)}."
        )
    alpha = check_number("alpha", alpha, low=0.0)
    beta = check_number("beta", beta, low=0.0)
    return TensorDictReplayBuffer(
        storage=storage,
        sampler=TensorStatePrioritizedSampler(capacity, alpha=alpha, beta=beta),
        writer=FlatteningWriter(),
        batch_size=batch_size,
        generator=generator,
        priority_key=BIER_DEFAULTS.per_priority_key,
    )
