"""The deadline policy: which job may start when its turn comes (a study spans sessions).

A job whose turn comes once the queue drains (``kill -USR1 <runner>``), after
``--start-until``, after ``--finish-by``, or whose cost (read when its turn comes, so runs
that landed meanwhile count) would take it past ``--finish-by`` is not started: it is
*deferred* and starts at the next launch; the runs going finish and land. A job of
unmeasured cost is charged ``--unmeasured-cost`` when given, and otherwise starts while it is
earlier than ``--finish-by``.

Examples:
    >>> import time
    >>> policy = DeadlinePolicy(finish_by=time.time() + 60)
    >>> policy.why_not(lambda: 3600.0)[:44]
    'not started: it would end after --finish-by '
    >>> policy.why_not(lambda: None) is None
    True
"""

from __future__ import annotations

import argparse
import datetime
import math
import threading
import time
from collections.abc import Callable

#: A job's cost in seconds, read when its turn comes (None: nothing like it is measured).
Cost = Callable[[], "float | None"]


def _stamp(when: float) -> str:
    return datetime.datetime.fromtimestamp(when).strftime("%H:%M")


class DeadlinePolicy:
    """When jobs may start (see the module docstring).

    Args:
        start_until: start no job after this ``time.time()``.
        finish_by: start no job that would end after this ``time.time()``.
        unmeasured_cost_s: the seconds to charge a job nothing measures (with ``finish_by``).
        drain: once set, start no job.
    """

    def __init__(
        self,
        *,
        start_until: float | None = None,
        finish_by: float | None = None,
        unmeasured_cost_s: float | None = None,
        drain: threading.Event | None = None,
    ) -> None:
        if unmeasured_cost_s is not None and not (
            unmeasured_cost_s > 0 and math.isfinite(unmeasured_cost_s)
        ):
            raise ValueError(
                "unmeasured_cost_s must be a finite number of seconds > 0, "
                f"got {unmeasured_cost_s!r}."
            )
        self.start_until, self.finish_by = start_until, finish_by
        self.unmeasured_cost_s = unmeasured_cost_s
        self.drain = drain if drain is not None else threading.Event()

    def charge(
        self, cost_s: float | None, *, trains: bool = True
    ) -> tuple[float | None, str]:
        """A job's cost and its source: the measured one, else ``unmeasured_cost_s`` (only
        for a job that ``trains``: not the fixed PID's evaluation)."""
        if cost_s is None and self.unmeasured_cost_s is not None and trains:
            return (
                self.unmeasured_cost_s,
                "--unmeasured-cost: nothing like it is measured",
            )
        return cost_s, "from runs like it"

    def why_not(self, cost: Cost, *, trains: bool = True) -> str | None:
        """Why a job whose turn comes now does not start (None: it starts)."""
        now = time.time()
        if self.drain.is_set():
            return "not started: the queue is draining"
        if self.start_until is not None and now > self.start_until:
            return f"not started: its turn came after --start-until {_stamp(self.start_until)}"
        if self.finish_by is None:
            return None
        if now > self.finish_by:
            return (
                f"not started: its turn came after --finish-by {_stamp(self.finish_by)}"
            )
        cost_s, source = self.charge(cost(), trains=trains)
        if cost_s is not None and now + cost_s > self.finish_by:
            return (
                f"not started: it would end after --finish-by {_stamp(self.finish_by)} "
                f"(it should take {cost_s / 60:.1f} min, {source})"
            )
        return None

    def unmeasured_note(self, study: str, labels: list[str]) -> str | None:
        """The line that says how the study's runs of unmeasured cost are treated."""
        if self.finish_by is None or not labels:
            return None
        how = (
            f"are charged --unmeasured-cost {self.unmeasured_cost_s / 60:g} min"
            if self.unmeasured_cost_s is not None
            else "start whenever their turn comes before --finish-by"
        )
        more = ", ..." if len(labels) > 3 else ""
        return (
            f"{study}: {len(labels)} runs of unmeasured cost {how} "
            f"({', '.join(labels[:3])}{more})"
        )


def clock_time(text: str) -> float:
    """``HH:MM`` -> the ``time.time()`` of its next occurrence (today, or tomorrow if past)."""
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


def minutes(text: str) -> float:
    """``MIN`` (minutes, > 0) -> seconds (``--unmeasured-cost``)."""
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(
            f"--unmeasured-cost takes minutes > 0, got {text!r}"
        )
    return value * 60.0
