"""One study's jobs: their states, their work for a worker, their collection by the driver.

Paths: run folders under ``<storage>/<study>/<label>/`` (checkpoints, logs, attempt log;
``runs/studies`` by default, a folder every worker sees on a cluster), result folders under
``docs/results/<study>/<label>/``. A run whose result folder holds a complete record is done
(:func:`reporting.records.is_complete`); one whose run folder holds a checkpoint resumes.
"""

from __future__ import annotations

import fnmatch
import os
from collections.abc import Callable, Mapping, Sequence

from ..reporting.records import (
    EVALUATE,
    PID_LABEL,
    PID_TRAIN_SUBDIR,
    TRAIN,
    PidRecord,
    RunRecord,
    is_complete,
    wall_s,
    write_record,
)
from ..reporting.results import DEFAULT_RESULTS
from . import costs
from .attempts import AttemptLog
from .collect import copy_evaluation, copy_run_outputs, read_json, tail
from .commands import (
    default_base,
    evaluate_command,
    niced,
    train_command,
    variant_label,
)
from .git_commit import commit_folder
from .grids import (
    PID_TRAIN_EVAL_SEED,
    TRAIN_SCENARIO,
    UUV_EVAL_EPISODES,
    UUV_EVAL_SCENARIOS,
    UUV_EVAL_SEED,
    Run,
    Study,
    run_device,
)
from .jobs import Job, Outcome
from .provenance import MACHINE_KEYS, git_state, machine_info, now
from .work import (
    BEST_POLICY,
    CHECKPOINT,
    EVAL_BEST_SUBDIR,
    EVAL_LOG,
    EVAL_SUBDIR,
    SUMMARY,
    TRAIN_LOG,
    Step,
    Work,
    has_checkpoint,
    training_finished,
)

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
#: The run folders' storage by default (git-ignored; on a cluster, pass a shared path).
DEFAULT_RUNS = os.path.join("runs", "studies")


class StudyRunner:
    """The jobs of a :class:`~runner.grids.Study` (see :mod:`runner` for the whole loop).

    Args:
        study: the grid.
        repo: the checkout the commands run in (relative paths are relative to it).
        results_root: where result folders go (``docs/results``).
        runs_root: the storage of the run folders (``runs/studies``; on a cluster, a path
            every worker sees).
        jobs: runs at the same time with :meth:`run` (the local executor's slots).
        base: the command that starts ``torchrl-bier`` (default: this interpreter's); tests
            pass a stand-in that speaks the same command line.
        nice: ``nice`` level of the commands (None: not niced).
        git_commit: commit each finished result folder (only its paths).
        eval_episodes, eval_scenarios, eval_seed: the UUV evaluation (Table 1) of every run
            and of the fixed PID.
        heartbeat_s: how often a running attempt records that it is alive.
        env: environment variables added to every command's (on every worker).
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
        env: Mapping[str, str] | None = None,
        echo: Callable[[str], None] | None = None,
    ) -> None:
        if not isinstance(jobs, int) or jobs < 1:
            raise ValueError(f"jobs must be an integer >= 1, got {jobs!r}.")
        if eval_episodes < 1:
            raise ValueError(f"eval_episodes must be >= 1, got {eval_episodes}.")
        self.study, self.repo = study, os.path.abspath(repo)
        self.results_root = results_root
        self.results_dir = os.path.join(results_root, study.name)
        self.log_dir = os.path.join(runs_root, study.name)
        self.jobs, self.nice, self.git_commit = jobs, nice, git_commit
        self.base = list(base) if base is not None else default_base()
        self.eval_episodes, self.eval_seed = eval_episodes, eval_seed
        self.eval_scenarios = tuple(eval_scenarios)
        self.heartbeat_s, self.echo = heartbeat_s, echo
        self.env = dict(env or {})
        self.executor = None  # the executor of the session going (see :meth:`run`)

    # ------------------------------------------------------------------ paths and states
    def _abs(self, path: str) -> str:
        return path if os.path.isabs(path) else os.path.join(self.repo, path)

    def _rel(self, path: str) -> str:
        """``path`` relative to the checkout when it lies inside it (commands stay portable)."""
        rel = os.path.relpath(path, self.repo)
        return path if rel.startswith("..") else rel

    def run_dir(self, run: Run | str) -> str:
        label = run if isinstance(run, str) else run.label
        return self._abs(os.path.join(self.log_dir, label))

    def result_dir(self, label: str) -> str:
        return self._abs(os.path.join(self.results_dir, label))

    def is_complete(self, label: str) -> bool:
        """The result folder holds a record marked complete."""
        return is_complete(self.result_dir(label))

    def training_finished(self, run: Run) -> bool:
        """The run folder holds ``summary.json`` written after its last checkpoint."""
        return training_finished(self.run_dir(run))

    def state(self, run: Run) -> str:
        """``"done"``, ``"trained"`` (evaluation/copy missing), ``"resume"`` or ``"new"``."""
        if self.is_complete(run.label):
            return "done"
        if self.training_finished(run):
            return "trained"
        return "resume" if has_checkpoint(self.run_dir(run)) else "new"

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

    # ------------------------------------------------------------------ costs
    def measured_wall_s(self, label: str) -> float | None:
        """What a run of this study costs (:func:`runner.costs.measured_wall_s`, read now, so
        runs that land during a session inform the ones after them); None for the fixed PID's
        evaluation (about a minute)."""
        if label == PID_LABEL:
            return None
        return costs.measured_wall_s(
            self._abs(self.results_root), self.study.run(label)
        )

    def remaining_wall_s(self, label: str) -> float | None:
        """:meth:`measured_wall_s` less what the run has trained already
        (:func:`runner.costs.remaining_wall_s`)."""
        run = self.study.run(label)
        attempts = self._log(run.label).read()
        trained = sum(
            float(a.get("wall_s") or 0) for a in attempts if a["kind"] == TRAIN
        )
        return costs.remaining_wall_s(
            self.measured_wall_s(label), self.state(run), trained
        )

    # ------------------------------------------------------------------ commands and work
    def train_command(self, run: Run, *, resume: bool | None = None) -> list[str]:
        """The run's training command (``--resume`` when its folder holds a checkpoint)."""
        if resume is None:
            resume = has_checkpoint(self.run_dir(run))
        cmd = train_command(run, log_dir=self.log_dir, resume=resume, base=self.base)
        return niced(cmd, self.nice)

    def _evaluate_command(self, run: Run, *, which: str = "last") -> list[str]:
        """The run's Table 1: its ``"last"`` policy (the paper's column) or its ``"best"``
        periodic-evaluation policy (under ``evaluation-best/``)."""
        subdir = EVAL_SUBDIR if which == "last" else EVAL_BEST_SUBDIR
        return niced(
            evaluate_command(
                out=self._rel(os.path.join(self.run_dir(run), subdir)),
                base=self.base,
                checkpoint=self._rel(os.path.join(self.run_dir(run), CHECKPOINT)),
                label=variant_label(run.variant),
                scenarios=self.eval_scenarios,
                episodes=self.eval_episodes,
                seed=self.eval_seed,
                which=which,
            ),
            self.nice,
        )

    def _pid_commands(self, base: Sequence[str] | None = None) -> list[list[str]]:
        """The fixed PID's two evaluations (not niced); the first (Table 1) also scores the
        UUV Simulator's PID on the same episodes."""
        out = self._rel(os.path.join(self.run_dir(PID_LABEL), EVAL_SUBDIR))
        common = dict(base=base or self.base, episodes=self.eval_episodes)
        table1 = evaluate_command(
            out=out,
            scenarios=self.eval_scenarios,
            seed=self.eval_seed,
            simulator_pid=True,
            **common,
        )
        train = evaluate_command(
            out=os.path.join(out, PID_TRAIN_SUBDIR),
            scenarios=(TRAIN_SCENARIO,),
            seed=PID_TRAIN_EVAL_SEED,
            terminate_on_success=True,
            **common,
        )
        return [table1, train]

    def _work(self, label: str, steps: Sequence[Step]) -> Work:
        env = tuple(sorted(self.env.items()))
        return Work(
            label, self.run_dir(label), self.repo, tuple(steps), self.heartbeat_s, env
        )

    def work(self, run: Run) -> Work:
        """The run's job for a worker: train (or resume), then evaluate a UUV run: its last
        policy, and its best one when the run kept one (``best_policy.pt``)."""
        train = Step(
            TRAIN,
            "training",
            tuple(self.train_command(run, resume=False)),
            TRAIN_LOG,
            resume_argv=tuple(self.train_command(run, resume=True)),
        )
        steps = [train]
        if run.is_uuv:
            steps.append(
                Step(
                    EVALUATE, "evaluation", tuple(self._evaluate_command(run)), EVAL_LOG
                )
            )
            steps.append(
                Step(
                    EVALUATE,
                    "evaluation of the best policy",
                    tuple(self._evaluate_command(run, which="best")),
                    EVAL_LOG,
                    requires=BEST_POLICY,
                )
            )
        return self._work(run.label, steps)

    def pid_work(self) -> Work:
        """The fixed PID's job: its Table 1 on the study's episodes, and on training episodes
        that end at success."""
        steps = [
            Step(
                EVALUATE, "fixed-PID evaluation", tuple(niced(cmd, self.nice)), EVAL_LOG
            )
            for cmd in self._pid_commands()
        ]
        return self._work(PID_LABEL, steps)

    # ------------------------------------------------------------------ the queue's jobs
    def pending(
        self, only: Sequence[str] | None = None
    ) -> tuple[list[Outcome], list[Job]]:
        """``(skipped, jobs)``: an :class:`~runner.jobs.Outcome` per finished run and a
        :class:`~runner.jobs.Job` per unfinished one (the fixed PID's first in a UUV study)."""
        runs = self.selected(only)
        done = {r.label for r in runs if self.is_complete(r.label)}
        skipped = [
            Outcome(r.label, "skipped", "already done") for r in runs if r.label in done
        ]
        jobs = [self._run_job(r) for r in runs if r.label not in done]
        if self.study.is_uuv and not self.is_complete(PID_LABEL):
            jobs.insert(0, self._pid_job())
        return skipped, jobs

    def _run_job(self, run: Run) -> Job:
        return Job(
            label=run.label,
            work=self.work(run),
            collect=lambda executor: self.collect(run, executor=executor),
            cost=lambda: self.remaining_wall_s(run.label),
            is_complete=lambda: self.is_complete(run.label),
            cuda=run_device(run).startswith("cuda"),
        )

    def _pid_job(self) -> Job:
        return Job(
            label=PID_LABEL,
            work=self.pid_work(),
            collect=lambda executor: self.collect_pid(executor=executor),
            cost=lambda: None,
            is_complete=lambda: self.is_complete(PID_LABEL),
            trains=False,
        )

    def run(
        self, only: Sequence[str] | None = None, *, progress: bool = True, executor=None
    ):
        """Runs every unfinished job (on ``executor``, default: the local one with ``jobs``
        slots); returns one :class:`~runner.jobs.Outcome` per job."""
        from .queue import run_studies

        return run_studies(
            [self],
            only,
            jobs=self.jobs,
            executor=executor,
            progress=progress,
            echo=self.echo,
        )

    def terminate_all(self) -> None:
        """Stops the runs going (they resume from their checkpoints next time)."""
        if self.executor is not None:
            self.executor.terminate_all()

    def describe(self, only: Sequence[str] | None = None) -> str:
        """One line per job: its state and the command it would run now."""
        lines = [
            f"study {self.study.name}: {self.study.description}",
            f"  runs under {self.log_dir}/, results under {self.results_dir}/",
        ]
        if self.study.is_uuv:
            state = "done" if self.is_complete(PID_LABEL) else "new"
            cmd = self._pid_commands(base=["torchrl-bier"])[0]
            lines.append(f"  [{state:>7}] {PID_LABEL}: {' '.join(cmd)}")
        lines += _undefined_presets({r.preset for r in self.selected(only)})
        for run in self.selected(only):
            cmd = train_command(
                run,
                log_dir=self.log_dir,
                resume=self.state(run) == "resume",
                base=["torchrl-bier"],
            )
            lines.append(f"  [{self.state(run):>7}] {run.label}: {' '.join(cmd)}")
        return "\n".join(lines)

    # ------------------------------------------------------------------ collection (driver)
    def _log(self, label: str) -> AttemptLog:
        return AttemptLog(run_dir=self.run_dir(label), repo=self.repo)

    def collect(self, run: Run, *, executor: str = "local") -> str:
        """Copies the trained run's outputs into its result folder, writes its record and
        commits it (``git_commit``); returns the commit's message ('' without)."""
        rdir, out = self.run_dir(run), self.result_dir(run.label)
        copy_run_outputs(rdir, out)
        write_record(out, self._run_record(run, executor))
        return self._commit(run.label) if self.git_commit else ""

    def _run_record(self, run: Run, executor: str) -> RunRecord:
        rdir = self.run_dir(run)
        attempts = self._log(run.label).read()
        train = [a for a in attempts if a["kind"] == TRAIN]
        summary = read_json(os.path.join(rdir, SUMMARY)) or {}
        machine = train[-1] if train else machine_info()
        return RunRecord(
            study=self.study.name,
            label=run.label,
            preset=run.preset,
            variant=run.variant,
            seed=run.seed,
            overrides=list(run.overrides),
            task="uuv" if run.is_uuv else run.preset,
            train_command=train[-1]["command"] if train else None,
            evaluate_command=self._evaluate_command(run) if run.is_uuv else None,
            evaluate_best_command=(
                self._evaluate_command(run, which="best")
                if run.is_uuv
                and os.path.isfile(os.path.join(rdir, EVAL_BEST_SUBDIR, "table1.csv"))
                else None
            ),
            eval=self._eval_settings() if run.is_uuv else None,
            attempts=attempts,
            started_at=attempts[0]["start"] if attempts else None,
            train_attempts=len(train),
            train_wall_s=wall_s(attempts, TRAIN),
            eval_wall_s=wall_s(attempts, EVALUATE),
            trained_on_commit=summary.get("commit"),
            commit_at_start=summary.get("commit_at_start"),
            frames=summary.get("frames"),
            episodes=summary.get("episodes"),
            train_log_tail=tail(os.path.join(rdir, TRAIN_LOG), 5),
            git=git_state(self.repo),
            **{key: machine.get(key) for key in MACHINE_KEYS},
            finished_at=now(),
            executor=executor,
        )

    def _eval_settings(self) -> dict:
        return {
            "scenarios": list(self.eval_scenarios),
            "episodes": self.eval_episodes,
            "seed": self.eval_seed,
        }

    def collect_pid(self, *, executor: str = "local") -> str:
        """Copies the fixed PID's two tables into its result folder, writes its record and
        commits it (``git_commit``)."""
        out = self.result_dir(PID_LABEL)
        copy_evaluation(self.run_dir(PID_LABEL), out)
        attempts = self._log(PID_LABEL).read()
        machine = attempts[-1] if attempts else machine_info()
        record = PidRecord(
            study=self.study.name,
            label=PID_LABEL,
            controller="fixed PID and the UUV Simulator's PID",
            eval_scenarios=list(self.eval_scenarios),
            eval_episodes=self.eval_episodes,
            eval_seed=self.eval_seed,
            train_eval_seed=PID_TRAIN_EVAL_SEED,
            commands=[niced(cmd, self.nice) for cmd in self._pid_commands()],
            attempts=attempts,
            eval_wall_s=wall_s(attempts, EVALUATE),
            **{key: machine.get(key) for key in MACHINE_KEYS},
            git=git_state(self.repo),
            finished_at=now(),
            executor=executor,
        )
        write_record(out, record)
        return self._commit(PID_LABEL) if self.git_commit else ""

    def _commit(self, label: str) -> str:
        path = os.path.relpath(self.result_dir(label), self.repo)
        return commit_folder(
            self.repo, path, f"study {self.study.name}: results of {label}"
        )


def _undefined_presets(presets: set[str]) -> list[str]:
    """A warning line per preset the package does not define (yet)."""
    try:
        from torchrl_bier.training.config import PRESETS
    except ImportError:  # the package is not importable here: nothing to check against
        return []
    return [
        f"  warning: preset {p!r} is not defined (yet) in torchrl_bier.training.config"
        for p in sorted(presets - set(PRESETS))
    ]
