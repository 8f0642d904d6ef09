"""Where the jobs run: the executor interface and the local executor (two processes).

An executor runs :class:`~runner.work.Work` s and hands their results back one at a time; the
queue (:func:`runner.queue.run_studies`) decides what to submit and when (the deadline
policy), the driver collects. :class:`LocalExecutor` runs ``jobs`` at a time on this machine;
:class:`runner.ray_executor.RayExecutor` runs each job as a Ray task on a cluster.
:func:`runner.executor_choice.make_executor` builds either from the command line's
``--executor``.

Examples:
    >>> import sys, tempfile
    >>> from experiments.runner.work import Step, Work
    >>> step = Step("evaluate", "evaluation", (sys.executable, "-c", "pass"), "x.log")
    >>> with LocalExecutor(jobs=1) as ex:
    ...     handle = ex.submit(Work("x", tempfile.mkdtemp(), ".", (step,)))
    ...     ex.wait_one({handle})[1].ok
    True
"""

from __future__ import annotations

import abc
from collections.abc import Collection, Hashable
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait

from .processes import ProcessGroup
from .work import Work, WorkResult, execute


class Executor(abc.ABC):
    """Runs jobs; ``slots`` of them at a time (the queue submits no more than that)."""

    #: ``"local"`` or ``"ray"``: recorded in every run's record.
    name: str

    @property
    @abc.abstractmethod
    def slots(self) -> int:
        """How many jobs run at the same time."""

    @abc.abstractmethod
    def submit(self, work: Work, *, cuda: bool = False) -> Hashable:
        """Starts ``work`` (``cuda``: the run trains on a GPU); returns its handle."""

    @abc.abstractmethod
    def wait_one(self, handles: Collection[Hashable]) -> tuple[Hashable, WorkResult]:
        """Waits until one of ``handles`` is done; returns it and its result (a job that
        crashed gives a failed result, never an exception)."""

    @abc.abstractmethod
    def terminate_all(self) -> None:
        """Stops the jobs going (they resume from their checkpoints next time)."""

    @abc.abstractmethod
    def close(self) -> None:
        """Releases what the executor holds (the jobs must be done or stopped)."""

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class LocalExecutor(Executor):
    """``jobs`` jobs at a time in subprocesses of this machine (today's runner).

    Args:
        jobs: runs at the same time (one torch thread each).
    """

    name = "local"

    def __init__(self, *, jobs: int = 2) -> None:
        if not isinstance(jobs, int) or isinstance(jobs, bool) or jobs < 1:
            raise ValueError(f"jobs must be an integer >= 1, got {jobs!r}.")
        self.jobs = jobs
        self.processes = ProcessGroup()
        self._pool = ThreadPoolExecutor(max_workers=jobs)

    @property
    def slots(self) -> int:
        return self.jobs

    def submit(self, work: Work, *, cuda: bool = False) -> Future:
        return self._pool.submit(execute, work, self.processes)

    def wait_one(self, handles: Collection[Future]) -> tuple[Future, WorkResult]:
        done, _ = wait(handles, return_when=FIRST_COMPLETED)
        future = next(iter(done))
        try:
            return future, future.result()
        except Exception as err:  # a bug in a job must not stop the others
            return future, WorkResult(
                "?", ok=False, message=f"{type(err).__name__}: {err}"
            )

    def terminate_all(self) -> None:
        self.processes.terminate_all()

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)
