"""Atomic checkpoints and the random-number-generator states they carry.

A checkpoint is one ``torch.save`` file. It is written to a temporary file in the same folder,
flushed to disk, then renamed over the previous one (``os.replace`` is atomic on POSIX), so a
run killed at any moment leaves either the old or the new checkpoint, never a torn one.

Examples:
    >>> import tempfile, os
    >>> path = os.path.join(tempfile.mkdtemp(), "ckpt.pt")
    >>> save_checkpoint(path, {"updates": 3})
    >>> load_checkpoint(path)["updates"]
    3
"""
from __future__ import annotations

import os
import random
import tempfile
from typing import Any

import numpy as np
import torch


def save_checkpoint(path: str, state: dict[str, Any]) -> None:
    """Writes ``state`` to ``path`` atomically (temporary file + fsync + rename)."""
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".ckpt-", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "wb") as f:
            torch.save(state, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def load_checkpoint(path: str) -> dict[str, Any]:
    """Loads a checkpoint written by :func:`save_checkpoint`."""
    if not os.path.isfile(path):
        raise FileNotFoundError(f"no checkpoint at {path!r}.")
    return torch.load(path, map_location="cpu", weights_only=False)


def global_rng_state() -> dict[str, Any]:
    """The states of torch's, numpy's and Python's global generators."""
    return {
        "torch": torch.get_rng_state(),
        "numpy": np.random.get_state(),
        "python": random.getstate(),
    }


def set_global_rng_state(state: dict[str, Any]) -> None:
    torch.set_rng_state(state["torch"])
    np.random.set_state(state["numpy"])
    random.setstate(state["python"])


def seed_everything(seed: int) -> None:
    torch.manual_seed(seed)
    np.random.seed(seed % 2**32)
    random.seed(seed)
