"""What a resumed run may change: the saved configuration against the requested one.

A run's checkpoint holds the configuration it was started with. ``torchrl-bier train
--resume`` compares it with the configuration it is asked to run: a difference in any
key that changes the learner (seed, learning rate, buffer, ...) is refused with a
:class:`ResumeConfigError` listing the keys (the CLI exits with status 2), because
continuing would make the run's record false. Only the keys of :data:`RESUMABLE_KEYS`
(length of the run, logging, evaluation, checkpoint period, where the run lives) may
change; those changes are recorded in the run's ``resumes.jsonl``. A saved configuration
that lacks a field added in a later version compares equal when the requested value is
that field's default.

Examples:
    >>> from torchrl_bier.training.config import get_preset
    >>> saved = get_preset("uuv-quick").to_dict()
    >>> requested = get_preset("uuv-quick")
    >>> requested.total_frames, requested.seed = 64_000, 5
    >>> sorted(config_differences(saved, requested))
    ['seed', 'total_frames']
    >>> check_resumable(saved, requested)
    Traceback (most recent call last):
    ...
    torchrl_bier.training.resume.ResumeConfigError: cannot resume this run with another
    configuration: seed (saved 0, requested 5)...
"""

from __future__ import annotations

import datetime
import json
import os
import subprocess
from typing import Any

from torchrl_bier.training.config import ConfigError, TrainConfig

__all__ = [
    "RESUMABLE_KEYS",
    "ResumeConfigError",
    "config_differences",
    "check_resumable",
    "record_resume",
    "code_version",
]

#: Keys that may differ between a run's saved configuration and its resumed one.
RESUMABLE_KEYS = (
    "total_frames",
    "total_episodes",
    "progress",
    "tensorboard",
    "log_dir",
    "run_name",
    "eval_every_frames",
    "eval_episodes",
    "keep_best",
    "checkpoint_every_updates",
)


class ResumeConfigError(ConfigError):
    """A resume was asked with a configuration that differs from the run's in learner keys
    (a :class:`~torchrl_bier.training.config.ConfigError`: the command line exits with status 2)."""


def _flatten(data: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out = {}
    for key, value in data.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(_flatten(value, f"{name}."))
        else:
            out[name] = tuple(value) if isinstance(value, list) else value
    return out


def config_differences(
    saved: dict[str, Any], requested: TrainConfig
) -> dict[str, tuple[Any, Any]]:
    """``{dotted key: (saved value, requested value)}`` for every key that differs.

    A key missing from ``saved`` (a field added later) counts as equal when the
    requested value is the field's default.
    """
    mine = _flatten(requested.to_dict())
    theirs = _flatten(saved)
    defaults = _flatten(TrainConfig().to_dict())
    diff = {}
    for key, value in mine.items():
        old = theirs[key] if key in theirs else defaults.get(key, value)
        if old != value:
            diff[key] = (old, value)
    for key in theirs.keys() - mine.keys():  # a field that no longer exists
        diff[key] = (theirs[key], None)
    return diff


def check_resumable(
    saved: dict[str, Any], requested: TrainConfig
) -> dict[str, tuple[Any, Any]]:
    """Raises :class:`ResumeConfigError` unless only :data:`RESUMABLE_KEYS` differ;
    returns those."""
    diff = config_differences(saved, requested)
    refused = {k: v for k, v in diff.items() if k not in RESUMABLE_KEYS}
    if refused:
        listed = ", ".join(
            f"{k} (saved {a!r}, requested {b!r})"
            for k, (a, b) in sorted(refused.items())
        )
        raise ResumeConfigError(
            f"cannot resume this run with another configuration: {listed}. Resume with "
            "the run's own "
            f"settings (see its config.json), or start a new run (another run_name). Keys that may "
            f"change on resume: {', '.join(RESUMABLE_KEYS)}."
        )
    return diff


def code_version() -> str:
    """The git commit of the package's checkout (``"unknown"`` outside a git checkout)."""
    here = os.path.dirname(os.path.abspath(__file__))
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=here,
            capture_output=True,
            text=True,
            timeout=5,
        )
        commit = out.stdout.strip()
        if out.returncode != 0 or not commit:
            return "unknown"
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=here,
            capture_output=True,
            text=True,
            timeout=5,
        ).stdout.strip()
        return commit + ("+dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def record_resume(
    run_dir: str,
    *,
    changed: dict[str, tuple[Any, Any]],
    frames: int,
    saved_commit: str | None,
) -> None:
    """Appends one line to ``<run_dir>/resumes.jsonl``: when, at which frame, what
    changed, on which code."""
    commit = code_version()
    entry = {
        "time": datetime.datetime.now(datetime.timezone.utc).isoformat(
            timespec="seconds"
        ),
        "frames": frames,
        "changed": {
            k: {"saved": a, "requested": b} for k, (a, b) in sorted(changed.items())
        },
        "commit": commit,
        "commit_at_start": saved_commit,
        "same_code": saved_commit == commit,
    }
    os.makedirs(run_dir, exist_ok=True)
    with open(os.path.join(run_dir, "resumes.jsonl"), "a") as f:
        f.write(json.dumps(entry, default=str) + "\n")
