"""Batches drawn ahead in a background thread, never older than the buffer's last write.

:class:`PrefetchedSampling` (a mixin of BIER's and CER's buffers, which take
``prefetch=n`` themselves) draws ``n`` batches ahead in one thread and drops them at
every write and every read or replacement of the state, so the batches returned are
those of the same buffer without prefetch (:guide:`docs/design-notes.md#prefetch`).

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
import contextlib
import threading
from concurrent.futures import Future, ThreadPoolExecutor, wait
from typing import Any

from torchrl_bier.checks import check_int
from torchrl_bier.method_guards import guard_methods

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


@contextlib.contextmanager
def _ahead_dropped(buffer: PrefetchedSampling, name: str):
    """Holds the lock with no batch drawn ahead: the method it guards changes the rows
    or the sampling state, or reads the state, and the batches drawn ahead were drawn
    from the state before it. Under the lock, no batch is drawn until it returns."""
    with buffer._ahead_lock:
        buffer._drop_ahead()
        yield


@guard_methods(
    "extend",
    "add",
    "empty",
    "state_dict",
    "load_state_dict",
    "dumps",
    "loads",
    guard=_ahead_dropped,
)
class PrefetchedSampling:
    """Mixin: ``prefetch=n`` batches drawn ahead, dropped at every write.

    Put it before :class:`~torchrl.data.TensorDictReplayBuffer` in the bases and call
    :meth:`_setup_prefetch` in ``__init__`` (:guide:`docs/design-notes.md#prefetch`).
    """

    _prefetch_ahead = 0

    def _setup_prefetch(self, prefetch: int | None) -> None:
        self._prefetch_ahead = (
            0 if prefetch is None else check_int("prefetch", prefetch, minimum=0)
        )
        # the queue of batches drawn ahead, oldest first; only touched under the lock
        self._ahead: collections.deque[_Ahead] = collections.deque()
        # reentrant: a method holding it (extend, ...) calls _drop_ahead, which takes it
        # again. The drawing thread never takes it: the caller's thread only waits for
        # that thread's futures, so the two never touch the sampler at the same time
        self._ahead_lock = threading.RLock()
        # started at the first sample (a buffer that never samples holds no thread)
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
        # in the drawing thread: the state before the draw, so that a drop can go back
        # to it (the queue's first started batch holds the state before all of them)
        item.before = self._sampling_state()
        return super()._sample(item.batch_size)

    def _sample(self, batch_size: int):
        if not self._prefetch_ahead:
            return super()._sample(batch_size)
        with self._ahead_lock:
            if self._ahead and self._ahead[0].batch_size == batch_size:
                # the next batch in order: waits until the thread has drawn it
                result = self._ahead.popleft().future.result()
            else:
                # another size: the batches ahead are not the next ones; drop them and
                # draw here, from the state they were drawn from
                self._drop_ahead()
                result = super()._sample(batch_size)
            if self._ahead_executor is None:
                # one worker: the batches are drawn in the order they are queued, as
                # the same buffer without prefetch would draw them
                self._ahead_executor = ThreadPoolExecutor(
                    max_workers=1, thread_name_prefix="torchrl_bier-prefetch"
                )
            # queued under the lock: no write can come between the draw and the queue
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
            # a batch not started yet is cancelled and never touches the state
            started = [item for item in items if not item.future.cancel()]
            if not started:
                return
            # the started ones changed the sampler and generator: wait until they are
            # done before putting the state back, or a draw would run over the restore
            wait([item.future for item in started])
            # one thread draws them in queue order: the first started one came first
            before = started[0].before
            if before is not None:
                sampler_state, generator, generator_state = before
                self.sampler.load_state_dict(sampler_state)
                if generator is not None:
                    generator.set_state(generator_state)

    # ------------------------- shutdown (extend, add, ...: guard_methods, above)
    def shutdown(self, *args, **kwargs):
        with self._ahead_lock:
            self._drop_ahead()
            # the thread is idle now (nothing queued): joining it cannot block
            if self._ahead_executor is not None:
                self._ahead_executor.shutdown(wait=True)
                self._ahead_executor = None
        return super().shutdown(*args, **kwargs)

    # ---------------------------------------------------------------- pickling
    def __getstate__(self) -> dict[str, Any]:
        # a copy holds no batch drawn ahead: its state is the one before them
        with self._ahead_lock:
            self._drop_ahead()
            state = super().__getstate__()
        for name in _LOCAL:
            state.pop(name, None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        super().__setstate__(state)
        # a lock and a thread of its own (they do not cross a process)
        self._setup_prefetch(self._prefetch_ahead)
