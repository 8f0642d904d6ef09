"""What a worker does for one job: its steps (train, evaluate), run in the job's run folder.

A :class:`Work` is plain data (it travels to a Ray worker as it is): the run folder on the
shared storage, the checkout to run in, and its :class:`Step` s. :func:`execute` runs them
where it is called (a thread of the local executor, or a Ray task) and returns a
:class:`WorkResult`; it decides *there* whether the training resumes (a checkpoint in the run
folder) or is already finished (``summary.json`` newer than the checkpoint), so a task retried
after its worker died continues from the last checkpoint. The driver then collects the run's
outputs (:mod:`.collect`); the worker never writes under ``docs/results``.
"""

from __future__ import annotations

import dataclasses
import os
import time

from .attempts import AttemptLog, RunBusy
from .processes import ProcessGroup

CHECKPOINT = "checkpoint.pt"
SUMMARY = "summary.json"
#: The evaluations' output folder inside a run folder (copied into the result folder).
EVAL_SUBDIR = "evaluation"
#: The evaluation of a run's best periodic-evaluation policy (``BEST_POLICY``), next to it;
#: copied into the result folder's subfolder of the same name.
EVAL_BEST_SUBDIR = "evaluation-best"
#: The trainer's best policy in a run folder (``torchrl-bier evaluate --which best``).
BEST_POLICY = "best_policy.pt"
TRAIN_LOG, EVAL_LOG = "study_train.log", "study_evaluate.log"


def training_finished(run_dir: str) -> bool:
    """The run folder holds ``summary.json`` written after its last checkpoint."""
    summary, ckpt = os.path.join(run_dir, SUMMARY), os.path.join(run_dir, CHECKPOINT)
    if not os.path.isfile(summary):
        return False
    return not os.path.isfile(ckpt) or os.path.getmtime(summary) >= os.path.getmtime(
        ckpt
    )


def has_checkpoint(run_dir: str) -> bool:
    return os.path.isfile(os.path.join(run_dir, CHECKPOINT))


@dataclasses.dataclass(frozen=True)
class Step:
    """One command of a job.

    Attributes:
        kind: ``"train"`` or ``"evaluate"`` (the attempt's kind in the record).
        what: how a failure names it (``"training"``, ``"evaluation"``, ...).
        argv: the command.
        resume_argv: a training's command with ``--resume``, used when the run folder holds a
            checkpoint (None for an evaluation).
        log_name: its log file in the run folder.
        requires: a file of the run folder without which the step is skipped (the best
            policy's evaluation of a run that kept none); None: always run.
    """

    kind: str
    what: str
    argv: tuple[str, ...]
    log_name: str
    resume_argv: tuple[str, ...] | None = None
    requires: str | None = None

    @property
    def is_training(self) -> bool:
        return self.resume_argv is not None

    def skipped(self, run_dir: str) -> bool:
        """The step has nothing to do: a finished training, or a missing ``requires``."""
        if self.is_training:
            return training_finished(run_dir)
        return self.requires is not None and not os.path.isfile(
            os.path.join(run_dir, self.requires)
        )

    def command(self, run_dir: str) -> tuple[str, ...]:
        """The command to run now (with ``--resume`` when a training has a checkpoint)."""
        return (
            self.resume_argv
            if self.is_training and has_checkpoint(run_dir)
            else self.argv
        )

    def failure(self, rc: int, run_dir: str) -> str | None:
        """Why the step failed (None when it did)."""
        if rc == 0 and not (self.is_training and not training_finished(run_dir)):
            return None
        why = f"exit status {rc}"
        if self.is_training and rc == 2:
            why = "refused: the saved configuration differs (see the log)"
        return f"{self.what} {why}; log: {os.path.join(run_dir, self.log_name)}"


@dataclasses.dataclass(frozen=True)
class Work:
    """One job as a worker sees it: ``steps`` run in order in ``run_dir``, from ``repo``.

    ``env`` is added to the worker's environment for every command (the worker's own
    ``CUDA_VISIBLE_DEVICES``, set by Ray for a GPU task, is kept).
    """

    label: str
    run_dir: str
    repo: str
    steps: tuple[Step, ...]
    heartbeat_s: float = 30.0
    env: tuple[tuple[str, str], ...] = ()


@dataclasses.dataclass(frozen=True)
class WorkResult:
    """``ok``: every step succeeded; ``message``: why not; ``wall_s``: the job's wall time."""

    label: str
    ok: bool
    wall_s: float = 0.0
    message: str = ""


def execute(work: Work, processes: ProcessGroup | None = None) -> WorkResult:
    """Runs the job's steps (a finished training is not run again); returns how it went.

    Examples:
        >>> import sys, tempfile
        >>> step = Step("evaluate", "evaluation", (sys.executable, "-c", "pass"), "x.log")
        >>> execute(Work("x", tempfile.mkdtemp(), ".", (step,), heartbeat_s=1.0)).ok
        True
    """
    t0 = time.perf_counter()
    processes = processes or ProcessGroup()
    log = AttemptLog(run_dir=work.run_dir, repo=work.repo, heartbeat_s=work.heartbeat_s)
    try:
        log.close_stale()
    except RunBusy as busy:
        return WorkResult(work.label, ok=False, message=str(busy))
    for step in work.steps:
        if step.skipped(work.run_dir):
            continue
        cmd = step.command(work.run_dir)
        rc = log.run(
            step.kind,
            cmd,
            log_name=step.log_name,
            processes=processes,
            env=dict(work.env),
        )
        failure = step.failure(rc, work.run_dir)
        if failure:
            return WorkResult(work.label, False, time.perf_counter() - t0, failure)
    return WorkResult(work.label, ok=True, wall_s=time.perf_counter() - t0)
