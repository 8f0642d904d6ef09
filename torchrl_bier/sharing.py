"""One replay buffer for many processes: writes from other processes go to its owner.

:class:`ProcessOwnedBuffer` (a mixin of BIER's and CER's buffers) keeps the admission
and sampling state in the process that called ``rb.share()``; in any other process
``rb.extend`` / ``rb.add`` send the batch to it and return once it is stored,
``rb.write_count`` and ``len(rb)`` ask it, and ``sample``, ``empty``, ``state_dict``,
``load_state_dict``, ``dumps`` and ``loads`` raise (docs/design-notes.md#sharing).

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

import os
import pickle
import socket
import threading
import traceback
import weakref
from multiprocessing.connection import Client, Listener
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase

__all__ = ["ProcessOwnedBuffer", "ForwardedWriteError"]

_TRAJ_ID_KEY = ("collector", "traj_ids")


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


class _WriteServer:
    """The owner's side: accepts connections and applies the batches they send."""

    def __init__(self, buffer: ProcessOwnedBuffer) -> None:
        self.authkey = os.urandom(32)
        self._listener = Listener(authkey=self.authkey)
        self.address = self._listener.address
        self.host = socket.gethostname()
        self.pid = os.getpid()
        self._buffer = weakref.ref(buffer)
        self._closed = False
        self._connections: list = []
        self._lock = threading.Lock()
        #: ``(client pid, rows)`` of every forwarded batch applied, in order.
        self.applied: list[tuple[int, int]] = []
        self.disconnected: list[int] = []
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
            threading.Thread(
                target=self._serve,
                args=(conn,),
                name="torchrl_bier-owner-serve",
                daemon=True,
            ).start()

    def _serve(self, conn) -> None:
        pid = -1
        while True:
            try:
                op, pid, payload = pickle.loads(conn.recv_bytes())
                payload = _unpack(payload)
            except (EOFError, OSError):
                # the writer exited or closed: nothing half-applied
                self.disconnected.append(pid)
                break
            buffer = self._buffer()
            try:
                if buffer is None:
                    raise RuntimeError("the shared replay buffer no longer exists")
                if op == "extend":
                    result = buffer.extend(payload)
                elif op == "add":
                    result = buffer.add(payload)
                elif op == "write_count":
                    result = buffer.write_count
                elif op == "len":
                    result = len(buffer)
                else:
                    raise ValueError(f"unknown request {op!r}")
                if op in ("extend", "add"):
                    rows = payload.numel() if op == "extend" else 1
                    self.applied.append((pid, int(rows)))
                reply = ("ok", result)
            except Exception as err:
                reply = (
                    "error",
                    f"{type(err).__name__}: {err}\n{traceback.format_exc()}",
                )
            try:
                conn.send_bytes(_dumps(reply))
            except (EOFError, OSError):
                self.disconnected.append(pid)
                break
        conn.close()

    def close(self) -> None:
        if os.getpid() != self.pid:  # a forked copy: the socket is the owner's
            return
        self._closed = True
        try:  # wakes the accept thread up (closing the socket alone may not)
            Client(self.address, authkey=self.authkey).close()
        except Exception:
            pass
        try:
            self._listener.close()
        except OSError:
            pass
        with self._lock:
            for conn in self._connections:
                conn.close()
            self._connections.clear()


class _WriteClient:
    """A non-owner's connection to the owner (one per process)."""

    def __init__(self, address, authkey: bytes, owner_pid: int) -> None:
        self.pid = os.getpid()
        self.owner_pid = owner_pid
        try:
            self._conn = Client(address, authkey=authkey)
        except OSError as err:
            raise ForwardedWriteError(
                f"This process (pid {self.pid}) holds a copy of a shared replay buffer whose "
                f"owner (pid {owner_pid}, the process that called rb.share()) no longer "
                f"accepts writes ({err}); call rb.share() again in the process that samples."
            ) from err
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


class ProcessOwnedBuffer:
    """Mixin: a shared replay buffer whose state lives in the process that shared it.

    Put it before :class:`~torchrl.data.TensorDictReplayBuffer` in the bases. After
    ``rb.share()`` (which TorchRL's multi-process collectors call), ``extend`` and
    ``add`` from any other process holding a copy of ``rb`` are applied by the owner
    (docs/design-notes.md#sharing); ``rb.share(False)`` stops accepting them.
    """

    _owner: _WriteServer | None = None
    _owner_address = None
    _owner_authkey: bytes | None = None
    _owner_pid: int | None = None
    _owner_host: str | None = None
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
        elif self._owner is None or self._owner.pid != os.getpid():
            self._close_owner()
            server = _WriteServer(self)
            self._owner = server
            self._owner_address = server.address
            self._owner_authkey = server.authkey
            self._owner_pid = server.pid
            self._owner_host = server.host
            weakref.finalize(self, server.close)
        return self

    def _close_owner(self) -> None:
        owner = self.__dict__.get("_owner")
        if owner is not None and owner.pid == os.getpid():
            owner.close()
        for name in (
            "_owner",
            "_owner_address",
            "_owner_authkey",
            "_owner_pid",
            "_owner_host",
        ):
            self.__dict__.pop(name, None)

    @property
    def is_owner(self) -> bool:
        """Whether writes in this process are applied here (``True`` unless the buffer was
        shared by another process)."""
        return self._owner_pid is None or self._owner_pid == os.getpid()

    @property
    def forwarded_writes(self) -> list[tuple[int, int]]:
        """``(writer pid, rows)`` of every batch another process forwarded, in the order the
        owner applied them (empty when not shared; owner only)."""
        return list(self._owner.applied) if self._owner is not None else []

    def _forward(self, op: str, payload: Any = None) -> Any:
        client = self._client
        if client is None or client.pid != os.getpid():
            client = self._client = _WriteClient(
                self._owner_address, self._owner_authkey, self._owner_pid
            )
        return client.request(op, payload)

    def _refuse(self, what: str):
        raise RuntimeError(
            f"rb.{what} in pid {os.getpid()}: this buffer is owned by pid {self._owner_pid} "
            f"(the process that called rb.share(), e.g. by passing it to a multi-process "
            f"collector); other processes can only extend/add it. Call rb.{what} in the owner."
        )

    def _check_forwarded(self, data) -> None:
        """Raises for a batch another process may not forward: a BIER storage with B1
        needs the collectors' trajectory ids (docs/design-notes.md#sharing)."""
        from torchrl_bier.storages.bier import BIERStorage

        storage = getattr(self, "_storage", None)
        if isinstance(storage, BIERStorage) and storage.sequential_capacity:
            _require_traj_ids(type(self).__name__, data)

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

    # ------------------------------------------------------- owner-only reads
    def sample(self, *args, **kwargs):
        if not self.is_owner:
            self._refuse("sample")
        return super().sample(*args, **kwargs)

    def empty(self, *args, **kwargs):
        if not self.is_owner:
            self._refuse("empty")
        return super().empty(*args, **kwargs)

    def state_dict(self, *args, **kwargs):
        if not self.is_owner:
            self._refuse("state_dict")
        return super().state_dict(*args, **kwargs)

    def load_state_dict(self, *args, **kwargs):
        if not self.is_owner:
            self._refuse("load_state_dict")
        return super().load_state_dict(*args, **kwargs)

    def dumps(self, *args, **kwargs):
        if not self.is_owner:
            self._refuse("dumps")
        return super().dumps(*args, **kwargs)

    def loads(self, *args, **kwargs):
        if not self.is_owner:
            self._refuse("loads")
        return super().loads(*args, **kwargs)

    # ---------------------------------------------------------------- pickling
    def __getstate__(self) -> dict[str, Any]:
        state = super().__getstate__()
        state.pop("_owner", None)
        state.pop("_client", None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        host = state.get("_owner_host")
        if state.get("_owner_pid") is not None and host not in (
            None,
            socket.gethostname(),
        ):
            raise RuntimeError(
                f"{type(self).__name__} was shared (rb.share()) on host {host!r} and cannot "
                f"be written from {socket.gethostname()!r}: its owner accepts writes from "
                "processes of its own machine only. Use one buffer per machine or TorchRL's "
                "RayReplayBuffer."
            )
        super().__setstate__(state)


def _require_traj_ids(buffer_name: str, data) -> None:
    """A forwarded BIER batch must carry the collectors' trajectory ids."""
    keys = data.keys(include_nested=True) if hasattr(data, "keys") else ()
    if _TRAJ_ID_KEY not in keys:
        raise ValueError(
            f"{buffer_name}: a batch written from another process (pid {os.getpid()}) must "
            f"carry {_TRAJ_ID_KEY!r} (TorchRL collectors add it): B1 counts its stride per "
            "trajectory, and without the ids the environment streams of different processes "
            "could not be told apart. Nothing was stored."
        )
