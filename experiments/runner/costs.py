"""What a run costs, from what the finished runs like it took (their records' wall times).

Examples:
    >>> length_overrides(["buffer.kind=cer", "total_frames=100000", "checkpoint_every_updates=10"])
    ('total_frames=100000',)
    >>> median([3.0, 1.0, 2.0, 10.0])
    2.5
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator, Sequence

from ..reporting.results import load_study
from .grids import Run

#: The overrides that set how long a run is (and hence what it costs); the buffer's do not.
LENGTH_KEYS = (
    "total_frames",
    "total_episodes",
    "eval_every_frames",
    "eval_episodes",
    "num_envs",
    "utd_ratio",
)
#: A run that resumes is charged at least this share of its cost (a trained run: exactly it).
MIN_SHARE = 0.1


def length_overrides(overrides: Iterable[str]) -> tuple[str, ...]:
    """The ``key=value`` overrides among :data:`LENGTH_KEYS`, sorted (two runs of one preset
    with the same ones cost about the same, whatever their buffer)."""
    return tuple(sorted(o for o in overrides if o.split("=", 1)[0] in LENGTH_KEYS))


def total_frames(overrides: Iterable[str]) -> int | None:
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


def median(values: Sequence[float]) -> float:
    walls = sorted(values)
    mid = len(walls) // 2
    return walls[mid] if len(walls) % 2 else (walls[mid - 1] + walls[mid]) / 2


def _records(results_root: str) -> Iterator[dict]:
    studies = sorted(os.listdir(results_root)) if os.path.isdir(results_root) else []
    for name in studies:
        for result in load_study(results_root, name):
            yield result.meta


def measured_wall_s(results_root: str, run: Run) -> float | None:
    """The median train + evaluation wall time of the complete runs under ``results_root``
    (any study) with the run's preset and length (:func:`length_overrides`); failing that,
    of the runs of that preset that differ only in ``total_frames``, scaled by the frames
    (a slight over-estimate for a shorter run: the warm-up does not shrink). None when
    nothing like it is measured. Runs measured on another machine count as they are."""
    length, frames = length_overrides(run.overrides), total_frames(run.overrides)
    same, scaled = [], []
    for meta in _records(results_root):
        wall = float(meta.get("train_wall_s") or 0) + float(
            meta.get("eval_wall_s") or 0
        )
        if meta.get("preset") != run.preset or wall <= 0:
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
    walls = same or scaled
    return median(walls) if walls else None


def remaining_wall_s(cost: float | None, state: str, trained_s: float) -> float | None:
    """What is left of ``cost`` for a run in ``state`` (``"new"``, ``"resume"``,
    ``"trained"``) that has trained ``trained_s`` seconds: a resume is charged its cost less
    that (at least :data:`MIN_SHARE` of it), a trained run whose copy or evaluation is
    missing :data:`MIN_SHARE` of it.

    Examples:
        >>> remaining_wall_s(1000.0, "resume", 700.0), remaining_wall_s(1000.0, "trained", 0)
        (300.0, 100.0)
    """
    if cost is None:
        return None
    if state == "trained":
        return MIN_SHARE * cost
    if state == "resume":
        return max(cost - trained_s, MIN_SHARE * cost)
    return cost
