"""The two command lines a study runs: ``torchrl-bier train`` of a run, ``torchrl-bier evaluate``.

Examples:
    >>> from experiments.runner.grids import STUDIES
    >>> run = STUDIES["uuv-main"].runs[0]
    >>> train_command(run, log_dir="runs/studies/x", resume=True, base=["torchrl-bier"])[:6]
    ['torchrl-bier', '--threads', '1', 'train', '--preset', 'uuv-study']
    >>> evaluate_command(out="o", base=["torchrl-bier"])[3:5]
    ['evaluate', '--fixed-pid']
    >>> evaluate_command(out="o", base=["b"], checkpoint="c.pt", which="best")[4:8]
    ['--checkpoint', 'c.pt', '--label', 'policy']
    >>> evaluate_command(out="o", base=["b"], checkpoint="c.pt", which="best")[8:10]
    ['--which', 'best']
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from .grids import UUV_EVAL_EPISODES, UUV_EVAL_SCENARIOS, UUV_EVAL_SEED, Run

#: How a command names the Python interpreter: so it is recorded (``run_meta.json``, the
#: logs), free of this machine's paths; :func:`executable` runs it as the interpreter that
#: runs the study.
PYTHON = "python"


def default_base() -> list[str]:
    """The ``torchrl-bier`` console script, as ``python -m torchrl_bier.cli``."""
    return [PYTHON, "-m", "torchrl_bier.cli"]


def executable(cmd: Sequence[str]) -> list[str]:
    """``cmd`` as it runs: :data:`PYTHON` replaced by the running interpreter.

    Examples:
        >>> executable(["nice", "-n", "10", PYTHON, "-m", "m"])[3] == sys.executable
        True
    """
    return [sys.executable if part == PYTHON else part for part in cmd]


def train_command(
    run: Run, *, log_dir: str, resume: bool, base: Sequence[str]
) -> list[str]:
    """``torchrl-bier --threads 1 train --preset P [--resume] <overrides> seed= log_dir=
    run_name= progress=false``: the run's folder is ``<log_dir>/<run.label>``."""
    cmd = [*base, "--threads", "1", "train", "--preset", run.preset]
    if resume:
        cmd.append("--resume")
    return cmd + [
        *run.overrides,
        f"seed={run.seed}",
        f"log_dir={log_dir}",
        f"run_name={run.label}",
        "progress=false",
    ]


def evaluate_command(
    *,
    out: str,
    base: Sequence[str],
    checkpoint: str | None = None,
    label: str | None = None,
    scenarios: Sequence[str] = UUV_EVAL_SCENARIOS,
    episodes: int = UUV_EVAL_EPISODES,
    seed: int = UUV_EVAL_SEED,
    terminate_on_success: bool = False,
    which: str = "last",
    simulator_pid: bool = False,
) -> list[str]:
    """``torchrl-bier evaluate`` of one checkpoint (of the fixed PID when ``checkpoint`` is
    None), writing ``table1.csv`` and ``table1.md`` under ``out``.

    ``which="best"``: the run's best periodic-evaluation policy instead of its last;
    ``simulator_pid``: the fixed PID's table also holds the UUV Simulator's PID (same
    episodes)."""
    cmd = [*base, "--threads", "1", "evaluate"]
    cmd += (
        ["--checkpoint", checkpoint, "--label", label or "policy"]
        if checkpoint
        else ["--fixed-pid"]
    )
    if checkpoint and which != "last":
        cmd += ["--which", which]
    if simulator_pid:
        cmd.append("--simulator-pid")
    cmd += ["--scenarios", ",".join(scenarios), "--episodes", str(episodes)]
    cmd += ["--seed", str(seed), "--out", out]
    if terminate_on_success:
        cmd.append("--terminate-on-success")
    return cmd


def niced(cmd: Sequence[str], level: int | None) -> list[str]:
    """``nice -n <level> <cmd>`` (``cmd`` itself when ``level`` is None)."""
    return ["nice", "-n", str(level), *cmd] if level is not None else list(cmd)


def variant_label(variant: str) -> str:
    """The controller's name in a run's Table 1 (``SAC+BIER``, ``SAC+B1-SEQ8``, ...)."""
    return f"SAC+{variant.upper()}"
