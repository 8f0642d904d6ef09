"""A job of the queue (a run, or a UUV study's fixed-PID evaluation) and its outcome."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

from .deadline import Cost
from .work import Work

#: The statuses of an :class:`Outcome`, in the order the summary counts them.
STATUSES = ("done", "skipped", "failed", "deferred")


@dataclasses.dataclass
class Outcome:
    """What happened to one job: ``status`` is ``"done"``, ``"skipped"`` (already done),
    ``"failed"`` or ``"deferred"`` (not started: see :mod:`runner.deadline`)."""

    label: str
    status: str
    wall_s: float = 0.0
    message: str = ""


@dataclasses.dataclass(frozen=True)
class Job:
    """One job: ``work`` for a worker, ``collect(executor_name)`` for the driver once it
    succeeded (copies, records, commits; returns the commit's message), ``cost`` for the
    deadline policy, ``is_complete`` (done meanwhile, e.g. by another runner), ``trains``
    (a training run, not the fixed PID's evaluation), ``cuda`` (it trains on a GPU)."""

    label: str
    work: Work
    collect: Callable[[str], str]
    cost: Cost
    is_complete: Callable[[], bool]
    trains: bool = True
    cuda: bool = False

    def renamed(self, label: str) -> Job:
        return dataclasses.replace(self, label=label)
