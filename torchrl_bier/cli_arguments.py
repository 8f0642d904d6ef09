"""The argparse types of the ``torchrl-bier`` console script: each checks one argument
where it is parsed, so that a bad value ends with one line naming the argument and what it
accepts (:class:`ArgumentParser`, exit status 2), before any work starts.

Examples:
    >>> int_type(1)("3")
    3
    >>> run_spec("BIER=.")
    ('BIER', ['.'])
    >>> reference("PID=0.8")
    ('PID', 0.8)
    >>> parser = ArgumentParser(prog="demo")
    >>> _ = parser.add_argument("--episodes", type=int_type(1))
    >>> parser.parse_args(["--episodes", "0"])
    Traceback (most recent call last):
    ...
    SystemExit: 2
"""

from __future__ import annotations

import argparse
import os


class ArgumentParser(argparse.ArgumentParser):
    """argparse's parser whose error is one line (``prog: error: argument --x: ...``),
    exit status 2; its sub-commands' parsers are of this class too."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def int_type(minimum: int, maximum: int | None = None):
    """An argparse type: an integer in ``[minimum, maximum]``."""

    def integer(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = None
        if (
            value is None
            or value < minimum
            or (maximum is not None and value > maximum)
        ):
            allowed = (
                f">= {minimum}" if maximum is None else f"in [{minimum}, {maximum}]"
            )
            raise argparse.ArgumentTypeError(
                f"must be an integer {allowed}, got {text!r}"
            )
        return value

    return integer


def scenario(text: str) -> str:
    """An argparse type: one scenario name."""
    from torchrl_bier.envs.scenarios import SCENARIOS

    if text not in SCENARIOS:
        raise argparse.ArgumentTypeError(
            f"must be one of {tuple(SCENARIOS)}, got {text!r}"
        )
    return text


def override(text: str) -> str:
    """An argparse type: a ``key=value`` override (the key is checked by the config)."""
    key, eq, _ = text.partition("=")
    if not eq or not key.strip() or not key.replace(".", "").replace("_", "").isalnum():
        raise argparse.ArgumentTypeError(
            f"must be KEY=VALUE (e.g. buffer.kind=cer), got {text!r}"
        )
    return text


def existing_path(text: str) -> str:
    """An argparse type: a file or folder that exists."""
    if not text or not os.path.exists(text):
        raise argparse.ArgumentTypeError(
            f"must be an existing run folder or checkpoint file, got {text!r} (not found)"
        )
    return text


def shipped_policy(text: str) -> str:
    """An argparse type: the name of a policy shipped with the package."""
    from torchrl_bier.training.policies import shipped_policies

    names = shipped_policies()
    if text not in names:
        raise argparse.ArgumentTypeError(
            f"must be a shipped policy, one of {tuple(names)}, got {text!r}"
        )
    return text


def label(text: str) -> str:
    """An argparse type: a non-empty name."""
    if not text.strip():
        raise argparse.ArgumentTypeError(f"must be a non-empty name, got {text!r}")
    return text


def metric(text: str) -> str:
    """An argparse type: a logged scalar's name, e.g. ``episode/norm_return``."""
    parts = text.split("/")
    if not all(p and p.replace("_", "").replace("-", "").isalnum() for p in parts):
        raise argparse.ArgumentTypeError(
            f"must be a logged scalar's name such as episode/norm_return, got {text!r}"
        )
    return text


def optional_metric(text: str) -> str:
    """An argparse type: ``''`` (none) or a logged scalar's name."""
    return text if text == "" else metric(text)


def run_spec(text: str) -> tuple[str, list[str]]:
    """An argparse type: ``LABEL=DIR[,DIR...]`` or a run folder (labelled by its name),
    every folder existing; returns ``(label, folders)``."""
    label, eq, dirs = text.partition("=")
    folders = [d for d in (dirs if eq else text).split(",") if d]
    missing = [d for d in folders if not os.path.isdir(d)]
    if (eq and not label) or not folders or missing:
        raise argparse.ArgumentTypeError(
            f"must be LABEL=DIR[,DIR...] or a run folder, every folder existing, got "
            f"{text!r}" + (f" ({', '.join(missing)} not found)" if missing else "")
        )
    return (label if eq else os.path.basename(text.rstrip("/"))), folders


def reference(text: str) -> tuple[str, float]:
    """An argparse type: ``LABEL=NUMBER`` (a finite number)."""
    label, _, value = text.partition("=")
    try:
        number = float(value)
    except ValueError:
        number = float("nan")
    if not label or number != number or number in (float("inf"), float("-inf")):
        raise argparse.ArgumentTypeError(f"must be LABEL=NUMBER, got {text!r}")
    return label, number


def folder(text: str) -> str:
    """An argparse type: a folder to write into (created if missing)."""
    if not text or (os.path.exists(text) and not os.path.isdir(text)):
        raise argparse.ArgumentTypeError(
            f"must be a folder to write into, got {text!r}"
            + (" (an existing file)" if text else "")
        )
    return text


def png(text: str) -> str:
    """An argparse type: the path of a PNG file to write."""
    if not text.lower().endswith(".png") or os.path.isdir(text):
        raise argparse.ArgumentTypeError(
            f"must be the path of a .png file to write, got {text!r}"
        )
    return text


def scenarios(text: str) -> list[str]:
    """An argparse type: comma-separated scenario names, each checked."""
    from torchrl_bier.envs.scenarios import SCENARIOS

    names = [name.strip() for name in text.split(",") if name.strip()]
    unknown = [name for name in names if name not in SCENARIOS]
    if unknown or not names:
        raise argparse.ArgumentTypeError(
            f"must be a comma-separated list of {tuple(SCENARIOS)}, got {text!r}"
        )
    return names
