"""Batches drawn ahead in a background thread, never older than the buffer's last write.

:class:`PrefetchedSampling` (a mixin of BIER's and CER's buffers, which take
``prefetch=n`` themselves) draws ``n`` batches ahead in one thread and drops them at
every write and every read or replacement of the state, so the batches returned are
those of the same buffer without prefetch (docs/design-notes.md#prefetch).

Examples:
    >>> import torch
    >>> from tensordict import TensorDict
    >>> from torchrl_bier.replay_buffers import CERReplayBuffer
    >>> def run(prefetch):
    ...     rb = CERReplayBuffer(capacity=1000, batch_size=4, prefetch=prefetch,
    ...         generator=torch.Generator().manual_seed(0))
    ...     out = []
    ...     for i in range(3):
    ...         rb.extend(TensorDict({"x": torch.arange(10 * i, 10 * i + 10)}, [10]))
    ...         out += [rb.sample()["x"] for _ in range(5)]
    ...     return torch.stack(out)
    >>> torch.equal(run(prefetch=None), run(prefetch=2))
    True
"""

from __future__ import annotations

import collections
import threading
from concurrent.futures import Future, ThreadPoolExecutor, wait
from typing import Any

from torchrl_bier.checks import check_int

__all__ = ["PrefetchedSampling"]

# the attributes that hold the thread, its queue and their lock (not pickled)
_LOCAL = ("_ahead", "_ahead_lock", "_ahead_executor")


class _Ahead:
    """One batch drawn ahead: its size, its future, the sampling state before it."""

    __slots__ = ("batch_size", "future", "before")

    def __init__(self, batch_size: int) -> None:
        self.batch_size = batch_size
        self.future: Future | None = None
        self.before: tuple | None = None


class PrefetchedSampling:
    """Mixin: ``prefetch=n`` batches drawn ahead, dropped at every write.

    Put it before :class:`~torchrl.data.TensorDictReplayBuffer` in the bases and call
    :meth:`_setup_prefetch` in ``__init__`` (docs/design-notes.md#prefetch).
    """

    _prefetch_ahead = 0

    def _setup_prefetch(self, prefetch: int | None) -> None:
        self._prefetch_ahead = (
            0 if prefetch is None else check_int("prefetch", prefetch, minimum=0)
        )
        self._ahead: collections.deque[_Ahead] = collections.deque()
        self._ahead_lock = threading.RLock()
        self._ahead_executor: ThreadPoolExecutor | None = None

    @property
    def prefetch(self) -> int:
        """How many batches are drawn ahead (0: none)."""
        return self._prefetch_ahead

    # ---------------------------------------------------------------- drawing
    def _sampling_state(self) -> tuple:
        sampler = self.sampler
        generator = sampler._rng
        return (
            sampler.state_dict(),
            generator,
            None if generator is None else generator.get_state(),
        )

    def _draw_ahead(self, item: _Ahead):
        item.before = self._sampling_state()
        return super()._sample(item.batch_size)

    def _sample(self, batch_size: int):
        if not self._prefetch_ahead:
            return super()._sample(batch_size)
        with self._ahead_lock:
            if self._ahead and self._ahead[0].batch_size == batch_size:
                result = self._ahead.popleft().future.result()
            else:
                self._drop_ahead()
                result = super()._sample(batch_size)
            if self._ahead_executor is None:
                self._ahead_executor = ThreadPoolExecutor(
                    max_workers=1, thread_name_prefix="torchrl_bier-prefetch"
                )
            while len(self._ahead) < self._prefetch_ahead:
                item = _Ahead(batch_size)
                item.future = self._ahead_executor.submit(self._draw_ahead, item)
                self._ahead.append(item)
        return result

    def _drop_ahead(self) -> None:
        """Drops the batches drawn ahead; the sampler and generator go back to before them."""
        with self._ahead_lock:
            items = list(self._ahead)
            self._ahead.clear()
            started = [item for item in items if not item.future.cancel()]
            if not started:
                return
            wait([item.future for item in started])
            # one thread draws them in queue order: the first started one came first
            before = started[0].before
            if before is not None:
                sampler_state, generator, generator_state = before
                self.sampler.load_state_dict(sampler_state)
                if generator is not None:
                    generator.set_state(generator_state)

    # --------------------------------------------------- writes and state: drop
    def extend(self, *args, **kwargs):
        with self._ahead_lock:
            self._drop_ahead()
            return super().extend(*args, **kwargs)

    def add(self, *args, **kwargs):
        with self._ahead_lock:
            self._drop_ahead()
            return super().add(*args, **kwargs)

    def empty(self, *args, **kwargs):
        with self._ahead_lock:
            self._drop_ahead()
            return super().empty(*args, **kwargs)

    def state_dict(self, *args, **kwargs):
        with self._ahead_lock:
            self._drop_ahead()
            return super().state_dict(*args, **kwargs)

    def load_state_dict(self, *args, **kwargs):
        with self._ahead_lock:
            self._drop_ahead()
            return super().load_state_dict(*args, **kwargs)

    def dumps(self, *args, **kwargs):
        with self._ahead_lock:
            self._drop_ahead()
            return super().dumps(*args, **kwargs)

    def loads(self, *args, **kwargs):
        with self._ahead_lock:
            self._drop_ahead()
            return super().loads(*args, **kwargs)

    def shutdown(self, *args, **kwargs):
        with self._ahead_lock:
            self._drop_ahead()
            if self._ahead_executor is not None:
                self._ahead_executor.shutdown(wait=True)
                self._ahead_executor = None
        return super().shutdown(*args, **kwargs)

    # ---------------------------------------------------------------- pickling
    def __getstate__(self) -> dict[str, Any]:
        with self._ahead_lock:
            self._drop_ahead()
            state = super().__getstate__()
        for name in _LOCAL:
            state.pop(name, None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        super().__setstate__(state)
        self._setup_prefetch(self._prefetch_ahead)
