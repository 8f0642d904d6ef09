"""The attempt log of a run folder: every attempt recorded, with heartbeats and wall times.

A run folder (``<storage>/<study>/<label>/``) holds ``study_attempts.jsonl`` (one JSON line
per finished attempt: kind, start, end, wall seconds, exit status, machine, code, command)
and, while an attempt runs, ``study_attempt.json`` (the open attempt, rewritten atomically at
every heartbeat with ``last_seen``, the command's ``pid`` and the ``worker_pid`` of the
process that runs it). An attempt left open by a killed runner or worker is closed by the
next one with its last heartbeat as its end (``"killed": true``); while its command still
runs on this host, the run is busy (:class:`RunBusy`) and not started twice.
"""

from __future__ import annotations

import json
import os
import socket
import time
from collections.abc import Mapping, Sequence

from .processes import ProcessGroup
from .provenance import git_state, machine_info, now

ATTEMPTS = "study_attempts.jsonl"
OPEN_ATTEMPT = "study_attempt.json"


class RunBusy(RuntimeError):
    """The run's previous attempt is still running."""


def alive(pid, command: Sequence[str]) -> bool:
    """Whether process ``pid`` exists and runs ``command`` (its ``run_name=`` or ``--out``)."""
    if not isinstance(pid, int) or pid <= 0:
        return False
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            argv = f.read().split(b"\0")
    except OSError:
        return False
    marks = [a for a in command if a.startswith("run_name=")]
    if not marks and "--out" in command[:-1]:
        marks = [command[command.index("--out") + 1]]
    return bool(marks) and all(m.encode() in argv for m in marks)


def _write_atomic(path: str, data: Mapping) -> None:
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(data, f, indent=2, default=str)
        f.write("\n")
    os.replace(tmp, path)


class AttemptLog:
    """The attempts of one run folder.

    Args:
        run_dir: the run folder (created when missing).
        repo: the checkout the commands run in (its git state is recorded).
        heartbeat_s: how often an open attempt records that it is alive.
    """

    def __init__(self, *, run_dir: str, repo: str, heartbeat_s: float = 30.0) -> None:
        self.run_dir = run_dir
        self.repo = repo
        self.heartbeat_s = heartbeat_s

    @property
    def _open_path(self) -> str:
        return os.path.join(self.run_dir, OPEN_ATTEMPT)

    def read(self) -> list[dict]:
        """The finished attempts, oldest first."""
        path = os.path.join(self.run_dir, ATTEMPTS)
        if not os.path.isfile(path):
            return []
        with open(path) as f:
            return [json.loads(line) for line in f if line.strip()]

    def _append(self, record: Mapping) -> None:
        with open(os.path.join(self.run_dir, ATTEMPTS), "a") as f:
            f.write(json.dumps(record) + "\n")

    def close_stale(self) -> None:
        """Closes an attempt left open by a killed runner (its end: the last heartbeat).

        Raises:
            RunBusy: that attempt's command still runs on this host.
        """
        try:
            with open(self._open_path) as f:
                stale = json.load(f)
        except (OSError, ValueError):
            # none open (it is written atomically: never torn)
            return
        if stale.get("hostname") == socket.gethostname() and alive(
            stale.get("pid"), stale.get("command", [])
        ):
            raise RunBusy(
                f"already running in process {stale['pid']} (see {self._open_path})"
            )
        stale.update(
            end=stale.get("last_seen", stale["start"]),
            rc=None,
            killed=True,
            wall_s=stale.get("last_seen_s", 0.0),
        )
        self._append(stale)
        os.remove(self._open_path)

    def run(
        self,
        kind: str,
        cmd: Sequence[str],
        *,
        log_name: str,
        processes: ProcessGroup,
        env: Mapping[str, str] | None = None,
    ) -> int:
        """Runs one attempt of ``cmd`` (log ``<run_dir>/<log_name>``), records it; returns
        its exit status."""
        os.makedirs(self.run_dir, exist_ok=True)
        self.close_stale()
        t0 = time.perf_counter()
        record = {"kind": kind, "start": now(), "command": list(cmd)}
        record.update(**machine_info(), **git_state(self.repo))

        def tick(pid: int | None = None) -> None:
            record.update(
                last_seen=now(), last_seen_s=round(time.perf_counter() - t0, 1)
            )
            if pid is not None:
                record.update(pid=pid, worker_pid=os.getpid())
            _write_atomic(self._open_path, record)

        tick()
        rc = processes.run(
            cmd,
            log_path=os.path.join(self.run_dir, log_name),
            cwd=self.repo,
            env=env,
            heartbeat_s=self.heartbeat_s,
            on_tick=tick,
        )
        wall = round(time.perf_counter() - t0, 1)
        for key in ("last_seen", "last_seen_s", "pid", "worker_pid"):
            record.pop(key, None)
        record.update(end=now(), rc=rc, killed=False, wall_s=wall)
        self._append(record)
        os.remove(self._open_path)
        return rc
