"""Shared helpers of the training tests: a run killed after some collector batches."""

from __future__ import annotations

import pytest


class Killed(Exception):
    """What :func:`kill_after`'s callback raises: the run ends as a killed process would,
    without its final checkpoint."""


def kill_after(batches: int, then=None):
    """An ``on_iteration`` callback that kills the run after ``batches`` collector batches
    of the call (calling ``then(trainer, index)`` first, when given)."""

    def callback(trainer, index: int) -> None:
        if then is not None:
            then(trainer, index)
        if index + 1 >= batches:
            raise Killed(f"killed after {batches} batches")

    return callback


def train_until_killed(trainer) -> None:
    """Runs ``trainer`` (built with a :func:`kill_after` callback) until it is killed."""
    with pytest.raises(Killed):
        trainer.train()
