"""One replay buffer for many processes: writes from other processes go to its owner.

:class:`ProcessOwnedBuffer` (a mixin of BIER's and CER's buffers) keeps the admission
and sampling state in the process that called ``rb.share()``; in any other process
``rb.extend`` / ``rb.add`` send the batch to it and return once it is stored,
``rb.write_count`` and ``len(rb)`` ask it, and ``sample``, ``empty``, ``state_dict``,
``load_state_dict``, ``dumps`` and ``loads`` raise (:guide:`docs/design-notes.md#sharing`).

Examples:
    >>> import multiprocessing
    >>> import torch
    >>> from tensordict import TensorDict
    >>> from torchrl_bier.replay_buffers import CERReplayBuffer
    >>> rb = CERReplayBuffer(capacity=100, batch_size=4).share()
    >>> def write(rb):
    ...     rb.extend(TensorDict({"x": torch.arange(10)}, [10]))  # sent to the owner
    >>> proc = multiprocessing.get_context("fork").Process(target=write, args=(rb,))
    >>> proc.start(); proc.join()
    >>> len(rb), rb.write_count, rb.is_owner
    (10, 10, True)
    >>> _ = rb.share(False)  # closes the owner's socket
"""

from __future__ import annotations

import collections
import contextlib
import dataclasses
import os
import pickle
import socket
import threading
import traceback
import weakref
from collections.abc import Callable
from multiprocessing.connection import Client, Listener
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase

from torchrl_bier.method_guards import guard_methods

__all__ = ["ProcessOwnedBuffer", "ForwardedWriteError"]

#: How many forwarded batches :attr:`ProcessOwnedBuffer.forwarded_writes` keeps (the last).
FORWARDED_WRITES_KEPT = 10_000


class ForwardedWriteError(RuntimeError):
    """A write forwarded to the owner of a shared buffer failed (raised in the writer)."""


def _dumps(obj: Any) -> bytes:
    return pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)


class _PackedTensorDict:
    """A TensorDict of CPU tensors as NumPy arrays: pickles about ten times faster."""

    __slots__ = ("batch_size", "device", "leaves")

    def __init__(self, data: TensorDictBase) -> None:
        self.batch_size = tuple(data.batch_size)
        self.device = data.device
        self.leaves = [
            (key, data.get(key).numpy())
            for key in data.keys(include_nested=True, leaves_only=True)
        ]

    def unpack(self) -> TensorDictBase:
        out = TensorDict({}, self.batch_size, device=self.device)
        for key, array in self.leaves:
            if not array.flags.writeable:
                array = array.copy()
            out.set(key, torch.from_numpy(array))
        return out


def _pack(payload: Any) -> Any:
    """What a writer sends: CPU tensors as NumPy arrays when it can, else the object."""
    if type(payload) is TensorDict and all(
        isinstance(leaf, torch.Tensor) and leaf.device.type == "cpu"
        for leaf in payload.values(include_nested=True, leaves_only=True)
    ):
        try:
            return _PackedTensorDict(payload)
        except (TypeError, RuntimeError):  # a dtype NumPy lacks (bfloat16, ...)
            pass
    return payload


def _unpack(payload: Any) -> Any:
    return payload.unpack() if isinstance(payload, _PackedTensorDict) else payload


@dataclasses.dataclass(frozen=True)
class _Request:
    """What the owner does for one kind of request: ``apply(buffer, payload)`` gives the
    reply, ``rows(payload)`` the rows a write stores (``None``: a read)."""

    apply: Callable[[Any, Any], Any]
    rows: Callable[[Any], int] | None = None


#: The requests a writer may send, by name (the protocol: ``(name, pid, payload)`` in,
#: ``("ok", result)`` or ``("error", text)`` out).
_REQUESTS: dict[str, _Request] = {
    "extend": _Request(lambda rb, data: rb.extend(data), lambda data: data.numel()),
    "add": _Request(lambda rb, data: rb.add(data), lambda data: 1),
    "write_count": _Request(lambda rb, _: rb.write_count),
    "len": _Request(lambda rb, _: len(rb)),
}


@dataclasses.dataclass(frozen=True)
class _Owner:
    """The owner of a shared buffer, as its copies know it (pickled with the buffer):
    where its socket listens, the key that opens it, its process and its machine."""

    address: Any
    authkey: bytes
    pid: int
    host: str


class _WriteServer:
    """The owner's side: accepts connections and applies the batches they send."""

    def __init__(self, buffer: ProcessOwnedBuffer) -> None:
        authkey = os.urandom(32)
        self._listener = Listener(authkey=authkey)
        self.owner = _Owner(
            self._listener.address, authkey, os.getpid(), socket.gethostname()
        )
        self.pid = self.owner.pid
        # weak: the server must not keep a buffer alive that its user dropped
        self._buffer = weakref.ref(buffer)
        self._closed = False
        # the open connections, so that close() can end them; guarded by _lock, which
        # the accept thread, the serving threads and close() take
        self._connections: list = []
        self._lock = threading.Lock()
        #: ``(client pid, rows)`` of the last forwarded batches applied, in order.
        self.applied: collections.deque[tuple[int, int]] = collections.deque(
            maxlen=FORWARDED_WRITES_KEPT
        )
        # a daemon thread: a blocked accept() must not keep the process from exiting
        threading.Thread(
            target=self._accept, name="torchrl_bier-owner-accept", daemon=True
        ).start()

    def _accept(self) -> None:
        while not self._closed:
            try:
                conn = self._listener.accept()
            except Exception:  # closed, or a client that failed authentication
                if self._closed:
                    return
                continue
            if self._closed:  # the wake-up connection of close()
                conn.close()
                return
            with self._lock:
                self._connections.append(conn)
            # one thread per writer: a writer blocked in its send does not hold up the
            # others (the buffer's own lock orders their writes)
            threading.Thread(
                target=self._serve,
                args=(conn,),
                name="torchrl_bier-owner-serve",
                daemon=True,
            ).start()

    def _serve(self, conn) -> None:
        while True:
            try:
                op, pid, payload = pickle.loads(conn.recv_bytes())
                payload = _unpack(payload)
            except (EOFError, OSError):
                # the writer exited or closed: nothing half-applied (a batch is applied
                # only once it has arrived whole)
                break
            reply = self._apply(op, pid, payload)
            try:
                conn.send_bytes(_dumps(reply))
            except (EOFError, OSError):  # the writer is gone; the batch is stored
                break
        # the writer is gone: forget its connection (a long run may see many writers)
        with self._lock:
            if conn in self._connections:
                self._connections.remove(conn)
        conn.close()

    def _apply(self, op: str, pid: int, payload: Any) -> tuple[str, Any]:
        """The reply to one request: ``("ok", result)``, or ``("error", text)``."""
        buffer = self._buffer()
        try:
            if buffer is None:
                raise RuntimeError("the shared replay buffer no longer exists")
            request = _REQUESTS.get(op)
            if request is None:
                raise ValueError(f"unknown request {op!r}")
            # the buffer's own methods: its lock (TorchRL's, and prefetch's) serializes
            # this thread's write with the owner's samples and the other writers'
            result = request.apply(buffer, payload)
            if request.rows is not None:
                self.applied.append((pid, int(request.rows(payload))))
            return ("ok", result)
        except Exception as err:  # sent back: the writer raises it
            return ("error", f"{type(err).__name__}: {err}\n{traceback.format_exc()}")

    def close(self) -> None:
        if os.getpid() != self.pid:  # a forked copy: the socket is the owner's
            return
        # set first: the accept thread, woken below, must see it and return
        self._closed = True
        try:  # wakes the accept thread up (closing the socket alone may not)
            Client(self.owner.address, authkey=self.owner.authkey).close()
        except Exception:
            pass
        try:
            self._listener.close()
        except OSError:
            pass
        # closing a connection ends its serving thread's recv with EOFError
        with self._lock:
            for conn in self._connections:
                conn.close()
            self._connections.clear()


class _WriteClient:
    """A non-owner's connection to the owner (one per process)."""

    def __init__(self, owner: _Owner) -> None:
        self.pid = os.getpid()
        self.owner_pid = owner.pid
        try:
            self._conn = Client(owner.address, authkey=owner.authkey)
        except OSError as err:
            raise ForwardedWriteError(
                f"This process (pid {self.pid}) holds a copy of a shared replay buffer whose "
                f"owner (pid {owner.pid}, the process that called rb.share()) no longer "
                f"accepts writes ({err}); call rb.share() again in the process that samples."
            ) from err
        # one request at a time on the connection: the threads of one writer process
        # would otherwise interleave their messages and read each other's replies
        self._lock = threading.Lock()

    def request(self, op: str, payload: Any = None) -> Any:
        with self._lock:
            try:
                self._conn.send_bytes(_dumps((op, self.pid, _pack(payload))))
                status, result = pickle.loads(self._conn.recv_bytes())
            except (EOFError, OSError) as err:
                raise ForwardedWriteError(
                    f"The owner of this shared replay buffer (pid {self.owner_pid}) closed "
                    f"the connection during rb.{op}; the batch may not have been stored."
                ) from err
        if status != "ok":
            raise ForwardedWriteError(
                f"rb.{op} forwarded from pid {self.pid} failed in the owner "
                f"(pid {self.owner_pid}): {result}"
            )
        return result


@contextlib.contextmanager
def _in_owner(buffer: ProcessOwnedBuffer, name: str):
    """Refuses outside the owner's process: the state the guarded method reads or
    replaces lives in the owner."""
    if not buffer.is_owner:
        buffer._refuse(name)
    yield


@guard_methods(
    "sample",
    "empty",
    "state_dict",
    "load_state_dict",
    "dumps",
    "loads",
    guard=_in_owner,
)
class ProcessOwnedBuffer:
    """Mixin: a shared replay buffer whose state lives in the process that shared it.

    Put it before :class:`~torchrl.data.TensorDictReplayBuffer` in the bases. After
    ``rb.share()`` (which TorchRL's multi-process collectors call), ``extend`` and
    ``add`` from any other process holding a copy of ``rb`` are applied by the owner
    (:guide:`docs/design-notes.md#sharing`); ``rb.share(False)`` stops accepting them. A storage
    with a ``check_forwarded(data, name=...)`` method refuses, in the writer, a batch
    the owner could not store as one process would.
    """

    #: The owner, as every copy knows it (``None``: not shared).
    _owner: _Owner | None = None
    #: The owner's socket, in the owner only (not pickled).
    _server: _WriteServer | None = None
    #: This process's connection to the owner, opened at its first write.
    _client: _WriteClient | None = None

    # ---------------------------------------------------------------- sharing
    def share(self, shared: bool = True):
        """Shares the buffer between processes: this process becomes its owner.

        ``share(False)`` closes the owner's socket: copies in other processes can no
        longer write. Returns the buffer.
        """
        super().share(shared)
        if not shared:
            self._close_owner()
        elif self._server is None or self._server.pid != os.getpid():
            # first share, or a forked copy sharing again: a server of this process
            self._close_owner()
            server = _WriteServer(self)
            self._server = server
            self._owner = server.owner
            # the socket closes with the buffer, at the latest
            weakref.finalize(self, server.close)
        return self

    def _close_owner(self) -> None:
        server = self.__dict__.get("_server")
        if server is not None and server.pid == os.getpid():
            server.close()
        self.__dict__.pop("_server", None)
        self.__dict__.pop("_owner", None)

    @property
    def is_owner(self) -> bool:
        """Whether writes in this process are applied here (``True`` unless the buffer was
        shared by another process)."""
        return self._owner is None or self._owner.pid == os.getpid()

    @property
    def forwarded_writes(self) -> list[tuple[int, int]]:
        """``(writer pid, rows)`` of the batches other processes forwarded (the last
        :data:`FORWARDED_WRITES_KEPT`), in the order the owner applied them (empty when
        not shared; owner only)."""
        return list(self._server.applied) if self._server is not None else []

    def _forward(self, op: str, payload: Any = None) -> Any:
        client = self._client
        # a connection of this process (a forked child inherits its parent's)
        if client is None or client.pid != os.getpid():
            client = self._client = _WriteClient(self._owner)
        return client.request(op, payload)

    def _refuse(self, what: str):
        raise RuntimeError(
            f"rb.{what} in pid {os.getpid()}: this buffer is owned by pid {self._owner.pid} "
            f"(the process that called rb.share(), e.g. by passing it to a multi-process "
            f"collector); other processes can only extend/add it. Call rb.{what} in the owner."
        )

    def _check_forwarded(self, data) -> None:
        """Raises, in the writer, for a batch the storage refuses from another process
        (BIER's B1 needs the collectors' trajectory ids; :guide:`docs/design-notes.md#sharing`)."""
        check = getattr(getattr(self, "_storage", None), "check_forwarded", None)
        if check is not None:
            check(data, name=type(self).__name__)

    # ----------------------------------------------------------------- writes
    def extend(self, tensordicts, *args, **kwargs):
        if self.is_owner:
            return super().extend(tensordicts, *args, **kwargs)
        if args or kwargs:
            raise TypeError(
                "rb.extend in a process that does not own the buffer takes the data only, "
                f"got extra arguments {list(args) + sorted(kwargs)}."
            )
        self._check_forwarded(tensordicts)
        return self._forward("extend", tensordicts)

    def add(self, data):
        if self.is_owner:
            return super().add(data)
        self._check_forwarded(data)
        return self._forward("add", data)

    @property
    def write_count(self) -> int:
        if self.is_owner:
            return super().write_count
        return int(self._forward("write_count"))

    def __len__(self) -> int:
        if self.is_owner:
            return super().__len__()
        return int(self._forward("len"))

    # ---------------------------------------------------------------- pickling
    def __getstate__(self) -> dict[str, Any]:
        # the socket and the connection belong to this process; the owner record travels
        state = super().__getstate__()
        state.pop("_server", None)
        state.pop("_client", None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        owner = state.get("_owner")
        if owner is not None and owner.host != socket.gethostname():
            raise RuntimeError(
                f"{type(self).__name__} was shared (rb.share()) on host {owner.host!r} and "
                f"cannot be written from {socket.gethostname()!r}: its owner accepts writes "
                "from processes of its own machine only. Use one buffer per machine or "
                "TorchRL's RayReplayBuffer."
            )
        super().__setstate__(state)
