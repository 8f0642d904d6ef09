"""Atomic, safe-to-open checkpoints and the random-number-generator states they carry.

A checkpoint is one ``torch.save`` file ``{"format": "torchrl-bier-checkpoint",
"version": 1, "state": state}``, written to a temporary file and renamed over the
previous one; loading never runs code (``weights_only=True``), so a state holds only
tensors and plain containers (:guide:`docs/design-notes.md#training-checkpoint`).

Examples:
    >>> import tempfile, os
    >>> path = os.path.join(tempfile.mkdtemp(), "ckpt.pt")
    >>> save_checkpoint(path, {"updates": 3})
    >>> load_checkpoint(path)["updates"]
    3
    >>> with open(path, "w") as f:
    ...     _ = f.write("not a checkpoint")
    >>> load_checkpoint(path)
    Traceback (most recent call last):
    ...
    torchrl_bier.training.checkpoint.CheckpointError: ... is not a torchrl-bier
    checkpoint: not a file written by torch.save (...)
"""

from __future__ import annotations

import contextlib
import os
import pickle
import random
import tempfile
from typing import Any

import numpy as np
import torch

from torchrl_bier.training.config import TrainConfig
from torchrl_bier.training.tasks import make_task_agent

__all__ = [
    "BEST_POLICY_NAME",
    "CHECKPOINT_NAME",
    "CHECKPOINT_FORMAT",
    "CHECKPOINT_VERSION",
    "CheckpointError",
    "global_rng_state",
    "load_checkpoint",
    "load_policy",
    "policy_path",
    "save_checkpoint",
    "seed_everything",
    "set_global_rng_state",
]

#: The format marker of every checkpoint file written by :func:`save_checkpoint`.
CHECKPOINT_FORMAT = "torchrl-bier-checkpoint"
#: The version of the layout ``{"format", "version", "state"}`` (bumped when it
#: changes).
CHECKPOINT_VERSION = 1

_PLAIN = (
    str,
    int,
    float,
    bool,
    complex,
    type(None),
    torch.Size,
    torch.dtype,
    torch.device,
)


class CheckpointError(ValueError):
    """A file that is not a torchrl-bier checkpoint, or holds what the safe loader refuses."""


def _write_error(path: str, err: OSError) -> OSError:
    """The ``OSError`` of a failed write, naming the checkpoint (same errno, so same subclass)."""
    reason = err.strerror or str(err)
    where = f" ({err.filename})" if getattr(err, "filename", None) else ""
    message = (
        f"could not write the checkpoint {path!r}: {reason}{where}; the previous checkpoint at "
        f"that path, if any, is unchanged"
    )
    return OSError(err.errno, message) if err.errno is not None else OSError(message)


def _refused_objects(
    obj: Any, prefix: str = "state", out: list | None = None, limit: int = 5
) -> list[str]:
    """``"key path: type"`` of the first leaves that are neither tensors nor plain values."""
    out = [] if out is None else out
    if len(out) >= limit:
        return out
    if isinstance(obj, torch.Tensor) or type(obj) in _PLAIN:
        return out
    if type(obj) in (dict, list, tuple, set) or type(obj).__name__ == "OrderedDict":
        items = obj.items() if isinstance(obj, dict) else enumerate(obj)
        for k, v in items:
            _refused_objects(v, f"{prefix}[{k!r}]", out, limit)
        return out
    out.append(f"{prefix}: {type(obj).__module__}.{type(obj).__qualname__}")
    return out


def _loader_reason(err: Exception) -> str:
    """The line of a ``torch.load`` error that says what was wrong (not its generic advice)."""
    lines = [line.strip() for line in str(err).splitlines() if line.strip()]
    for line in lines:
        if line.startswith("Unsupported"):
            return line[:300]
    return f"{type(err).__name__}: {lines[0][:200]}" if lines else type(err).__name__


def save_checkpoint(path: str, state: dict[str, Any]) -> None:
    """Writes ``state`` to ``path`` atomically (temporary file + fsync + rename).

    Args:
        path: the checkpoint file; its folder is created if missing.
        state: a dict of tensors and plain containers and values (what ``weights_only``
            loads).

    Raises:
        OSError: the write failed (disk full, read-only folder, ...): the message names
            ``path``, the original error is the ``__cause__``; the previous checkpoint
            is left byte-identical and no temporary file remains.
        TypeError: ``state`` holds objects that :func:`load_checkpoint` would refuse
            (named, with their key paths); nothing is replaced.
    """
    if not isinstance(state, dict):
        raise TypeError(f"state must be a dict, got {type(state).__name__}")
    payload = {
        "format": CHECKPOINT_FORMAT,
        "version": CHECKPOINT_VERSION,
        "state": state,
    }
    folder = os.path.dirname(os.path.abspath(path))
    try:
        os.makedirs(folder, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=".ckpt-", suffix=".tmp", dir=folder)
    except OSError as err:
        raise _write_error(path, err) from err
    try:
        _write_payload(fd, payload)
        _check_loadable(tmp, path, state)
        os.replace(tmp, path)
    except OSError as err:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise _write_error(path, err) from err
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    _fsync_folder(folder)


def _write_payload(fd: int, payload: dict[str, Any]) -> None:
    """``torch.save`` into the open temporary file, flushed and fsynced."""
    with os.fdopen(fd, "wb") as f:
        torch.save(payload, f)
        f.flush()
        os.fsync(f.fileno())


def _check_loadable(tmp: str, path: str, state: dict[str, Any]) -> None:
    """Raises ``TypeError`` when the written file holds what the safe loader refuses."""
    unsafe = torch.serialization.get_unsafe_globals_in_checkpoint(tmp)
    if unsafe:
        raise TypeError(
            f"cannot save the checkpoint {path!r}: the state holds objects that "
            "load_checkpoint "
            f"(torch.load with weights_only=True) refuses: {', '.join(sorted(unsafe))}; at "
            f"{'; '.join(_refused_objects(state)) or 'unknown keys'}. Store them as tensors, "
            f"numbers, strings and plain containers."
        )


def _fsync_folder(folder: str) -> None:
    """Makes the rename durable; a failure is not an error (the content already is)."""
    # a rename lost in a crash leaves the previous checkpoint
    with contextlib.suppress(OSError, AttributeError):
        dir_fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)


def load_checkpoint(path: str) -> dict[str, Any]:
    """Loads a checkpoint written by :func:`save_checkpoint`, without running any code.

    Returns:
        The ``state`` dict given to :func:`save_checkpoint` (tensors on the CPU).

    Raises:
        FileNotFoundError: no file at ``path``.
        CheckpointError: the file is not a torchrl-bier checkpoint (not a ``torch.save``
            file, no or another format marker, a newer version), or it holds objects other
            than tensors and plain containers (a pickle that would run code): refused, not
            run.
    """
    if not os.path.isfile(path):
        raise FileNotFoundError(f"no checkpoint at {path!r}.")
    payload = _safe_load(path)
    _check_format(path, payload)
    state = payload.get("state")
    if not isinstance(state, dict):
        raise CheckpointError(
            f"{path!r}: the checkpoint's 'state' is not a dict ({type(state).__name__})."
        )
    return state


def _safe_load(path: str) -> Any:
    """``torch.load(weights_only=True)``; a refusal or failure is a CheckpointError."""
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:
        reason = _loader_reason(err)
        try:
            unsafe = sorted(torch.serialization.get_unsafe_globals_in_checkpoint(path))
        except Exception:  # not a torch.save zip archive
            raise CheckpointError(
                f"{path!r} is not a torchrl-bier checkpoint: not a file written by "
                f"torch.save ({reason})"
            ) from err
        if unsafe or isinstance(err, pickle.UnpicklingError):
            detail = f"objects of {', '.join(unsafe)}" if unsafe else reason
            raise CheckpointError(
                f"refused to load {path!r}: it holds objects other than tensors and "
                "plain containers "
                f"({detail}). Checkpoints are read with torch.load(weights_only=True) "
                "so that opening "
                "a file never runs code; only files written by torchrl-bier's "
                "save_checkpoint load "
                "(checkpoints from before its format version 1 hold numpy arrays and "
                "are refused too)."
            ) from err
        raise CheckpointError(
            f"{path!r} is not a readable torchrl-bier checkpoint ({reason})"
        ) from err


def _check_format(path: str, payload: Any) -> None:
    """The format marker and a supported version, or a ``CheckpointError``."""
    if not isinstance(payload, dict) or payload.get("format") != CHECKPOINT_FORMAT:
        found = (
            payload.get("format")
            if isinstance(payload, dict)
            else type(payload).__name__
        )
        raise CheckpointError(
            f"{path!r} is not a torchrl-bier checkpoint: it lacks the marker "
            f"'format': {CHECKPOINT_FORMAT!r} (found {found!r}); it was not written by "
            "save_checkpoint "
            f"(or by a torchrl-bier older than the marker)."
        )
    version = payload.get("version")
    if (
        isinstance(version, bool)
        or not isinstance(version, int)
        or not 1 <= version <= CHECKPOINT_VERSION
    ):
        raise CheckpointError(
            f"{path!r}: checkpoint format version {version!r} is not supported by this "
            "torchrl-bier "
            f"(it reads version{'s 1 to' if CHECKPOINT_VERSION > 1 else ''} {CHECKPOINT_VERSION})."
        )


def global_rng_state() -> dict[str, Any]:
    """The states of torch's, numpy's and Python's global generators, as tensors and ints.

    numpy's legacy ``MT19937`` state (an array, normally refused by the safe loader) is
    stored as an int64 tensor of its 624 words plus ints and a float; Python's is its
    tuple of ints. :func:`set_global_rng_state` restores all three exactly.

    Examples:
        >>> import numpy as np
        >>> s = global_rng_state()
        >>> a = np.random.rand(3)
        >>> set_global_rng_state(s)
        >>> bool((np.random.rand(3) == a).all()), s["numpy"]["key"].dtype
        (True, torch.int64)
    """
    name, key, pos, has_gauss, cached_gaussian = np.random.get_state(legacy=True)
    return {
        "torch": torch.get_rng_state(),
        "numpy": {
            "bit_generator": str(name),
            "key": torch.from_numpy(np.asarray(key, dtype=np.int64).copy()),
            "pos": int(pos),
            "has_gauss": int(has_gauss),
            "cached_gaussian": float(cached_gaussian),
        },
        "python": random.getstate(),
    }


def set_global_rng_state(state: dict[str, Any]) -> None:
    """Restores the states saved by :func:`global_rng_state`."""
    torch.set_rng_state(state["torch"])
    npy = state["numpy"]
    if isinstance(npy, dict):
        key = np.asarray(npy["key"].cpu().numpy(), dtype=np.int64)
        if key.shape != (624,) or key.min() < 0 or key.max() >= 2**32:
            raise ValueError(
                f"numpy RNG state 'key' must be 624 values in [0, 2**32), got shape {key.shape}"
            )
        npy = (
            npy["bit_generator"],
            key.astype(np.uint32),
            int(npy["pos"]),
            int(npy["has_gauss"]),
            float(npy["cached_gaussian"]),
        )
    np.random.set_state(npy)
    version, internal, gauss = state["python"]
    random.setstate((int(version), tuple(int(x) for x in internal), gauss))


def seed_everything(seed: int) -> None:
    torch.manual_seed(seed)
    np.random.seed(seed % 2**32)
    random.seed(seed)


#: File names inside a run folder: the last checkpoint, and the policy of the best
#: periodic evaluation (written by the trainer with ``keep_best``).
CHECKPOINT_NAME = "checkpoint.pt"
BEST_POLICY_NAME = "best_policy.pt"
#: ``which`` values of :func:`policy_path`: the end of training, or the best evaluation.
POLICY_CHOICES = ("last", "best")


def policy_path(run: str, *, which: str = "last") -> str:
    """The file of a run's ``"last"`` (``checkpoint.pt``) or ``"best"`` (``best_policy.pt``)
    policy.

    Args:
        run: a run folder, or a file inside it (its checkpoint): ``"last"`` of a file is
            the file itself.
        which: one of :data:`POLICY_CHOICES`.

    Examples:
        >>> policy_path("runs/x"), policy_path("runs/x", which="best")
        ('runs/x/checkpoint.pt', 'runs/x/best_policy.pt')
        >>> policy_path("runs/x/checkpoint.pt", which="best")
        'runs/x/best_policy.pt'
    """
    if which not in POLICY_CHOICES:
        raise ValueError(f"which must be one of {POLICY_CHOICES}, got {which!r}")
    is_file = os.path.isfile(run) or run.endswith(".pt")
    folder = os.path.dirname(run) if is_file else run
    if which == "last":
        return run if is_file else os.path.join(folder, CHECKPOINT_NAME)
    return os.path.join(folder, BEST_POLICY_NAME)


def load_policy(checkpoint_path: str):
    """Rebuilds the actor of a training checkpoint (or of a best-policy file) and the run's
    configuration.

    Args:
        checkpoint_path: a ``checkpoint.pt`` (the whole agent) or a ``best_policy.pt``
            (the actor alone, ``{"config", "actor", ...}``).

    Returns:
        ``(actor, config)``: the trained SAC policy (a TorchRL ``ProbabilisticActor``)
        and the run's :class:`~torchrl_bier.training.config.TrainConfig` (what builds the
        matching evaluation env).

    Raises:
        FileNotFoundError, CheckpointError: as :func:`load_checkpoint`.
    """
    state = load_checkpoint(checkpoint_path)
    config = TrainConfig.from_dict(state["config"])
    agent = make_task_agent(config)
    if "actor" in state:
        agent.actor.load_state_dict(state["actor"])
    else:
        agent.load_state_dict(state["agent"])
    return agent.actor, config
