"""The study runner: named grids of training runs, run two at a time, resumable, results committed.

A *study* is a named list of runs; a *run* is a preset, ``key=value`` overrides, a seed and a
label. The grids are data (:data:`STUDIES`, built from the constants below). For each run the
runner

1. trains it with ``torchrl-bier --threads 1 train --preset P [--resume] ... seed=S
   log_dir=runs/studies/<study> run_name=<label> progress=false`` in a subprocess
   (``OMP_NUM_THREADS=1``, ``nice -n 10``), with ``--resume`` whenever the run folder holds a
   checkpoint, so a study killed at any point continues where it stopped;
2. UUV runs: evaluates the final checkpoint with ``torchrl-bier evaluate`` on baseline and
   S1-S6, 500 episodes each, with the same seed for every run (:data:`UUV_EVAL_SEED`), so
   every controller faces the same episodes (MuJoCo runs: the trainer's periodic deterministic
   evaluation is the record);
3. copies the small outputs (``config.json``, ``summary.json``, ``resumes.jsonl``, the CSV logs,
   the evaluation table) to ``docs/results/<study>/<label>/`` with ``run_meta.json``: wall time
   of every attempt (also of attempts that were killed), machine, git commit, commands;
4. with ``--git-commit``, commits that folder alone.

A run whose result folder holds a complete ``run_meta.json`` is skipped. A UUV study also
evaluates the fixed-pole PID once, on the same episodes (``docs/results/<study>/fixed-pid/``),
and on the training distribution with episodes ending at success, the reading of the training
curves (``fixed-pid/train-ends-at-success/``). Checkpoints and replay buffers stay under
``runs/studies/<study>/`` (git-ignored).

A working session ends at a fixed time: ``--start-until HH:MM`` starts no run after that time,
``--finish-by HH:MM`` starts no run that runs like it (same preset and length, already finished)
say would end after then (a run of unmeasured cost is charged ``--unmeasured-cost MIN``, a pilot's
figure, or else starts while it is earlier), and ``kill -USR1 <runner>`` drains the queue now;
either way the runs going finish and land, and
the runs not started are reported as ``deferred`` (``kill <runner>`` instead stops the runs going,
which resume from their checkpoints on this machine).

Usage::

    .venv/bin/python experiments/study.py --list
    .venv/bin/python experiments/study.py --study hopper --dry-run
    .venv/bin/python experiments/study.py --study uuv-main --jobs 2 --git-commit
    .venv/bin/python experiments/study.py --study pendulums --jobs 2 --only 'ip-*'
    .venv/bin/python experiments/study.py --study uuv-main pendulums hopper --jobs 2 --git-commit  # one queue
    .venv/bin/python experiments/study.py --study hopper --jobs 2 --git-commit --start-until 23:30
    .venv/bin/python experiments/study.py --study hopper walker-cheetah --jobs 2 --git-commit --finish-by 09:00

Examples:
    >>> study = STUDIES["uuv-main"]
    >>> len(study.runs), study.runs[0].label, study.is_uuv
    (10, 'uuv-bier-seed0', True)
    >>> run = STUDIES["uuv-b1-ablation"].run("uuv-b1-seq4-seed1")
    >>> run.variant, run.seed, run.overrides[-1]
    ('b1-seq4', 1, 'buffer.sequence_length=4')
    >>> train_command(run, log_dir="runs/studies/x", resume=True, base=["torchrl-bier"])[:6]
    ['torchrl-bier', '--threads', '1', 'train', '--preset', 'uuv-study']
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import fnmatch
import json
import math
import os
import platform
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ThreadPoolExecutor, as_completed

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from reporting.results import (
    load_study,  # noqa: E402  (the finished runs, as the report reads them)
)

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEFAULT_RESULTS = os.path.join("docs", "results")
DEFAULT_RUNS = os.path.join("runs", "studies")

# --------------------------------------------------------------------------------------------
# The grids' constants (change a length here, in one place; a finished run is not re-run)
# --------------------------------------------------------------------------------------------
#: The UUV preset of every UUV grid (its length is the preset's, chosen from a measured pilot).
UUV_PRESET = "uuv-study"
#: Table 1 of every UUV run and of the fixed PID: these scenarios, episodes and seed (the same
#: episodes for every controller; the seed differs from every training and periodic-evaluation seed).
UUV_EVAL_SCENARIOS = ("baseline", "s1", "s2", "s3", "s4", "s5", "s6")
UUV_EVAL_EPISODES = 500
UUV_EVAL_SEED = 2023
#: The fixed PID on the training distribution with episodes ending at success (the reading of
#: the training episodes' curves), for the learning curves' dashed line.
PID_TRAIN_EVAL_SEED = 2024
#: The B1 ablation's runs are shorter than the main grid's (uuv-study: 240,000 steps, ~45 min):
#: this many steps (128 episodes' worth of 16 vehicles, ~12 min; a multiple of 500, 800, 1000 and
#: 16,000, so it fits the frames_per_batch of every UUV preset), episodes unbounded, and a
#: deterministic evaluation every 8,000 steps (8 points along the curve instead of 4).
B1_ABLATION_TOTAL_FRAMES = 64_000
B1_ABLATION_EVAL_EVERY = 8_000
#: MuJoCo lengths, sized from a measured pilot (experiments/README.md): ~75 updates/s on one
#: core of this machine, one update per step after the presets' 10k random warm-up steps.
HOPPER_TOTAL_FRAMES = 100_000  # ~22 min a run
HOPPER_B1_ABLATION_TOTAL_FRAMES = 50_000  # ~10 min a run
PENDULUM_TOTAL_FRAMES = {
    "inverted-pendulum": 30_000,  # ~5 min a run
    "inverted-double-pendulum": 50_000,
}  # ~10 min a run
WALKER_CHEETAH_TOTAL_FRAMES = 100_000  # ~22 min a run
#: Every MuJoCo run: a checkpoint every 10k updates (~2 min of a run lost at most when killed).
MUJOCO_COMMON = ("checkpoint_every_updates=10000",)
PENDULUM_EVAL_EVERY = 5_000

#: Short task names used in run labels.
TASK_SHORT = {
    "uuv-study": "uuv",
    "uuv-paper": "uuv",
    "uuv-quick": "uuv",
    "hopper": "hopper",
    "inverted-pendulum": "ip",
    "inverted-double-pendulum": "idp",
    "walker2d": "walker2d",
    "halfcheetah": "halfcheetah",
}

#: Buffer variants: name -> overrides. ``b1-seq8`` equals ``b1`` with the default sequence rule.
VARIANTS: dict[str, tuple[str, ...]] = {
    "bier": ("buffer.kind=bier",),
    "cer": ("buffer.kind=cer",),
    "uniform": ("buffer.kind=uniform",),
    "b1": ("buffer.kind=b1",),
    "b2": ("buffer.kind=b2",),
    "b1-seq4": (
        "buffer.kind=b1",
        "buffer.recency=sequences",
        "buffer.sequence_length=4",
    ),
    "b1-seq8": (
        "buffer.kind=b1",
        "buffer.recency=sequences",
        "buffer.sequence_length=8",
    ),
    "b1-seq16": (
        "buffer.kind=b1",
        "buffer.recency=sequences",
        "buffer.sequence_length=16",
    ),
    "b1-ere": ("buffer.kind=b1", "buffer.recency=ere"),
    "b1-exponential": ("buffer.kind=b1", "buffer.recency=exponential"),
    "b1-uniform": ("buffer.kind=b1", "buffer.recency=uniform"),
}
B1_RULES = ("b1-seq4", "b1-seq8", "b1-seq16", "b1-ere", "b1-exponential", "b1-uniform")

#: The paper's literal reading (the success step pays the bonus and ends the episode; the action is
#: the 18 poles), pinned in the grids that ran under it before the presets' default changed.
LITERAL_READING = ("task.success_mode=terminate", "action_mode=absolute")
#: The objective pilot's readings (issue "A learned controller that beats the tuned PID"): BIER under
#: each success reading (``task.success_mode``) and action mode, ``<reading>-<action mode>``.
OBJECTIVE_VARIANTS: dict[str, tuple[str, ...]] = {
    f"{mode.replace('_', '-')}-{action}": (
        "buffer.kind=bier",
        f"task.success_mode={mode}",
        f"action_mode={action}",
    )
    for mode, action in (
        ("continue", "residual"),
        ("terminal_value", "residual"),
        ("continue", "absolute"),
        ("terminal_value", "absolute"),
        ("terminate", "absolute"),
    )
}
VARIANTS.update(OBJECTIVE_VARIANTS)
#: A smaller residual scale (kappa = ln 1.5: an action of +-1 scales a pole by 1.5): the remedy the pilot's
#: diagnostics point to (the learned residual moved the poles by ~1.8x where the headroom needs small changes).
VARIANTS["terminal-value-residual-k-ln1.5"] = (
    *OBJECTIVE_VARIANTS["terminal-value-residual"],
    "residual_scale=0.4054651",
)
#: The pilot's runs are the B1 ablation's length (64,000 steps, evaluation every 8,000).
OBJECTIVE_PILOT_TOTAL_FRAMES = 64_000
#: The reading the pilot found to learn best (its highest mean Table-1 baseline score over seeds),
#: with which BIER and CER are compared again (``uuv-objective-main``), at the pilot's length.
OBJECTIVE_MAIN_VARIANT = "terminal-value-residual"
OBJECTIVE_LENGTH = (
    f"total_frames={OBJECTIVE_PILOT_TOTAL_FRAMES}",
    "total_episodes=0",
    f"eval_every_frames={B1_ABLATION_EVAL_EVERY}",
)


@dataclasses.dataclass(frozen=True)
class Run:
    """One training run of a study.

    Attributes:
        label: unique within its study; the run folder's name (``run_name``) and the result
            folder's name.
        preset: the trainer preset (``torchrl-bier train --preset``).
        seed: the run's seed.
        variant: the buffer variant (a key of :data:`VARIANTS` or any name); with ``preset`` it
            names the cell the report pools seeds in.
        overrides: ``key=value`` overrides, applied in order (the seed, log folder and run name
            are added by the runner).
    """

    label: str
    preset: str
    seed: int
    variant: str
    overrides: tuple[str, ...] = ()

    @property
    def is_uuv(self) -> bool:
        return self.preset.startswith("uuv")


@dataclasses.dataclass(frozen=True)
class Study:
    """A named grid of runs (see :data:`STUDIES`)."""

    name: str
    description: str
    runs: tuple[Run, ...]

    def __post_init__(self) -> None:
        labels = [r.label for r in self.runs]
        dup = sorted({x for x in labels if labels.count(x) > 1})
        if dup:
            raise ValueError(
                f"study {self.name!r}: run labels must be unique, repeated: {dup}."
            )

    @property
    def is_uuv(self) -> bool:
        return any(r.is_uuv for r in self.runs)

    def run(self, label: str) -> Run:
        for r in self.runs:
            if r.label == label:
                return r
        raise KeyError(f"study {self.name!r} has no run {label!r}.")


def grid(
    preset: str,
    variants: Iterable[str],
    seeds: Iterable[int],
    common: Sequence[str] = (),
) -> tuple[Run, ...]:
    """The runs of ``variants x seeds`` on one preset, labelled ``<task>-<variant>-seed<S>``.

    Seed-major order (every variant of seed 0, then of seed 1, ...): a study stopped half-way
    leaves complete seeds of every cell rather than all seeds of the first cells. ``common``
    overrides come before the variant's own (so a variant's setting wins).

    Examples:
        >>> [r.label for r in grid("hopper", ["bier", "cer"], [0, 1])]
        ['hopper-bier-seed0', 'hopper-cer-seed0', 'hopper-bier-seed1', 'hopper-cer-seed1']
    """
    short = TASK_SHORT.get(preset, preset)
    return tuple(
        Run(
            label=f"{short}-{v}-seed{s}",
            preset=preset,
            seed=s,
            variant=v,
            overrides=(*common, *VARIANTS[v]),
        )
        for s in seeds
        for v in variants
    )


def _study(name: str, description: str, *runs: Iterable[Run]) -> Study:
    return Study(
        name=name,
        description=description,
        runs=tuple(r for group in runs for r in group),
    )


_B1_ABLATION_LEN = (
    f"total_frames={B1_ABLATION_TOTAL_FRAMES}",
    "total_episodes=0",
    f"eval_every_frames={B1_ABLATION_EVAL_EVERY}",
    *LITERAL_READING,
)
#: The ablation's BIER cell keeps the B1 sequence length it began with (the default became 16
#: from the ablation's first three seeds).
ABLATION_BIER_SEQUENCE_LENGTH = "buffer.sequence_length=8"

STUDIES: dict[str, Study] = {
    s.name: s
    for s in (
        _study(
            "uuv-b1-ablation",
            "B1's replay rule on the UUV (B1 alone: trajectory sequences of 4, 8, 16, ERE single rows, "
            "exponential, uniform) and BIER with B1 sequences of 8 (the default when the ablation began); shortened runs.",
            *(
                (
                    *grid(UUV_PRESET, B1_RULES, [s], _B1_ABLATION_LEN),
                    # BIER as it ran when the ablation began (B1 sequences of 8, the provisional default
                    # then; pinned so that later seeds of the cell equal its first ones)
                    *grid(
                        UUV_PRESET,
                        ["bier"],
                        [s],
                        (*_B1_ABLATION_LEN, ABLATION_BIER_SEQUENCE_LENGTH),
                    ),
                )
                for s in range(5)
            ),
        ),
        _study(
            "uuv-objective-pilot",
            "BIER under the three success readings (terminate: the literal text; continue: full-horizon "
            "episodes, bonus once; terminal_value: the bonus plus C1 x steps left) with absolute poles, and "
            "continue / terminal_value with residual poles (a = 0 is the tuned PID); 2 seeds, 64,000 steps.",
            grid(UUV_PRESET, list(OBJECTIVE_VARIANTS), [0, 1], OBJECTIVE_LENGTH),
        ),
        _study(
            "uuv-objective-main",
            f"BIER vs CER (5 seeds each) under the reading the pilot found to learn best ({OBJECTIVE_MAIN_VARIANT}), "
            "64,000 steps.",
            grid(
                UUV_PRESET,
                ["bier", "cer"],
                range(5),
                (*OBJECTIVE_LENGTH, *OBJECTIVE_VARIANTS[OBJECTIVE_MAIN_VARIANT][1:]),
            ),
        ),
        _study(
            "uuv-objective-scale",
            "BIER, terminal_value, residual poles with kappa = ln 1.5 instead of ln 3; 2 seeds, the pilot's length.",
            grid(
                UUV_PRESET,
                ["terminal-value-residual-k-ln1.5"],
                [0, 1],
                OBJECTIVE_LENGTH,
            ),
        ),
        _study(
            "uuv-main",
            "The paper's comparison on the UUV: BIER vs CER, 5 seeds (uuv-study preset).",
            grid(UUV_PRESET, ["bier", "cer"], range(5), LITERAL_READING),
        ),
        _study(
            "uuv-uniform",
            "Uniform replay on the UUV, 3 seeds (uuv-study preset), Table 1's third column.",
            grid(UUV_PRESET, ["uniform"], range(3), LITERAL_READING),
        ),
        _study(
            "hopper",
            "The paper's Hopper ablation: BIER, CER, B1 alone, B2 alone; 3 seeds.",
            grid(
                "hopper",
                ["bier", "cer", "b1", "b2"],
                range(3),
                (f"total_frames={HOPPER_TOTAL_FRAMES}", *MUJOCO_COMMON),
            ),
        ),
        _study(
            "hopper-b1-ablation",
            "B1's replay rule on Hopper (B1 alone), 2 seeds, shortened runs.",
            grid(
                "hopper",
                B1_RULES,
                [0, 1],
                (f"total_frames={HOPPER_B1_ABLATION_TOTAL_FRAMES}", *MUJOCO_COMMON),
            ),
        ),
        _study(
            "pendulums",
            "InvertedPendulum-v5 and InvertedDoublePendulum-v5: BIER vs CER, 3 seeds.",
            *(
                grid(
                    p,
                    ["bier", "cer"],
                    range(3),
                    (
                        f"total_frames={n}",
                        f"eval_every_frames={PENDULUM_EVAL_EVERY}",
                        *MUJOCO_COMMON,
                    ),
                )
                for p, n in PENDULUM_TOTAL_FRAMES.items()
            ),
        ),
        _study(
            "walker-cheetah",
            "Walker2d-v5 and HalfCheetah-v5: BIER vs CER, 3 seeds.",
            *(
                grid(
                    p,
                    ["bier", "cer"],
                    range(3),
                    (f"total_frames={WALKER_CHEETAH_TOTAL_FRAMES}", *MUJOCO_COMMON),
                )
                for p in ("walker2d", "halfcheetah")
            ),
        ),
    )
}

PID_LABEL = "fixed-pid"  # the result folder of a UUV study's fixed-PID evaluation
PID_TRAIN_SUBDIR = "train-ends-at-success"
RUN_FILES = ("config.json", "summary.json", "resumes.jsonl")


# --------------------------------------------------------------------------------------------
# Commands
# --------------------------------------------------------------------------------------------
def default_base() -> list[str]:
    """The ``torchrl-bier`` console script of the running interpreter."""
    return [sys.executable, "-m", "torchrl_bier.cli"]


def train_command(
    run: Run, *, log_dir: str, resume: bool, base: Sequence[str]
) -> list[str]:
    """``torchrl-bier --threads 1 train --preset P [--resume] <overrides> seed= log_dir= run_name= progress=false``."""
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
) -> list[str]:
    """``torchrl-bier evaluate`` of one checkpoint (or of the fixed PID when ``checkpoint`` is None)."""
    cmd = [*base, "--threads", "1", "evaluate"]
    cmd += (
        ["--checkpoint", checkpoint, "--label", label or "policy"]
        if checkpoint
        else ["--fixed-pid"]
    )
    cmd += [
        "--scenarios",
        ",".join(scenarios),
        "--episodes",
        str(episodes),
        "--seed",
        str(seed),
        "--out",
        out,
    ]
    if terminate_on_success:
        cmd.append("--terminate-on-success")
    return cmd


#: The overrides that set how long a run is (and hence what it costs); the buffer's do not.
LENGTH_KEYS = (
    "total_frames",
    "total_episodes",
    "eval_every_frames",
    "eval_episodes",
    "num_envs",
    "utd_ratio",
)


def length_overrides(overrides: Iterable[str]) -> tuple[str, ...]:
    """The ``key=value`` overrides among :data:`LENGTH_KEYS`, sorted (two runs of one preset with the
    same ones cost about the same, whatever their buffer).

    Examples:
        >>> length_overrides(["buffer.kind=cer", "total_frames=100000", "checkpoint_every_updates=10000"])
        ('total_frames=100000',)
    """
    return tuple(sorted(o for o in overrides if o.split("=", 1)[0] in LENGTH_KEYS))


def _total_frames(overrides: Iterable[str]) -> int | None:
    """The ``total_frames=N`` override's N (the last one wins, as in the trainer), else None."""
    value = None
    for o in overrides:
        key, _, v = o.partition("=")
        if key == "total_frames":
            try:
                value = int(float(v))
            except ValueError:
                value = None
    return value


def _without_frames(length: Sequence[str]) -> tuple[str, ...]:
    return tuple(o for o in length if not o.startswith("total_frames="))


def _variant_label(variant: str) -> str:
    """The controller's name in a run's Table 1 (``SAC+BIER``, ``SAC+B1-SEQ8``, ...)."""
    return f"SAC+{variant.upper()}"


# --------------------------------------------------------------------------------------------
# The machine and the code
# --------------------------------------------------------------------------------------------
def machine_info() -> dict[str, object]:
    """Hostname, CPU model, core count, OS and Python of this machine."""
    cpu = platform.processor() or "unknown"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return {
        "hostname": socket.gethostname(),
        "cpu_model": cpu,
        "cpu_count": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
    }


def git_state(cwd: str) -> dict[str, object]:
    """``{"commit": HEAD or "unknown", "dirty": uncommitted changes to tracked files}``."""
    try:
        head = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=cwd,
            capture_output=True,
            text=True,
            timeout=10,
        )
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=cwd,
            capture_output=True,
            text=True,
            timeout=10,
        )
        if head.returncode != 0:
            return {"commit": "unknown", "dirty": None}
        return {"commit": head.stdout.strip(), "dirty": bool(dirty.stdout.strip())}
    except (OSError, subprocess.SubprocessError):
        return {"commit": "unknown", "dirty": None}


def _tail(path: str, n: int) -> list[str]:
    """The last ``n`` non-empty lines of a text file (``[]`` if it is missing)."""
    try:
        with open(path, errors="replace") as f:
            lines = [line.rstrip("\n") for line in f if line.strip()]
    except OSError:
        return []
    return lines[-n:]


def _now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


def _read_json(path: str):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def _write_json(path: str, data) -> None:
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(data, f, indent=2, default=str)
        f.write("\n")
    os.replace(tmp, path)


# --------------------------------------------------------------------------------------------
# The runner
# --------------------------------------------------------------------------------------------
class RunBusy(RuntimeError):
    """The run's previous attempt is still running."""


def _alive(pid, command: Sequence[str]) -> bool:
    """Whether process ``pid`` exists and runs ``command`` (its ``run_name=``/``--out`` argument)."""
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


@dataclasses.dataclass
class Outcome:
    """What happened to one job: ``status`` is ``"done"``, ``"skipped"`` (already done),
    ``"failed"`` or ``"deferred"`` (not started: the queue was drained, see :func:`run_studies`)."""

    label: str
    status: str
    wall_s: float = 0.0
    message: str = ""


class StudyRunner:
    """Runs the jobs of a :class:`Study` (see the module docstring).

    Args:
        study: the grid.
        repo: the repository root (commands run there; relative paths are relative to it).
        results_root: where result folders go (``docs/results``; the study's are under ``<study>/``).
        runs_root: where run folders (checkpoints) go (``runs/studies``).
        jobs: runs trained at the same time.
        base: the command that starts ``torchrl-bier`` (default: this interpreter's); tests pass
            a stand-in that speaks the same command line.
        nice: ``nice`` level of the subprocesses (None: not niced).
        git_commit: commit each finished result folder (only its paths).
        eval_episodes, eval_scenarios, eval_seed: the UUV evaluation (Table 1) of every run and
            of the fixed PID.
        heartbeat_s: how often a running attempt records that it is alive (its wall time when the
            runner itself is killed).
        echo: where progress lines go (default: tqdm's ``write``).
    """

    def __init__(
        self,
        study: Study,
        *,
        repo: str = REPO,
        results_root: str = DEFAULT_RESULTS,
        runs_root: str = DEFAULT_RUNS,
        jobs: int = 2,
        base: Sequence[str] | None = None,
        nice: int | None = 10,
        git_commit: bool = False,
        eval_episodes: int = UUV_EVAL_EPISODES,
        eval_scenarios: Sequence[str] = UUV_EVAL_SCENARIOS,
        eval_seed: int = UUV_EVAL_SEED,
        heartbeat_s: float = 30.0,
        echo: Callable[[str], None] | None = None,
    ) -> None:
        if not isinstance(jobs, int) or jobs < 1:
            raise ValueError(f"jobs must be an integer >= 1, got {jobs!r}.")
        if eval_episodes < 1:
            raise ValueError(f"eval_episodes must be >= 1, got {eval_episodes}.")
        self.study = study
        self.repo = os.path.abspath(repo)
        self.results_root = results_root
        self.results_dir = os.path.join(
            results_root, study.name
        )  # relative to repo when relative
        self.log_dir = os.path.join(runs_root, study.name)
        self.jobs = jobs
        self.base = list(base) if base is not None else default_base()
        self.nice = nice
        self.git_commit = git_commit
        self.eval_episodes = eval_episodes
        self.eval_scenarios = tuple(eval_scenarios)
        self.eval_seed = eval_seed
        self.heartbeat_s = heartbeat_s
        self.echo = echo
        self._git_lock = threading.Lock()
        self._procs: set[subprocess.Popen] = set()
        self._procs_lock = threading.Lock()
        self._stopping = False

    # ------------------------------------------------------------------ paths and states
    def _abs(self, path: str) -> str:
        return path if os.path.isabs(path) else os.path.join(self.repo, path)

    def _rel(self, path: str) -> str:
        """``path`` relative to the repository when it lies inside it (commands stay portable)."""
        rel = os.path.relpath(path, self.repo)
        return path if rel.startswith("..") else rel

    def run_dir(self, run: Run) -> str:
        return self._abs(os.path.join(self.log_dir, run.label))

    def result_dir(self, label: str) -> str:
        return self._abs(os.path.join(self.results_dir, label))

    def is_complete(self, label: str) -> bool:
        """The result folder holds a ``run_meta.json`` marked complete."""
        meta = _read_json(os.path.join(self.result_dir(label), "run_meta.json"))
        return bool(meta and meta.get("complete"))

    def training_finished(self, run: Run) -> bool:
        """The run folder holds ``summary.json`` written after its last checkpoint."""
        d = self.run_dir(run)
        summary, ckpt = (
            os.path.join(d, "summary.json"),
            os.path.join(d, "checkpoint.pt"),
        )
        if not os.path.isfile(summary):
            return False
        return not os.path.isfile(ckpt) or os.path.getmtime(
            summary
        ) >= os.path.getmtime(ckpt)

    def state(self, run: Run) -> str:
        """``"done"``, ``"trained"`` (evaluation/copy missing), ``"resume"`` (checkpoint) or ``"new"``."""
        if self.is_complete(run.label):
            return "done"
        if self.training_finished(run):
            return "trained"
        if os.path.isfile(os.path.join(self.run_dir(run), "checkpoint.pt")):
            return "resume"
        return "new"

    def selected(self, only: Sequence[str] | None = None) -> list[Run]:
        """The study's runs whose label matches one of the ``only`` glob patterns (all if None)."""
        if not only:
            return list(self.study.runs)
        runs = [
            r
            for r in self.study.runs
            if any(fnmatch.fnmatchcase(r.label, p) for p in only)
        ]
        if not runs:
            raise ValueError(
                f"--only {list(only)} matches no run of study {self.study.name!r} "
                f"(labels: {', '.join(r.label for r in self.study.runs)})."
            )
        return runs

    def measured_wall_s(self, label: str) -> float | None:
        """What a run of this study costs, from what finished runs took (read now, so runs that
        finish during a session inform the ones after them).

        The median train + evaluation wall time of the complete runs under ``results_root`` (any
        study) with the same preset and the same length (:func:`length_overrides`); failing that,
        of the runs of the same preset that differ only in ``total_frames``, scaled by the ratio of
        the frames (a slight over-estimate for a shorter run: the warm-up does not shrink). ``None``
        when nothing like it is measured, and for the fixed PID's evaluation (about a minute).
        Runs measured on another machine count as they are."""
        if label == PID_LABEL:
            return None
        run = self.study.run(label)
        length = length_overrides(run.overrides)
        frames = _total_frames(run.overrides)
        same, scaled = [], []
        root = self._abs(self.results_root)
        studies = sorted(os.listdir(root)) if os.path.isdir(root) else []
        for meta in (r.meta for name in studies for r in load_study(root, name)):
            if meta.get("preset") != run.preset:
                continue
            wall = float(meta.get("train_wall_s") or 0) + float(
                meta.get("eval_wall_s") or 0
            )
            if wall <= 0:
                continue
            theirs = length_overrides(meta.get("overrides") or ())
            if theirs == length:
                same.append(wall)
            elif (
                frames
                and meta.get("frames")
                and _without_frames(theirs) == _without_frames(length)
            ):
                scaled.append(wall * frames / float(meta["frames"]))
        walls = sorted(same or scaled)
        if not walls:
            return None
        mid = len(walls) // 2
        return walls[mid] if len(walls) % 2 else (walls[mid - 1] + walls[mid]) / 2

    def remaining_wall_s(self, label: str) -> float | None:
        """:meth:`measured_wall_s` less what the run has already done on this machine: a run that
        resumes is charged its cost less the wall time of its recorded training attempts (at least
        a tenth of the cost), a trained run whose copy or evaluation is missing a tenth."""
        cost = self.measured_wall_s(label)
        if cost is None:
            return None
        run = self.study.run(label)
        state = self.state(run)
        if state == "trained":
            return 0.1 * cost
        if state == "resume":
            done = sum(
                float(a.get("wall_s") or 0)
                for a in self._attempts(self.run_dir(run))
                if a.get("kind") == "train"
            )
            return max(cost - done, 0.1 * cost)
        return cost

    def train_command(self, run: Run) -> list[str]:
        resume = os.path.isfile(os.path.join(self.run_dir(run), "checkpoint.pt"))
        return self._niced(
            train_command(run, log_dir=self.log_dir, resume=resume, base=self.base)
        )

    def _niced(self, cmd: list[str]) -> list[str]:
        return ["nice", "-n", str(self.nice), *cmd] if self.nice is not None else cmd

    # ------------------------------------------------------------------ subprocesses
    def _env(self) -> dict[str, str]:
        env = dict(os.environ)
        env.update(OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
        return env

    def _call(
        self,
        cmd: list[str],
        log_path: str,
        on_tick: Callable[[int], None] | None = None,
    ) -> int:
        """Runs ``cmd`` in the repository with its output appended to ``log_path``; returns its status.
        ``on_tick(pid)`` is called at the start and every ``heartbeat_s`` while it runs."""
        os.makedirs(os.path.dirname(log_path), exist_ok=True)
        with open(log_path, "a") as log:
            log.write(f"\n# {_now()} $ {' '.join(cmd)}\n")
            log.flush()
            with self._procs_lock:
                if self._stopping:  # the study is being stopped: start nothing new
                    return -signal.SIGTERM
                proc = subprocess.Popen(
                    cmd,
                    cwd=self.repo,
                    env=self._env(),
                    stdout=log,
                    stderr=subprocess.STDOUT,
                    stdin=subprocess.DEVNULL,
                )
                self._procs.add(proc)
            if on_tick is not None:
                on_tick(proc.pid)
            try:
                while True:
                    try:
                        return proc.wait(timeout=self.heartbeat_s)
                    except subprocess.TimeoutExpired:
                        if on_tick is not None:
                            on_tick(proc.pid)
            finally:
                with self._procs_lock:
                    self._procs.discard(proc)

    def terminate_all(self) -> None:
        """Stops the subprocesses this runner started (their checkpoints let them resume)."""
        with self._procs_lock:
            self._stopping = True
            procs = list(self._procs)
        for p in procs:
            if p.poll() is None:
                p.terminate()
        for p in procs:
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()

    # ------------------------------------------------------------------ attempts
    @staticmethod
    def _close_stale_attempt(run_dir: str) -> None:
        """An attempt left open by a killed runner is recorded with its last heartbeat as its end.

        Raises :class:`RunBusy` when that attempt's process still runs (a runner of another
        session, or one whose runner was killed alone): the run is not started twice."""
        current = os.path.join(run_dir, "study_attempt.json")
        stale = _read_json(current)
        if stale is None:
            return
        if stale.get("hostname") == socket.gethostname() and _alive(
            stale.get("pid"), stale.get("command", [])
        ):
            raise RunBusy(f"already running in process {stale['pid']} (see {current})")
        stale.update(
            end=stale.get("last_seen", stale["start"]),
            rc=None,
            killed=True,
            wall_s=stale.get("last_seen_s", 0.0),
        )
        with open(os.path.join(run_dir, "study_attempts.jsonl"), "a") as f:
            f.write(json.dumps(stale) + "\n")
        os.remove(current)

    def _attempt(
        self, run_dir: str, kind: str, cmd: list[str], log_name: str
    ) -> tuple[int, float]:
        """Runs one attempt of ``cmd`` and records it in ``study_attempts.jsonl``."""
        os.makedirs(run_dir, exist_ok=True)
        self._close_stale_attempt(run_dir)
        current = os.path.join(run_dir, "study_attempt.json")
        t0 = time.perf_counter()
        record = {
            "kind": kind,
            "start": _now(),
            "command": cmd,
            **machine_info(),
            **git_state(self.repo),
        }

        def tick(pid: int | None = None) -> None:
            record.update(
                last_seen=_now(), last_seen_s=round(time.perf_counter() - t0, 1)
            )
            if pid is not None:
                record["pid"] = pid
            _write_json(current, record)

        tick()
        rc = self._call(cmd, os.path.join(run_dir, log_name), on_tick=tick)
        wall = time.perf_counter() - t0
        record.update(end=_now(), rc=rc, killed=False, wall_s=round(wall, 1))
        for key in ("last_seen", "last_seen_s", "pid"):
            record.pop(key, None)
        with open(os.path.join(run_dir, "study_attempts.jsonl"), "a") as f:
            f.write(json.dumps(record) + "\n")
        os.remove(current)
        return rc, wall

    @staticmethod
    def _attempts(run_dir: str) -> list[dict]:
        path = os.path.join(run_dir, "study_attempts.jsonl")
        if not os.path.isfile(path):
            return []
        with open(path) as f:
            return [json.loads(line) for line in f if line.strip()]

    # ------------------------------------------------------------------ jobs
    def run_one(self, run: Run) -> Outcome:
        """Trains (or resumes), evaluates, copies and commits one run."""
        try:
            return self._run_one(run)
        except RunBusy as busy:
            return Outcome(run.label, "failed", message=str(busy))

    def _run_one(self, run: Run) -> Outcome:
        if self.is_complete(run.label):
            return Outcome(run.label, "skipped", message="already done")
        t0 = time.perf_counter()
        rdir = self.run_dir(run)
        if not self.training_finished(run):
            cmd = self.train_command(run)
            rc, _ = self._attempt(rdir, "train", cmd, "study_train.log")
            if rc != 0 or not self.training_finished(run):
                why = (
                    "refused: the saved configuration differs (see the log)"
                    if rc == 2
                    else f"exit status {rc}"
                )
                return Outcome(
                    run.label,
                    "failed",
                    time.perf_counter() - t0,
                    f"training {why}; log: {os.path.join(rdir, 'study_train.log')}",
                )
        out = self.result_dir(run.label)
        if os.path.isdir(out):
            shutil.rmtree(out)  # a partial copy of an earlier attempt
        self._copy_run(rdir, out)
        eval_cmd = None
        if run.is_uuv:
            eval_cmd = self._niced(
                evaluate_command(
                    out=self._rel(out),
                    base=self.base,
                    checkpoint=self._rel(os.path.join(rdir, "checkpoint.pt")),
                    label=_variant_label(run.variant),
                    scenarios=self.eval_scenarios,
                    episodes=self.eval_episodes,
                    seed=self.eval_seed,
                )
            )
            rc, _ = self._attempt(rdir, "evaluate", eval_cmd, "study_evaluate.log")
            if rc != 0:
                return Outcome(
                    run.label,
                    "failed",
                    time.perf_counter() - t0,
                    f"evaluation exit status {rc}; log: {os.path.join(rdir, 'study_evaluate.log')}",
                )
        self._write_meta(run, rdir, out, eval_cmd)
        wall = time.perf_counter() - t0
        msg = self._commit(run.label) if self.git_commit else ""
        return Outcome(run.label, "done", wall, msg)

    def run_pid(self) -> Outcome:
        """The fixed PID's Table 1 on the study's episodes, and on training episodes ending at success."""
        try:
            return self._run_pid()
        except RunBusy as busy:
            return Outcome(PID_LABEL, "failed", message=str(busy))

    def _run_pid(self) -> Outcome:
        if self.is_complete(PID_LABEL):
            return Outcome(PID_LABEL, "skipped", message="already done")
        t0 = time.perf_counter()
        out = self._rel(self.result_dir(PID_LABEL))
        work = self._abs(os.path.join(self.log_dir, PID_LABEL))
        commands = [
            evaluate_command(
                out=out,
                base=self.base,
                scenarios=self.eval_scenarios,
                episodes=self.eval_episodes,
                seed=self.eval_seed,
            ),
            evaluate_command(
                out=os.path.join(out, PID_TRAIN_SUBDIR),
                base=self.base,
                scenarios=("train",),
                episodes=self.eval_episodes,
                seed=PID_TRAIN_EVAL_SEED,
                terminate_on_success=True,
            ),
        ]
        for cmd in commands:
            rc, _ = self._attempt(
                work, "evaluate", self._niced(cmd), "study_evaluate.log"
            )
            if rc != 0:
                return Outcome(
                    PID_LABEL,
                    "failed",
                    time.perf_counter() - t0,
                    f"fixed-PID evaluation exit status {rc}; log: {os.path.join(work, 'study_evaluate.log')}",
                )
        attempts = self._attempts(work)
        _write_json(
            os.path.join(self.result_dir(PID_LABEL), "run_meta.json"),
            {
                "study": self.study.name,
                "label": PID_LABEL,
                "controller": "fixed PID",
                "eval_scenarios": list(self.eval_scenarios),
                "eval_episodes": self.eval_episodes,
                "eval_seed": self.eval_seed,
                "train_eval_seed": PID_TRAIN_EVAL_SEED,
                "commands": [self._niced(c) for c in commands],
                "attempts": attempts,
                "eval_wall_s": round(sum(a["wall_s"] for a in attempts), 1),
                **machine_info(),
                "git": git_state(self.repo),
                "finished_at": _now(),
                "complete": True,
            },
        )
        msg = self._commit(PID_LABEL) if self.git_commit else ""
        return Outcome(PID_LABEL, "done", time.perf_counter() - t0, msg)

    @staticmethod
    def _copy_run(rdir: str, out: str) -> None:
        os.makedirs(out, exist_ok=True)
        for name in RUN_FILES:
            src = os.path.join(rdir, name)
            if os.path.isfile(src):
                shutil.copy2(src, os.path.join(out, name))
        scalars = os.path.join(rdir, "logs", "scalars")
        if os.path.isdir(scalars):
            shutil.copytree(
                scalars,
                os.path.join(out, "logs", "scalars"),
                ignore=lambda d, names: [
                    n
                    for n in names
                    if os.path.isfile(os.path.join(d, n)) and not n.endswith(".csv")
                ],
            )

    def _write_meta(
        self, run: Run, rdir: str, out: str, eval_cmd: list[str] | None
    ) -> None:
        attempts = self._attempts(rdir)
        train = [a for a in attempts if a["kind"] == "train"]
        evals = [a for a in attempts if a["kind"] == "evaluate"]
        summary = _read_json(os.path.join(rdir, "summary.json")) or {}
        code = git_state(self.repo)
        _write_json(
            os.path.join(out, "run_meta.json"),
            {
                "study": self.study.name,
                "label": run.label,
                "preset": run.preset,
                "variant": run.variant,
                "seed": run.seed,
                "overrides": list(run.overrides),
                "task": "uuv" if run.is_uuv else run.preset,
                "train_command": train[-1]["command"] if train else None,
                "evaluate_command": eval_cmd,
                "eval": (
                    {
                        "scenarios": list(self.eval_scenarios),
                        "episodes": self.eval_episodes,
                        "seed": self.eval_seed,
                    }
                    if run.is_uuv
                    else None
                ),
                "attempts": attempts,
                "started_at": attempts[0]["start"] if attempts else None,
                "train_attempts": len(train),
                "train_wall_s": round(sum(a["wall_s"] for a in train), 1),
                "eval_wall_s": round(sum(a["wall_s"] for a in evals), 1),
                "trained_on_commit": summary.get("commit"),
                "commit_at_start": summary.get("commit_at_start"),
                "frames": summary.get("frames"),
                "episodes": summary.get("episodes"),
                "train_log_tail": _tail(os.path.join(rdir, "study_train.log"), 5),
                "git": code,
                **machine_info(),
                "finished_at": _now(),
                "complete": True,
            },
        )

    def _commit(self, label: str) -> str:
        """``git add <folder> && git commit -- <folder>``, retried while another process holds the index."""
        path = os.path.relpath(self.result_dir(label), self.repo)
        msg = f"study {self.study.name}: results of {label}"
        with self._git_lock:
            for attempt in range(30):
                add = subprocess.run(
                    ["git", "add", "--", path],
                    cwd=self.repo,
                    capture_output=True,
                    text=True,
                )
                done = add
                if add.returncode == 0:
                    done = subprocess.run(
                        ["git", "commit", "-q", "-m", msg, "--", path],
                        cwd=self.repo,
                        capture_output=True,
                        text=True,
                    )
                    if done.returncode == 0:
                        return f"committed {path}"
                    if (
                        "nothing to commit" in done.stdout + done.stderr
                        or "no changes added" in done.stdout
                    ):
                        return f"nothing to commit in {path}"
                if "index.lock" not in done.stderr:
                    return f"git commit failed: {(done.stderr or done.stdout).strip()}"
                time.sleep(min(2.0 * (attempt + 1), 10.0))
        return "git commit failed: index.lock held for too long"

    # ------------------------------------------------------------------ the study
    def describe(self, only: Sequence[str] | None = None) -> str:
        """One line per job: its state and the command it would run now."""
        lines = [
            f"study {self.study.name}: {self.study.description}",
            f"  runs under {self.log_dir}/, results under {self.results_dir}/",
        ]
        if self.study.is_uuv:
            state = "done" if self.is_complete(PID_LABEL) else "new"
            lines.append(
                f"  [{state:>7}] {PID_LABEL}: "
                + " ".join(
                    evaluate_command(
                        out=self.results_dir + "/" + PID_LABEL,
                        base=["torchrl-bier"],
                        scenarios=self.eval_scenarios,
                        episodes=self.eval_episodes,
                        seed=self.eval_seed,
                    )
                )
            )
        try:
            from torchrl_bier.training.config import PRESETS
        except (
            ImportError
        ):  # the package is not importable here: nothing to check against
            PRESETS = None
        for preset in sorted({r.preset for r in self.selected(only)}):
            if PRESETS is not None and preset not in PRESETS:
                lines.append(
                    f"  warning: preset {preset!r} is not defined (yet) in torchrl_bier.training.config"
                )
        for run in self.selected(only):
            cmd = train_command(
                run,
                log_dir=self.log_dir,
                resume=self.state(run) == "resume",
                base=["torchrl-bier"],
            )
            lines.append(f"  [{self.state(run):>7}] {run.label}: {' '.join(cmd)}")
        return "\n".join(lines)

    def pending(
        self, only: Sequence[str] | None = None
    ) -> tuple[list[Outcome], list[tuple[str, Callable[[], Outcome]]]]:
        """``(skipped, todo)``: an :class:`Outcome` per finished run, and ``(label, job)`` per unfinished
        one (the fixed PID's evaluation first in a UUV study)."""
        runs = self.selected(only)
        skipped = [
            Outcome(r.label, "skipped", message="already done")
            for r in runs
            if self.is_complete(r.label)
        ]
        todo: list[tuple[str, Callable[[], Outcome]]] = []
        if self.study.is_uuv and not self.is_complete(PID_LABEL):
            todo.append((PID_LABEL, self.run_pid))
        todo += [
            (r.label, (lambda r=r: self.run_one(r)))
            for r in runs
            if not self.is_complete(r.label)
        ]
        return skipped, todo

    def run(
        self, only: Sequence[str] | None = None, *, progress: bool = True
    ) -> list[Outcome]:
        """Runs every unfinished job (``jobs`` at a time); returns one :class:`Outcome` per job."""
        return run_studies(
            [self], only, jobs=self.jobs, progress=progress, echo=self.echo
        )


def run_studies(
    runners: Sequence[StudyRunner],
    only: Sequence[str] | None = None,
    *,
    jobs: int = 2,
    progress: bool = True,
    echo: Callable[[str], None] | None = None,
    start_until: float | None = None,
    drain: threading.Event | None = None,
    finish_by: float | None = None,
    unmeasured_cost_s: float | None = None,
) -> list[Outcome]:
    """Runs the unfinished jobs of several studies as ONE queue, ``jobs`` at a time.

    The studies' jobs are queued in the order given (each study's own order within it), so a core
    freed by the last run of one study starts the first run of the next instead of idling.
    ``only`` (glob patterns on labels) selects in every study; a study none of whose labels match is
    skipped when several are given (an error when it is the only one). Returns one
    :class:`Outcome` per job, labelled ``<study>/<label>`` when several studies run.

    Draining (a study that spans working sessions: stop at a run boundary, lose nothing): a job
    whose turn comes after ``start_until`` (a ``time.time()`` value) or once ``drain`` is set
    is not started (status ``"deferred"``); the runs already going finish and land. With
    ``finish_by`` (a ``time.time()`` value), a job whose cost (:meth:`StudyRunner.remaining_wall_s`,
    read when its turn comes) would take it past that time is not started either, nor is any job
    once that time has passed; a job of unmeasured cost is charged ``unmeasured_cost_s`` (seconds)
    when given, and otherwise starts while it is earlier. The command line sets them with
    ``--start-until HH:MM``, ``--finish-by HH:MM``, ``--unmeasured-cost MIN`` and
    ``kill -USR1 <runner>``.
    """
    if not isinstance(jobs, int) or jobs < 1:
        raise ValueError(f"jobs must be an integer >= 1, got {jobs!r}.")
    if unmeasured_cost_s is not None and not (
        unmeasured_cost_s > 0 and math.isfinite(unmeasured_cost_s)
    ):
        raise ValueError(
            f"unmeasured_cost_s must be a finite number of seconds > 0, got {unmeasured_cost_s!r}."
        )
    drain = drain if drain is not None else threading.Event()

    def job_cost(runner: StudyRunner, label: str) -> tuple[float | None, str]:
        """A job's cost in seconds and where it comes from, read when its turn comes (runs finished
        meanwhile count); a run nothing measures is charged ``unmeasured_cost_s`` when given."""
        cost_s = runner.remaining_wall_s(label)
        if cost_s is None and unmeasured_cost_s is not None and label != PID_LABEL:
            return unmeasured_cost_s, "--unmeasured-cost: nothing like it is measured"
        return cost_s, "from runs like it"

    def deferred(
        label: str, cost: Callable[[], tuple[float | None, str]]
    ) -> Outcome | None:
        now = time.time()
        if drain.is_set():
            return Outcome(
                label, "deferred", message="not started: the queue is draining"
            )
        if start_until is not None and now > start_until:
            stamp = datetime.datetime.fromtimestamp(start_until).strftime("%H:%M")
            return Outcome(
                label,
                "deferred",
                message=f"not started: its turn came after --start-until {stamp}",
            )
        if finish_by is not None:
            stamp = datetime.datetime.fromtimestamp(finish_by).strftime("%H:%M")
            if now > finish_by:
                return Outcome(
                    label,
                    "deferred",
                    message=f"not started: its turn came after --finish-by {stamp}",
                )
            cost_s, source = cost()
            if cost_s is not None and now + cost_s > finish_by:
                return Outcome(
                    label,
                    "deferred",
                    message=f"not started: it would end after --finish-by {stamp} "
                    f"(it should take {cost_s / 60:.1f} min, {source})",
                )
        return None

    def guarded(
        label: str,
        fn: Callable[[], Outcome],
        cost: Callable[[], tuple[float | None, str]],
    ) -> Callable[[], Outcome]:
        return lambda: deferred(label, cost) or fn()

    several = len(runners) > 1
    outcomes: list[Outcome] = []
    todo: list[
        tuple[str, Callable[[], Outcome], Callable[[], tuple[float | None, str]]]
    ] = []
    counts: list[str] = []
    notes: list[str] = []
    for runner in runners:
        try:
            skipped, pending = runner.pending(only)
        except ValueError:
            if not several:
                raise
            skipped, pending = [], []
        name = runner.study.name
        prefix = f"{name}/" if several else ""
        outcomes += [dataclasses.replace(o, label=prefix + o.label) for o in skipped]
        todo += [
            (prefix + label, fn, (lambda r=runner, lbl=label: job_cost(r, lbl)))
            for label, fn in pending
        ]
        if finish_by is not None:
            unmeasured = [
                label
                for label, _ in pending
                if label != PID_LABEL and runner.remaining_wall_s(label) is None
            ]
            if unmeasured:
                how = (
                    f"are charged --unmeasured-cost {unmeasured_cost_s / 60:g} min"
                    if unmeasured_cost_s is not None
                    else "start whenever their turn comes before --finish-by"
                )
                notes.append(
                    f"{name}: {len(unmeasured)} runs of unmeasured cost {how} "
                    f"({', '.join(unmeasured[:3])}{', ...' if len(unmeasured) > 3 else ''})"
                )
        counts.append(
            f"{name}: {len(skipped) + sum(lbl != PID_LABEL for lbl, _ in pending)} runs, "
            f"{len(skipped)} already done, {len(pending)} to run"
        )
    title = " + ".join(r.study.name for r in runners)
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(todo), desc=title, unit="run", dynamic_ncols=True)
    say = echo or (bar.write if bar is not None else print)
    say(f"study {'; '.join(counts)}; {jobs} at a time")
    for note in notes:
        say(note)
    t0 = time.perf_counter()
    pool = ThreadPoolExecutor(max_workers=jobs)
    try:
        futures = {
            pool.submit(guarded(label, fn, cost)): label for label, fn, cost in todo
        }
        for fut in as_completed(futures):
            label = futures[fut]
            try:
                out = fut.result()
            except Exception as err:  # a bug in the runner must not stop the other runs
                out = Outcome(label, "failed", message=f"{type(err).__name__}: {err}")
            out = dataclasses.replace(out, label=label)
            outcomes.append(out)
            extra = f" ({out.message})" if out.message else ""
            if out.status == "deferred":
                say(f"[deferred] {out.label}{extra}")
            else:
                say(f"[{out.status}] {out.label} in {out.wall_s / 60:.1f} min{extra}")
            if bar is not None:
                bar.update(1)
    except KeyboardInterrupt:
        say(
            "interrupted: stopping the runs (they resume from their checkpoints next time)"
        )
        for runner in runners:
            runner.terminate_all()
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
        if bar is not None:
            bar.close()
    count = {
        s: sum(o.status == s for o in outcomes)
        for s in ("done", "skipped", "failed", "deferred")
    }
    say(
        f"study {title}: {count['done']} finished now, {count['skipped']} already done, "
        f"{count['failed']} failed, {count['deferred']} not started (drained); "
        f"{(time.perf_counter() - t0) / 3600:.2f} h wall"
    )
    return outcomes


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument(
        "--study",
        nargs="+",
        choices=sorted(STUDIES),
        metavar="NAME",
        help="the grid(s) to run; several run as one queue, in the order given "
        f"(one of: {', '.join(sorted(STUDIES))})",
    )
    p.add_argument(
        "--list", action="store_true", help="list the studies and their runs"
    )
    p.add_argument(
        "--jobs",
        type=int,
        default=2,
        help="runs at the same time (one torch thread each)",
    )
    p.add_argument(
        "--dry-run",
        action="store_true",
        help="print each run's state and command, run nothing",
    )
    p.add_argument(
        "--git-commit",
        action="store_true",
        help="commit each finished run's result folder",
    )
    p.add_argument(
        "--only",
        nargs="+",
        metavar="LABEL",
        help="only these runs (glob patterns on labels)",
    )
    p.add_argument(
        "--results", default=DEFAULT_RESULTS, help="results root (default docs/results)"
    )
    p.add_argument(
        "--runs", default=DEFAULT_RUNS, help="run folders root (default runs/studies)"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--start-until",
        metavar="HH:MM",
        type=_clock_time,
        help="start no run after this local time (the next one if already past today); the runs "
        "going finish and land. `kill -USR1 <runner>` drains the queue the same way, now",
    )
    p.add_argument(
        "--finish-by",
        metavar="HH:MM",
        type=_clock_time,
        help="start no run that runs like it (same preset and length, any study under --results: their "
        "median wall time) say would end after this local time, and none after it; a run of "
        "unmeasured cost starts while it is earlier",
    )
    p.add_argument(
        "--unmeasured-cost",
        metavar="MIN",
        type=_minutes,
        help="with --finish-by: the minutes to charge a run that no finished run measures (a pilot's "
        "figure); without it such a run starts while it is earlier than --finish-by",
    )
    return p


def _minutes(text: str) -> float:
    """``MIN`` (minutes, > 0) -> seconds."""
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(
            f"--unmeasured-cost takes minutes > 0, got {text!r}"
        )
    return value * 60.0


def _clock_time(text: str) -> float:
    """``HH:MM`` -> the ``time.time()`` of its next occurrence (today, or tomorrow if already past)."""
    try:
        hours, minutes = (int(x) for x in text.split(":"))
        if not (0 <= hours < 24 and 0 <= minutes < 60):
            raise ValueError
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"a clock time must be HH:MM (00:00 to 23:59), got {text!r}"
        ) from None
    now = datetime.datetime.now()
    when = now.replace(hour=hours, minute=minutes, second=0, microsecond=0)
    if when <= now:
        when += datetime.timedelta(days=1)
    return when.timestamp()


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.list:
        for s in STUDIES.values():
            print(f"{s.name} ({len(s.runs)} runs): {s.description}")
        return 0
    if not args.study:
        build_parser().error("give --study NAME (or --list)")
    runners = [
        StudyRunner(
            STUDIES[name],
            results_root=args.results,
            runs_root=args.runs,
            jobs=args.jobs,
            git_commit=args.git_commit,
        )
        for name in dict.fromkeys(args.study)
    ]
    if args.dry_run:
        for runner in runners:
            try:
                print(runner.describe(args.only))
            except ValueError:
                if len(runners) == 1:
                    raise
                print(f"study {runner.study.name}: no run matches --only {args.only}")
        return 0

    if args.unmeasured_cost is not None and args.finish_by is None:
        build_parser().error(
            "--unmeasured-cost is a cost for --finish-by: give --finish-by HH:MM too"
        )
    for flag, when in (
        ("--start-until", args.start_until),
        ("--finish-by", args.finish_by),
    ):
        if (
            when is not None and when - time.time() > 12 * 3600
        ):  # a time just past means tomorrow: say so
            print(
                f"note: {flag} is {(when - time.time()) / 3600:.1f} h from now "
                f"({datetime.datetime.fromtimestamp(when):%Y-%m-%d %H:%M})",
                flush=True,
            )

    def stop(
        signum, frame
    ):  # `kill <runner>` stops its runs too (they resume from their checkpoints)
        raise KeyboardInterrupt

    drain = threading.Event()

    def drain_queue(
        signum, frame
    ):  # `kill -USR1 <runner>`: finish the runs going, start no other
        drain.set()
        print("draining: the runs going finish, no other starts", flush=True)

    signal.signal(signal.SIGTERM, stop)
    if hasattr(signal, "SIGUSR1"):
        signal.signal(signal.SIGUSR1, drain_queue)
    try:
        outcomes = run_studies(
            runners,
            args.only,
            jobs=args.jobs,
            progress=not args.no_progress,
            start_until=args.start_until,
            drain=drain,
            finish_by=args.finish_by,
            unmeasured_cost_s=args.unmeasured_cost,
        )
    except KeyboardInterrupt:
        return 130
    return 1 if any(o.status == "failed" for o in outcomes) else 0


if __name__ == "__main__":
    sys.exit(main())
