"""Committing one result folder, and nothing else (``--git-commit``).

Other work may sit uncommitted or staged in the same tree: the commit names the folder
(``git add -- <folder> && git commit -- <folder>``), and is retried while another process
holds ``index.lock``.
"""

from __future__ import annotations

import subprocess
import threading
import time

_LOCK = threading.Lock()  # one commit at a time from this process
RETRIES = 30


def _git(repo: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["git", *args], cwd=repo, capture_output=True, text=True)


def _nothing_to_commit(done: subprocess.CompletedProcess) -> bool:
    return "nothing to commit" in done.stdout + done.stderr or (
        "no changes added" in done.stdout
    )


def commit_folder(repo: str, path: str, message: str) -> str:
    """Commits ``path`` (relative to ``repo``) alone; returns what happened, in words."""
    with _LOCK:
        for attempt in range(RETRIES):
            done = _git(repo, "add", "--", path)
            if done.returncode == 0:
                done = _git(repo, "commit", "-q", "-m", message, "--", path)
                if done.returncode == 0:
                    return f"committed {path}"
                if _nothing_to_commit(done):
                    return f"nothing to commit in {path}"
            if "index.lock" not in done.stderr:
                return f"git commit failed: {(done.stderr or done.stdout).strip()}"
            time.sleep(min(2.0 * (attempt + 1), 10.0))
    return "git commit failed: index.lock held for too long"
