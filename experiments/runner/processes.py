"""The subprocesses of a study: started with one torch thread, logged, watched, stopped.

A :class:`ProcessGroup` starts commands and can stop all of them at once (``kill <runner>``:
the runs resume from their checkpoints next time). ``die_with_parent=True`` (the Ray workers)
makes each command receive ``SIGKILL`` when the process that started it dies, so a killed
worker never leaves a training running behind it (the retried task would otherwise find the
run busy, or train it twice).

Examples:
    >>> import os, sys, tempfile
    >>> log = os.path.join(tempfile.mkdtemp(), "x.log")
    >>> ProcessGroup().run([sys.executable, "-c", "print(1)"], log_path=log, cwd=".")
    0
"""

from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import threading
from collections.abc import Callable, Mapping, Sequence

from .commands import executable
from .provenance import now

#: One thread per training: the runs of a study share the machine's cores.
THREAD_ENV = {
    "OMP_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
}
_PR_SET_PDEATHSIG = 1


def _die_with_parent() -> (
    None
):  # pragma: no cover - runs in the child, between fork and exec
    ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)


class ProcessGroup:
    """Runs commands and stops them together.

    Args:
        die_with_parent: the commands get ``SIGKILL`` when this process dies (Linux).
    """

    def __init__(self, *, die_with_parent: bool = False) -> None:
        self.die_with_parent = die_with_parent
        self._procs: set[subprocess.Popen] = set()
        self._lock = threading.Lock()
        self._stopping = False

    def run(
        self,
        cmd: Sequence[str],
        *,
        log_path: str,
        cwd: str,
        env: Mapping[str, str] | None = None,
        heartbeat_s: float = 30.0,
        on_tick: Callable[[int], None] | None = None,
    ) -> int:
        """Runs ``cmd`` in ``cwd`` (``python``: this interpreter, as
        :func:`~experiments.runner.commands.executable`) with its output appended to
        ``log_path`` (the command as given, first); returns its exit
        status (``-SIGTERM`` without starting it once :meth:`terminate_all` was called).
        ``on_tick(pid)`` is called at the start and every ``heartbeat_s`` while it runs;
        ``env`` is added to this process's environment and :data:`THREAD_ENV`."""
        os.makedirs(os.path.dirname(log_path) or ".", exist_ok=True)
        with open(log_path, "a") as log:
            log.write(f"\n# {now()} $ {' '.join(cmd)}\n")
            log.flush()
            proc = self._start(
                cmd, log, cwd, {**os.environ, **THREAD_ENV, **(env or {})}
            )
            if proc is None:
                return -signal.SIGTERM
            try:
                return self._watch(proc, heartbeat_s, on_tick)
            finally:
                with self._lock:
                    self._procs.discard(proc)

    def _start(self, cmd, log, cwd, env) -> subprocess.Popen | None:
        with self._lock:
            if self._stopping:  # being stopped: start nothing new
                return None
            proc = subprocess.Popen(
                executable(cmd),
                cwd=cwd,
                env=env,
                stdout=log,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
                preexec_fn=_die_with_parent if self.die_with_parent else None,
            )
            self._procs.add(proc)
            return proc

    @staticmethod
    def _watch(proc, heartbeat_s, on_tick) -> int:
        if on_tick is not None:
            on_tick(proc.pid)
        while True:
            try:
                return proc.wait(timeout=heartbeat_s)
            except subprocess.TimeoutExpired:
                if on_tick is not None:
                    on_tick(proc.pid)

    def terminate_all(self, *, grace_s: float = 30.0) -> None:
        """Stops every command going (``SIGTERM``, then ``SIGKILL`` after ``grace_s``) and
        starts no other."""
        with self._lock:
            self._stopping = True
            procs = list(self._procs)
        for p in procs:
            if p.poll() is None:
                p.terminate()
        for p in procs:
            try:
                p.wait(timeout=grace_s)
            except subprocess.TimeoutExpired:
                p.kill()
