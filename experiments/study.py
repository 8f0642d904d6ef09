"""The study runner: named grids of training runs, run locally or on a Ray cluster, resumable,
results committed.

A *study* is a named list of runs; a *run* is a preset, ``key=value`` overrides, a seed and a
label (the grids are data: ``runner/grids.py``). For each run the runner

1. trains it with ``torchrl-bier --threads 1 train --preset P [--resume] ... seed=S
   log_dir=<storage>/<study> run_name=<label> progress=false`` (``OMP_NUM_THREADS=1``,
   ``nice -n 10``), with ``--resume`` whenever the run folder holds a checkpoint, so a study
   killed at any point continues where it stopped;
2. UUV runs: evaluates the final checkpoint with ``torchrl-bier evaluate`` on baseline and
   S1-S6, 500 episodes each, with the same seed for every run, so every controller faces the
   same episodes (MuJoCo runs: the trainer's periodic deterministic evaluation is the record);
3. copies the small outputs (``config.json``, ``summary.json``, ``resumes.jsonl``, the CSV
   logs, the evaluation table) to ``docs/results/<study>/<label>/`` with ``run_meta.json``
   (``reporting/records.py``): wall time of every attempt (also of attempts that were killed),
   machine, git commit, commands;
4. with ``--git-commit``, commits that folder alone.

Steps 1-2 run on an executor: ``--executor local`` (default: ``--jobs`` subprocesses of this
machine, 2 by default) or ``--executor ray`` (each run a Ray task with one CPU, and a share of
a GPU for a run on CUDA, on the cluster ``--ray-address`` names, or a local Ray instance);
steps 3-4 run here, in the driver, from the run folders on ``--storage`` (``runs/studies``;
on a cluster a folder every node sees).

A run whose result folder holds a complete ``run_meta.json`` is skipped. A UUV study also
evaluates the fixed-pole PID once, on the same episodes (``docs/results/<study>/fixed-pid/``),
and on the training distribution with episodes ending at success, the reading of the training
curves (``fixed-pid/train-ends-at-success/``).

A working session ends at a fixed time: ``--start-until HH:MM`` starts no run after that time,
``--finish-by HH:MM`` starts no run that runs like it (same preset and length, already
finished) say would end after then (a run of unmeasured cost is charged ``--unmeasured-cost
MIN``, a pilot's figure, or else starts while it is earlier), and ``kill -USR1 <runner>``
drains the queue now; either way the runs going finish and land, and the runs not started are
reported as ``deferred`` (``kill <runner>`` instead stops the runs going, which resume from
their checkpoints).

Usage::

    .venv/bin/python -m experiments.study --list
    .venv/bin/python -m experiments.study --study hopper --dry-run
    .venv/bin/python -m experiments.study --study uuv-main --jobs 2 --git-commit
    .venv/bin/python -m experiments.study --study pendulums --jobs 2 --only 'ip-*'
    .venv/bin/python -m experiments.study --study uuv-main pendulums hopper --git-commit
    .venv/bin/python -m experiments.study --study hopper --git-commit --start-until 23:30
    .venv/bin/python -m experiments.study --study hopper --git-commit --finish-by 09:00
    .venv/bin/python -m experiments.study --study hopper --git-commit --executor ray \\
        --ray-address auto --storage /shared/runs/studies                      # on a cluster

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

import sys

if not __package__:  # run as a file: the imports below need the package
    sys.exit(
        "run it as a module, from the repository root: python -m experiments.study"
    )

import argparse
import datetime
import signal
import threading
import time
from collections.abc import Sequence

# the runner's public names, re-exported for the command line's users and the tests
from experiments.reporting.records import PID_LABEL, PID_TRAIN_SUBDIR  # noqa: F401
from experiments.runner.commands import (  # noqa: F401
    default_base,
    evaluate_command,
    train_command,
)
from experiments.runner.costs import LENGTH_KEYS, length_overrides  # noqa: F401
from experiments.runner.deadline import (  # noqa: F401
    DeadlinePolicy,
    clock_time,
    minutes,
)
from experiments.runner.executor_choice import EXECUTORS, make_executor  # noqa: F401
from experiments.runner.executors import LocalExecutor  # noqa: F401
from experiments.runner.grids import *  # noqa: F403  (the grids' names and constants)
from experiments.runner.grids import STUDIES
from experiments.runner.jobs import Outcome  # noqa: F401
from experiments.runner.provenance import git_state, machine_info  # noqa: F401
from experiments.runner.queue import run_studies
from experiments.runner.study_runner import (
    DEFAULT_RESULTS,
    DEFAULT_RUNS,
    StudyRunner,
)

#: A clock time further than this is probably tomorrow's: the runner says so.
_FAR_S = 12 * 3600


def _gpu_share(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not 0 < value <= 1:
        raise argparse.ArgumentTypeError(f"--gpus-per-run takes (0, 1], got {text!r}")
    return value


def _add_queue_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--start-until",
        metavar="HH:MM",
        type=clock_time,
        help="start no run after this local time (the next one if already past today); the "
        "runs going finish and land. `kill -USR1 <runner>` drains the queue the same way, now",
    )
    p.add_argument(
        "--finish-by",
        metavar="HH:MM",
        type=clock_time,
        help="start no run that runs like it (same preset and length, any study under "
        "--results: their median wall time) say would end after this local time, and none "
        "after it; a run of unmeasured cost starts while it is earlier",
    )
    p.add_argument(
        "--unmeasured-cost",
        metavar="MIN",
        type=minutes,
        help="with --finish-by: the minutes to charge a run that no finished run measures (a "
        "pilot's figure); without it such a run starts while it is earlier than --finish-by",
    )


def _add_executor_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--executor",
        choices=EXECUTORS,
        default="local",
        help="where runs train: local subprocesses (default) or Ray tasks (extra `cluster`)",
    )
    p.add_argument(
        "--ray-address",
        metavar="ADDRESS",
        help="with --executor ray: the cluster to join (`auto`: the one `ray start` made this "
        "machine part of; `host:port`); without it a local Ray instance starts",
    )
    p.add_argument(
        "--gpus-per-run",
        metavar="F",
        type=_gpu_share,
        help="with --executor ray: the GPU share of a run on CUDA (default 0.25: four a card)",
    )
    p.add_argument(
        "--storage",
        "--runs",
        dest="storage",
        default=DEFAULT_RUNS,
        help="the run folders' root: checkpoints and logs (default runs/studies; on a cluster "
        "a folder every node sees)",
    )


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    names = ", ".join(sorted(STUDIES))
    p.add_argument(
        "--study",
        nargs="+",
        choices=sorted(STUDIES),
        metavar="NAME",
        help=f"the grid(s) to run; several run as one queue, in the order given (one of: {names})",
    )
    p.add_argument(
        "--list", action="store_true", help="list the studies and their runs"
    )
    p.add_argument(
        "--jobs",
        type=int,
        help="runs at the same time (one torch thread each; local: 2, ray: the cluster's CPUs)",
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
        "--results", default=DEFAULT_RESULTS, help="results root (docs/results)"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    _add_executor_options(p)
    _add_queue_options(p)
    return p


def _check(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """The combinations of options that make no sense, refused before anything runs."""
    if args.jobs is not None and args.jobs < 1:
        parser.error(f"--jobs must be >= 1, got {args.jobs}")
    if args.unmeasured_cost is not None and args.finish_by is None:
        parser.error(
            "--unmeasured-cost is a cost for --finish-by: give --finish-by HH:MM too"
        )
    if args.executor != "ray" and (args.ray_address or args.gpus_per_run):
        parser.error("--ray-address and --gpus-per-run are for --executor ray")
    for flag, when in (
        ("--start-until", args.start_until),
        ("--finish-by", args.finish_by),
    ):
        if when is not None and when - time.time() > _FAR_S:  # just past means tomorrow
            stamp = datetime.datetime.fromtimestamp(when)
            hours = (when - time.time()) / 3600
            print(
                f"note: {flag} is {hours:.1f} h from now ({stamp:%Y-%m-%d %H:%M})",
                flush=True,
            )


def _dry_run(runners: Sequence[StudyRunner], only: Sequence[str] | None) -> int:
    for runner in runners:
        try:
            print(runner.describe(only))
        except ValueError:
            if len(runners) == 1:
                raise
            print(f"study {runner.study.name}: no run matches --only {only}")
    return 0


def _signals() -> threading.Event:
    """``kill <runner>`` stops the runs (they resume from their checkpoints); ``kill -USR1
    <runner>`` drains the queue: the runs going finish, no other starts."""
    drain = threading.Event()

    def stop(signum, frame):
        raise KeyboardInterrupt

    def drain_queue(signum, frame):
        drain.set()
        print("draining: the runs going finish, no other starts", flush=True)

    signal.signal(signal.SIGTERM, stop)
    if hasattr(signal, "SIGUSR1"):
        signal.signal(signal.SIGUSR1, drain_queue)
    return drain


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.list:
        for s in STUDIES.values():
            print(f"{s.name} ({len(s.runs)} runs): {s.description}")
        return 0
    if not args.study:
        parser.error("give --study NAME (or --list)")
    _check(parser, args)
    runners = [
        StudyRunner(
            STUDIES[name],
            results_root=args.results,
            runs_root=args.storage,
            jobs=args.jobs or 2,
            git_commit=args.git_commit,
        )
        for name in dict.fromkeys(args.study)
    ]
    if args.dry_run:
        return _dry_run(runners, args.only)
    policy = DeadlinePolicy(
        start_until=args.start_until,
        finish_by=args.finish_by,
        unmeasured_cost_s=args.unmeasured_cost,
        drain=_signals(),
    )
    with make_executor(
        args.executor,
        jobs=args.jobs,
        ray_address=args.ray_address,
        gpus_per_run=args.gpus_per_run,
    ) as executor:
        try:
            outcomes = run_studies(
                runners,
                args.only,
                executor=executor,
                progress=not args.no_progress,
                policy=policy,
            )
        except KeyboardInterrupt:
            return 130
    return 1 if any(o.status == "failed" for o in outcomes) else 0


if __name__ == "__main__":
    sys.exit(main())
