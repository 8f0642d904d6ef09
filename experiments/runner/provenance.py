"""Where and on what code an attempt runs: the machine, the git state, the time (UTC)."""

from __future__ import annotations

import datetime
import os
import platform
import socket
import subprocess

#: The keys of :func:`machine_info` (also the machine fields of a run's record).
MACHINE_KEYS = ("hostname", "cpu_model", "cpu_count", "platform", "python")


def machine_info() -> dict[str, object]:
    """Hostname, CPU model, core count, OS and Python of this machine (:data:`MACHINE_KEYS`)."""
    cpu = platform.processor() or "unknown"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    values = (
        socket.gethostname(),
        cpu,
        os.cpu_count(),
        platform.platform(),
        platform.python_version(),
    )
    return dict(zip(MACHINE_KEYS, values, strict=True))


def _git(cwd: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        ["git", *args], cwd=cwd, capture_output=True, text=True, timeout=10
    )


def git_state(cwd: str) -> dict[str, object]:
    """``{"commit": HEAD or "unknown", "dirty": uncommitted changes to tracked files}``."""
    try:
        head = _git(cwd, "rev-parse", "HEAD")
        dirty = _git(cwd, "status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError):
        return {"commit": "unknown", "dirty": None}
    if head.returncode != 0:
        return {"commit": "unknown", "dirty": None}
    return {"commit": head.stdout.strip(), "dirty": bool(dirty.stdout.strip())}


def now() -> str:
    """The current UTC time, ISO 8601 to the second."""
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
