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
from typing import Any, ClassVar

import torch
from torchrl.data import (
    FlatStorageCheckpointer,
    LazyTensorStorage,
    RandomSampler,
    StorageCheckpointerBase,
    TensorDictReplayBuffer,
    Transition,
)

from torchrl_bier.checks import check_int, check_number
from torchrl_bier.prefetch import PrefetchedSampling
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
    "settings_keywords",
    "TORCHRL_KEYWORDS",
]

#: BIER's kinds of :func:`make_replay_buffer`, and the memories each keeps.
_BIER_MEMORIES = {"bier": "both", "b1": "sequential", "b2": "optimistic"}
#: The kinds :func:`make_replay_buffer` builds.
REPLAY_BUFFER_KINDS = (*_BIER_MEMORIES, "cer", "uniform", "per")


#: How the buffers treat each keyword of TorchRL's ``ReplayBuffer`` and
#: ``TensorDictReplayBuffer`` constructors: ``"built"`` (refused, ``TypeError``), ``"own"``
#: (handled by the class), ``"checked"`` (refused with a ``ValueError`` where the buffer's
#: semantics rule it out), ``"passed"`` (:guide:`docs/design-notes.md#replay-buffers`).
TORCHRL_KEYWORDS: dict[str, str] = {
    "storage": "built",
    "sampler": "built",
    "writer": "built",
    "batch_size": "own",
    "generator": "own",
    "prefetch": "own",
    "compilable": "own",
    "checkpointer": "checked",
    "dim_extend": "checked",
    "sample_unit": "checked",
    "consume_after_n_samples": "checked",
    "collate_fn": "passed",
    "pin_memory": "passed",
    "transform": "passed",
    "transform_factory": "passed",
    "priority_key": "passed",
    "shared": "passed",
    "delayed_init": "passed",
    "service_backend": "passed",
    "service_backend_options": "passed",
    "transport": "passed",
    "transport_options": "passed",
}
_BUILT = {key for key, how in TORCHRL_KEYWORDS.items() if how == "built"}


@dataclasses.dataclass(frozen=True)
class _Layout:
    """How a buffer lays its rows out, and so which TorchRL keywords its semantics rule
    out: the text of its refusals (:guide:`docs/design-notes.md#replay-buffers`).

    ``holds`` says how the storage keeps the rows, ``pieces`` are the classes of the
    storage, sampler and writer the buffer builds (``None``: they vary), ``runs`` ends the
    ``sample_unit`` message and ``keeps`` says which rule decides the rows that stay.
    """

    holds: str
    pieces: tuple[type, type, type] | None
    runs: str
    keeps: str

    def torchrl_kwargs(
        self,
        name: str,
        kwargs: dict[str, Any],
        *,
        batch_size,
        generator,
        accepts: str,
    ) -> dict[str, Any]:
        """Checks the TorchRL keywords of a constructor; returns what
        TensorDictReplayBuffer gets.

        ``name`` is the constructor's name in the messages, ``accepts`` its own keywords
        for the unknown-keyword message.
        """
        self._refuse_unknown(name, kwargs, accepts)
        out = dict(kwargs)
        if batch_size is not None:
            batch_size = check_int("batch_size", batch_size, minimum=1)
        self._refuse_layout_keywords(name, kwargs)
        self._refuse_consuming(name, kwargs)
        out["batch_size"] = batch_size
        out["generator"] = generator
        if "checkpointer" in out:
            out["checkpointer"] = self._checked_checkpointer(name, out["checkpointer"])
        return out

    def _refuse_unknown(self, name: str, kwargs: dict[str, Any], accepts: str) -> None:
        unknown = sorted(set(kwargs) - set(TORCHRL_KEYWORDS))
        if unknown:
            raise TypeError(
                f"{name} got unexpected keyword argument(s) {unknown}; it takes {accepts} "
                f"and TorchRL's replay-buffer keywords "
                f"{sorted(set(TORCHRL_KEYWORDS) - _BUILT)}."
            )
        built = sorted(set(kwargs) & _BUILT)
        if built:
            if self.pieces:
                names = dict(
                    zip(("storage", "sampler", "writer"), self.pieces, strict=True)
                )
                what = ", ".join(f"{key}={names[key].__name__}" for key in built)
            else:
                what = ", ".join(built)
            raise TypeError(
                f"{name} builds its own {' and '.join(built)} ({what}), so it takes no "
                f"{built[0]}= argument. To combine other pieces, build "
                "torchrl.data.TensorDictReplayBuffer(storage=..., sampler=..., writer=...) "
                "from torchrl_bier's storages, samplers and writers."
            )

    def _refuse_layout_keywords(self, name: str, kwargs: dict[str, Any]) -> None:
        """Refuses ``dim_extend > 0`` and sample units that read storage neighbours."""
        if kwargs.get("dim_extend") not in (None, 0):
            raise ValueError(
                f"{name} got dim_extend={kwargs['dim_extend']!r}: it stores single "
                "transitions in a flat storage and reads the time steps along the last "
                "dimension of a [num_envs, T] batch (dim_extend=0); dim_extend > 0 would "
                "transpose the batch and swap its time steps and environments."
            )
        sample_unit = kwargs.get("sample_unit")
        if sample_unit is not None and type(sample_unit) is not Transition:
            raise ValueError(
                f"{name} got sample_unit={type(sample_unit).__name__}(...): TorchRL's "
                "sample units expand each drawn row into the rows next to it in the "
                f"storage, taken for one trajectory, and {self.holds}. Pass None or "
                f"Transition() (one row per draw){self.runs}"
            )

    def _refuse_consuming(self, name: str, kwargs: dict[str, Any]) -> None:
        if kwargs.get("consume_after_n_samples") is not None:
            raise ValueError(
                f"{name} got consume_after_n_samples="
                f"{kwargs['consume_after_n_samples']!r}: TorchRL consumes sampled rows "
                "only through its RandomSampler or ConsumingSampler, and a row removed "
                f"after n draws would leave the buffer's own rules {self.keeps}"
            )

    def _checked_checkpointer(self, name: str, checkpointer):
        if checkpointer is None:
            return None
        if not isinstance(checkpointer, StorageCheckpointerBase) and callable(
            checkpointer
        ):
            # TorchRL documents factories; its setter stores them
            checkpointer = checkpointer()
        if not isinstance(checkpointer, StorageCheckpointerBase):
            raise TypeError(
                f"{name}: checkpointer must be a TorchRL StorageCheckpointerBase (or a "
                f"callable returning one), got {type(checkpointer).__name__}."
            )
        if isinstance(checkpointer, FlatStorageCheckpointer):
            raise ValueError(
                f"{name} got checkpointer={type(checkpointer).__name__}(): TorchRL's "
                "FlatStorageCheckpointer and its subclasses (NestedStorageCheckpointer, "
                "H5StorageCheckpointer) save a row's ('next', ...) entries as the next "
                "row's, which holds only for rows stored one trajectory after the other; "
                f"{self.holds}, so the loaded rows would differ. Pass None (TorchRL's "
                "TensorStorageCheckpointer, which saves the rows as they are) or another "
                "checkpointer."
            )
        return checkpointer


#: CER's storage order, which the uniform and PER buffers share (FlatteningWriter).
_TIME_MAJOR = (
    "CER's storage holds a [num_envs, T] batch time-major, the environments interleaved"
)
#: The layout of ``make_replay_buffer("uniform")`` and ``("per")``: TorchRL's buffer.
_STOCK_LAYOUT = _Layout(
    holds=_TIME_MAJOR,
    pieces=None,
    runs=".",
    keeps=f"({FlatteningWriter.__name__} places every batch time-major, whatever was "
    "consumed).",
)


def _bier_settings(
    settings: BIERSettings | None, overrides: dict[str, Any]
) -> BIERSettings:
    if settings is None:
        settings = BIER_SETTINGS
    elif not isinstance(settings, BIERSettings):
        raise TypeError(
            f"settings must be a BIERSettings, got {type(settings).__name__}."
        )
    return dataclasses.replace(settings, **overrides) if overrides else settings


def _prefetch_needs_batch_size(name: str, prefetch, batch_size) -> None:
    if prefetch and batch_size is None:
        raise ValueError(
            f"{name} got prefetch={prefetch} and batch_size=None: batches drawn ahead need "
            "their size in advance; pass batch_size=."
        )


class _PeriodHooks:
    """:class:`~torchrl_bier.trainer_hooks.TrainerHooks` of a buffer whose sampler
    takes the period ``K`` (``sampler.set_period``)."""

    def on_collected(self, *, steps: int, updates: int) -> None:
        if updates:
            self.sampler.set_period(updates)

    def on_episodes_dropped(self) -> None:
        return None

    def on_learned(self, batch) -> None:
        return None


class _BuiltBuffer(
    _PeriodHooks, ProcessOwnedBuffer, PrefetchedSampling, TensorDictReplayBuffer
):
    """The base of BIER's and CER's buffers: a ``TensorDictReplayBuffer`` that builds its
    own storage, sampler and writer, shares (:mod:`torchrl_bier.sharing`) and prefetches
    (:mod:`torchrl_bier.prefetch`).

    A subclass sets :attr:`_layout` and :attr:`_accepts`, checks its own arguments in
    :meth:`_own_arguments` and builds its ``(storage, sampler, writer)`` in
    ``_build_pieces(*, device, compilable, **own)``; its
    ``__init__`` hands everything to this one, which checks in one order: TorchRL's
    keywords, the subclass's own arguments, ``prefetch``, then builds.
    """

    #: How the storage lays the rows out (the text of the refused keywords).
    _layout: ClassVar[_Layout]
    #: The constructor's own keywords, for the unknown-keyword message.
    _accepts: ClassVar[str]

    def __init__(
        self,
        *,
        batch_size: int | None,
        generator: torch.Generator | None,
        device: torch.device | str,
        prefetch: int | None,
        kwargs: dict[str, Any],
        own: dict[str, Any],
    ) -> None:
        name = type(self).__name__
        torchrl_kwargs = self._layout.torchrl_kwargs(
            name,
            kwargs,
            batch_size=batch_size,
            generator=generator,
            accepts=self._accepts,
        )
        own = self._own_arguments(**own)
        self._setup_prefetch(prefetch)
        _prefetch_needs_batch_size(name, prefetch, batch_size)
        compilable = bool(torchrl_kwargs.get("compilable"))
        storage, sampler, writer = self._build_pieces(
            device=device, compilable=compilable, **own
        )
        super().__init__(
            storage=storage, sampler=sampler, writer=writer, **torchrl_kwargs
        )

    def _own_arguments(self, **own: Any) -> dict[str, Any]:
        """Checks the subclass's own arguments; returns those of :meth:`_build_pieces`."""
        return own

    def __repr__(self) -> str:
        """The pieces (once initialized), then the sampling settings."""
        if self.initialized:
            fields = [
                f"storage={self.storage}",
                f"sampler={self.sampler}",
                f"writer={self.writer}",
            ]
            if len(self.transform):
                fields.append(f"transform={self.transform}")
        else:  # delayed_init: the pieces are built at the first use
            fields = ["storage=None", "sampler=None", "writer=None"]
        fields += [
            f"batch_size={self.batch_size}",
            f"prefetch={self.prefetch}",
            f"shared={self.shared}",
        ]
        body = ",\n".join("    " + field.replace("\n", "\n    ") for field in fields)
        return f"{type(self).__name__}(\n{body})"


_SETTINGS_FIELDS = BIERSettings.__dataclass_fields__


class BIERReplayBuffer(_BuiltBuffer):
    """A BIER replay buffer with the paper's defaults (a ``TensorDictReplayBuffer``).

    Its pieces are :class:`~torchrl_bier.storages.BIERStorage`,
    :class:`~torchrl_bier.samplers.BIERSampler` and
    :class:`~torchrl_bier.writers.BIERWriter`; a sample's ``"memory"`` is 0 (B1) or 1 (B2).

    Keyword Args:
        sequential_capacity (int): B1's capacity. Defaults to 1,000,000.
        memories (str): ``"both"`` (default), ``"sequential"`` (B1 only), ``"optimistic"``.
        settings (BIERSettings, optional): every storage and sampler setting (the paper's).
        reward_key (NestedKey): the reward B2 reads. Defaults to ``("next", "reward")``.
        batch_size (int, optional): default ``rb.sample()`` size (``None``: give it to
            ``sample``). Defaults to 256.
        generator, device: the buffer's ``torch.Generator`` (optional); storage device.
        prefetch (int, optional): batches drawn ahead in a background thread, dropped
            at every write (:mod:`torchrl_bier.prefetch`).
        **kwargs: ``BIERSettings`` fields (``recency=``, ...) applied on top of
            ``settings``, and TorchRL's ``TensorDictReplayBuffer`` keywords
            (:data:`TORCHRL_KEYWORDS`; B2 compares the reward as stored, after a
            ``transform``'s inverse).

    Raises:
        TypeError: ``settings`` is not a ``BIERSettings``, an unknown keyword, or
            ``storage`` / ``sampler`` / ``writer`` (the class builds them).
        ValueError: a setting out of range, or a TorchRL keyword whose value BIER's
            semantics rule out (``dim_extend > 0``, a ``sample_unit`` other than
            ``Transition()``, ``consume_after_n_samples``, ``FlatStorageCheckpointer``).

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl_bier.replay_buffers import BIERReplayBuffer
        >>> rb = BIERReplayBuffer(sequential_capacity=10_000, batch_size=64, prefetch=2)
        >>> _ = rb.extend(TensorDict({("next", "reward"): torch.randn(500, 1)}, [500]))
        >>> rb.sample()["memory"].bincount().tolist(), rb.settings.recency
        ([32, 32], 'sequences')
    """

    _layout = _Layout(
        holds="BIER's storage holds two memories, B1 every stride-th step of each "
        "trajectory, the environments of a batch interleaved",
        pieces=(BIERStorage, BIERSampler, BIERWriter),
        runs="; BIER draws runs of one trajectory itself (recency='sequences').",
        keeps="(B1's and B2's admission decides which rows stay, and for how long).",
    )
    _accepts = (
        "sequential_capacity, memories, settings, reward_key, device, prefetch, "
        f"BIER's settings {sorted(_SETTINGS_FIELDS)}"
    )

    def __init__(
        self,
        *,
        sequential_capacity: int = BIER_DEFAULTS.sequential_capacity,
        memories: str = "both",
        settings: BIERSettings | None = None,
        reward_key=REWARD_KEY,
        batch_size: int | None = BIER_DEFAULTS.batch_size,
        generator: torch.Generator | None = None,
        device: torch.device | str = "cpu",
        prefetch: int | None = None,
        **kwargs: Any,
    ) -> None:
        overrides = {k: kwargs.pop(k) for k in list(kwargs) if k in _SETTINGS_FIELDS}
        own = dict(
            sequential_capacity=sequential_capacity,
            memories=memories,
            reward_key=reward_key,
            settings=settings,
            overrides=overrides,
        )
        super().__init__(
            batch_size=batch_size,
            generator=generator,
            device=device,
            prefetch=prefetch,
            kwargs=kwargs,
            own=own,
        )

    def _own_arguments(self, *, settings, overrides, **own: Any) -> dict[str, Any]:
        self.settings = _bier_settings(settings, overrides)
        return own

    def _build_pieces(
        self, *, device, compilable, sequential_capacity, memories, reward_key
    ) -> tuple:
        storage = BIERStorage(
            sequential_capacity=sequential_capacity,
            memories=memories,
            reward_key=reward_key,
            device=device,
            compilable=compilable,
            settings=self.settings.storage,
        )
        sampler = BIERSampler(settings=self.settings.sampler)
        return storage, sampler, BIERWriter(compilable=compilable)

    def on_episodes_dropped(self) -> None:
        # the new collector's trajectory ids start again at 0: B1's open ones end
        self.storage.end_trajectories()


class CERReplayBuffer(_BuiltBuffer):
    """A Combined Experience Replay buffer (Zhang & Sutton 2017), the paper's baseline.

    A :class:`~torchrl.data.LazyTensorStorage` with a
    :class:`~torchrl_bier.samplers.CombinedSampler` (the samples after an ``extend``
    take the new steps in time order) and a :class:`~torchrl_bier.writers.FlatteningWriter`.

    Keyword Args:
        capacity (int): rows kept (FIFO). Defaults to 1,000,000.
        batch_size (int, optional): default ``rb.sample()`` size (``None``: give it to
            ``sample``). Defaults to 256.
        generator (torch.Generator, optional): the buffer's random generator.
        device: storage device. Defaults to ``"cpu"``.
        prefetch (int, optional): batches drawn ahead in a background thread, dropped
            at every write (:mod:`torchrl_bier.prefetch`).
        **kwargs: TorchRL's ``TensorDictReplayBuffer`` keywords (:data:`TORCHRL_KEYWORDS`
            says how each is treated).

    Raises:
        TypeError: an unknown keyword (BIER's settings belong to
            :class:`BIERReplayBuffer`), or ``storage`` / ``sampler`` / ``writer``.
        ValueError: a TorchRL keyword whose value CER's semantics rule out (as for
            :class:`BIERReplayBuffer`).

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

    _layout = _Layout(
        holds=_TIME_MAJOR,
        pieces=(LazyTensorStorage, CombinedSampler, FlatteningWriter),
        runs=".",
        keeps="(CER forces every new step into the batches after an extend).",
    )
    _accepts = (
        "capacity, device, prefetch "
        f"(BIER's settings belong to {BIERReplayBuffer.__name__})"
    )

    def __init__(
        self,
        *,
        capacity: int = BIER_DEFAULTS.cer_capacity,
        batch_size: int | None = BIER_DEFAULTS.batch_size,
        generator: torch.Generator | None = None,
        device: torch.device | str = "cpu",
        prefetch: int | None = None,
        **kwargs: Any,
    ) -> None:
        capacity = check_int("capacity", capacity, minimum=1)
        super().__init__(
            batch_size=batch_size,
            generator=generator,
            device=device,
            prefetch=prefetch,
            kwargs=kwargs,
            own=dict(capacity=capacity),
        )

    def _build_pieces(self, *, device, compilable, capacity) -> tuple:
        storage = LazyTensorStorage(capacity, device=device, compilable=compilable)
        return storage, CombinedSampler(), FlatteningWriter(compilable=compilable)


def settings_keywords(kind: str, settings: BIERSettings) -> dict[str, Any]:
    """The keywords that give ``settings`` to :func:`make_replay_buffer` for ``kind``:
    ``{"settings": settings}`` for BIER's kinds, ``{}`` for the others (which take none).

    Examples:
        >>> from torchrl_bier.replay_buffers import settings_keywords
        >>> from torchrl_bier.storages import BIER_SETTINGS
        >>> list(settings_keywords("b1", BIER_SETTINGS)), settings_keywords("cer", BIER_SETTINGS)
        (['settings'], {})
    """
    return {"settings": settings} if kind in _BIER_MEMORIES else {}


#: The keywords of their own that the stock kinds take (besides TorchRL's).
_STOCK_OWN = {"uniform": (), "per": ("alpha", "beta")}


def _refuse_extra(kind: str, kwargs: dict[str, Any]) -> None:
    """Refuses BIER's settings (and any other keyword) for the kinds that take none."""
    own = _STOCK_OWN.get(kind, ())
    extra = sorted(set(kwargs) - set(TORCHRL_KEYWORDS) - set(own))
    if extra:
        takes = "TorchRL's replay-buffer keywords" + (" and alpha, beta" if own else "")
        raise TypeError(
            f"make_replay_buffer({kind!r}) takes {takes}, got extra arguments {extra} "
            "(BIER's settings belong to the BIER kinds)."
        )


def _stock_buffer(
    kind: str, capacity: int, common: dict[str, Any], kwargs: dict[str, Any]
) -> TensorDictReplayBuffer:
    """``"uniform"`` or ``"per"``: TorchRL's buffer over the package's FlatteningWriter."""
    _refuse_extra(kind, kwargs)
    alpha = kwargs.pop("alpha", BIER_DEFAULTS.per_alpha)
    beta = kwargs.pop("beta", BIER_DEFAULTS.per_beta)
    # TorchRL's own prefetch: no recency promise to keep
    prefetch = kwargs.pop("prefetch", None)
    torchrl_kwargs = _STOCK_LAYOUT.torchrl_kwargs(
        f"make_replay_buffer({kind!r})",
        kwargs,
        batch_size=common["batch_size"],
        generator=common["generator"],
        accepts=", ".join(("capacity", "device", *_STOCK_OWN[kind])),
    )
    if kind == "uniform":
        sampler = RandomSampler()
    else:
        alpha = check_number("alpha", alpha, low=0.0)
        beta = check_number("beta", beta, low=0.0)
        torchrl_kwargs.setdefault("priority_key", BIER_DEFAULTS.per_priority_key)
        sampler = TensorStatePrioritizedSampler(capacity, alpha=alpha, beta=beta)
    compilable = bool(torchrl_kwargs.get("compilable"))
    return TensorDictReplayBuffer(
        storage=LazyTensorStorage(
            capacity, device=common["device"], compilable=compilable
        ),
        sampler=sampler,
        writer=FlatteningWriter(compilable=compilable),
        prefetch=prefetch,
        **torchrl_kwargs,
    )


def make_replay_buffer(
    kind: str,
    *,
    capacity: int = BIER_DEFAULTS.sequential_capacity,
    batch_size: int | None = BIER_DEFAULTS.batch_size,
    generator: torch.Generator | None = None,
    device: torch.device | str = "cpu",
    **kwargs: Any,
) -> TensorDictReplayBuffer:
    """The replay buffer of an experiment, by name.

    Args:
        kind (str): ``"bier"`` (B1 + B2), ``"b1"`` (B1 only), ``"b2"`` (B2 only),
            ``"cer"``, ``"uniform"`` (TorchRL's ``LazyTensorStorage`` +
            ``RandomSampler``) or ``"per"`` (TorchRL's ``PrioritizedSampler``, alpha
            0.6, beta 0.4, priority key ``"td_error"``;
            :guide:`docs/design-notes.md#replay-buffers`).

    Keyword Args:
        capacity (int): B1's capacity for the BIER kinds (B2's is
            ``optimistic_capacity``), the buffer's otherwise. Defaults to 1,000,000.
        batch_size (int, optional): default ``rb.sample()`` size. Defaults to 256.
        generator (torch.Generator, optional): the buffer's random generator.
        device: storage device. Defaults to ``"cpu"``.
        **kwargs: passed to :class:`BIERReplayBuffer` for the BIER kinds, to
            :class:`CERReplayBuffer` for ``"cer"``; TorchRL's keywords for ``"uniform"``
            and ``"per"`` (``prefetch`` is TorchRL's own there), and ``alpha``, ``beta``
            for ``"per"``.

    Raises:
        ValueError: an unknown ``kind``; the constructors' errors otherwise.
        TypeError: BIER's settings (or other ``kwargs``) for a kind that takes none.

    Examples:
        >>> from torchrl_bier.replay_buffers import make_replay_buffer
        >>> rb = make_replay_buffer("per", capacity=100, batch_size=4)
        >>> type(rb.sampler).__name__, rb.priority_key
        ('TensorStatePrioritizedSampler', 'td_error')
    """
    if kind not in REPLAY_BUFFER_KINDS:
        raise ValueError(f"kind must be one of {REPLAY_BUFFER_KINDS}, got {kind!r}.")
    capacity = check_int("capacity", capacity, minimum=1)  # the caller's name for it
    common = dict(batch_size=batch_size, generator=generator, device=device)
    if kind in _BIER_MEMORIES:
        common.update(sequential_capacity=capacity, memories=_BIER_MEMORIES[kind])
        return BIERReplayBuffer(**common, **kwargs)
    if kind == "cer":
        _refuse_extra(kind, kwargs)
        return CERReplayBuffer(capacity=capacity, **common, **kwargs)
    return _stock_buffer(kind, capacity, common, kwargs)
