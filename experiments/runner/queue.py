"""The loop that joins the pieces: the studies' jobs as one queue, run by an executor.

The studies' jobs are queued in the order given (each study's own order within it): a slot
freed by the last run of one study starts the first run of the next. When a job's turn comes,
the deadline policy (:mod:`runner.deadline`) may defer it; otherwise it is submitted to the
executor (no more than its ``slots`` at a time); when it ends, the driver collects it (copies
its outputs, writes its record, commits). One outcome per job, whatever the executor.
"""

from __future__ import annotations

import dataclasses
import time
from collections import deque
from collections.abc import Callable, Sequence

from .deadline import DeadlinePolicy
from .executors import Executor, LocalExecutor
from .jobs import STATUSES, Job, Outcome
from .work import WorkResult


@dataclasses.dataclass
class Plan:
    """The queue before it runs: what is done already, what to run, and what to say."""

    skipped: list[Outcome] = dataclasses.field(default_factory=list)
    jobs: list[Job] = dataclasses.field(default_factory=list)
    lines: list[str] = dataclasses.field(default_factory=list)


def plan(runners: Sequence, only: Sequence[str] | None, policy: DeadlinePolicy) -> Plan:
    """Every study's done runs and jobs, labelled ``<study>/<label>`` when several run; a study
    none of whose labels match ``only`` is left out when several are given (an error when it
    is the only one)."""
    several, out, counts, notes = len(runners) > 1, Plan(), [], []
    for runner in runners:
        try:
            skipped, jobs = runner.pending(only)
        except ValueError:
            if not several:
                raise
            skipped, jobs = [], []
        name = runner.study.name
        prefix = f"{name}/" if several else ""
        out.skipped += [dataclasses.replace(o, label=prefix + o.label) for o in skipped]
        out.jobs += [job.renamed(prefix + job.label) for job in jobs]
        runs = [job.label for job in jobs if job.trains]
        if policy.finish_by is not None:
            unmeasured = [lbl for lbl in runs if runner.remaining_wall_s(lbl) is None]
            notes.append(policy.unmeasured_note(name, unmeasured))
        counts.append(
            f"{name}: {len(skipped) + len(runs)} runs, {len(skipped)} already done, "
            f"{len(jobs)} to run"
        )
    out.lines = [f"study {'; '.join(counts)}"] + [n for n in notes if n]
    return out


def _finish(job: Job, result: WorkResult, executor: str) -> Outcome:
    """The driver's side of an ended job: collected when it succeeded."""
    if not result.ok:
        return Outcome(job.label, "failed", result.wall_s, result.message)
    t0 = time.perf_counter()
    try:
        message = job.collect(executor)
    except Exception as err:  # a bug in the runner must not stop the other runs
        return Outcome(
            job.label, "failed", result.wall_s, f"{type(err).__name__}: {err}"
        )
    return Outcome(job.label, "done", result.wall_s + time.perf_counter() - t0, message)


def _start_or_defer(job: Job, policy: DeadlinePolicy, executor: Executor, going: dict):
    """Submits ``job`` (into ``going``) or returns the outcome of not starting it."""
    reason = policy.why_not(job.cost, trains=job.trains)
    if reason is not None:
        return Outcome(job.label, "deferred", message=reason)
    if job.is_complete():
        return Outcome(job.label, "skipped", message="already done")
    going[executor.submit(job.work, cuda=job.cuda)] = job
    return None


def drive(
    jobs: Sequence[Job],
    executor: Executor,
    policy: DeadlinePolicy,
    report: Callable[[Outcome], None],
) -> list[Outcome]:
    """Runs ``jobs`` in order, ``executor.slots`` at a time; ``report`` sees each outcome."""
    queue, going, outcomes = deque(jobs), {}, []

    def record(outcome: Outcome) -> None:
        outcomes.append(outcome)
        report(outcome)

    while queue or going:
        while queue and len(going) < executor.slots:
            outcome = _start_or_defer(queue.popleft(), policy, executor, going)
            if outcome is not None:
                record(outcome)
        if going:
            handle, result = executor.wait_one(set(going))
            record(_finish(going.pop(handle), result, executor.name))
    return outcomes


def _line(out: Outcome) -> str:
    extra = f" ({out.message})" if out.message else ""
    if out.status == "deferred":
        return f"[deferred] {out.label}{extra}"
    return f"[{out.status}] {out.label} in {out.wall_s / 60:.1f} min{extra}"


def _summary(title: str, outcomes: Sequence[Outcome], hours: float) -> str:
    n = {s: sum(o.status == s for o in outcomes) for s in STATUSES}
    return (
        f"study {title}: {n['done']} finished now, {n['skipped']} already done, "
        f"{n['failed']} failed, {n['deferred']} not started (drained); {hours:.2f} h wall"
    )


def run_studies(
    runners: Sequence,
    only: Sequence[str] | None = None,
    *,
    jobs: int = 2,
    executor: Executor | None = None,
    progress: bool = True,
    echo: Callable[[str], None] | None = None,
    policy: DeadlinePolicy | None = None,
    **deadline,
) -> list[Outcome]:
    """Runs the unfinished jobs of several studies (:class:`runner.study_runner.StudyRunner`
    s) as ONE queue; returns one :class:`~runner.jobs.Outcome` per job.

    ``executor``: where the jobs run (default: a :class:`~runner.executors.LocalExecutor` of
    ``jobs`` slots, closed at the end; a given one is left open). ``only``: glob patterns on
    labels, in every study. ``policy``, or its arguments as keywords (``start_until``,
    ``finish_by``, ``unmeasured_cost_s``, ``drain``): :class:`~runner.deadline.DeadlinePolicy`.
    """
    policy = policy or DeadlinePolicy(**deadline)
    own = executor is None
    executor = LocalExecutor(jobs=jobs) if own else executor
    try:
        return _run(runners, only, executor, policy, progress, echo)
    finally:
        if own:
            executor.close()


def _run(runners, only, executor, policy, progress, echo) -> list[Outcome]:
    for runner in runners:
        runner.executor = executor
    queue = plan(runners, only, policy)
    title = " + ".join(r.study.name for r in runners)
    bar = _bar(title, len(queue.jobs)) if progress else None
    say = echo or (bar.write if bar is not None else print)
    say(f"{queue.lines[0]}; {executor.slots} at a time ({executor.name})")
    for line in queue.lines[1:]:
        say(line)

    def report(outcome: Outcome) -> None:
        say(_line(outcome))
        if bar is not None:
            bar.update(1)

    t0 = time.perf_counter()
    try:
        outcomes = queue.skipped + drive(queue.jobs, executor, policy, report)
    except KeyboardInterrupt:
        say(
            "interrupted: stopping the runs (they resume from their checkpoints next time)"
        )
        executor.terminate_all()
        raise
    finally:
        if bar is not None:
            bar.close()
    say(_summary(title, outcomes, (time.perf_counter() - t0) / 3600))
    return outcomes


def _bar(title: str, total: int):
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=title, unit="run", dynamic_ncols=True)
