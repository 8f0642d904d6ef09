"""The per-seed scores of one run (final and area-under-curve, crossings of the fixed PID)."""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from .paper import WINDOW
from .results import RunResult
from .statistics import first_crossing, first_crossing_steps
from .survival import Reach, first_reach

#: Episodes of a UUV training run whose normalised return is this far below the fixed PID count
#: as a "drop far below the PID" (the paper's wording has no number; this is the reading here).
DROP_MARGIN = 0.1


def run_scores(
    run: RunResult,
    *,
    window: int = WINDOW,
    pid: Mapping[str, float | None] | None = None,
) -> dict:
    """The per-seed numbers of one run.

    - ``final_eval``: the last periodic deterministic evaluation; ``late_eval``: the mean of the
      last three (less noisy than one point of a few episodes); ``auc_eval``: the mean over all
      evaluation points (the area under the evaluation curve divided by its length);
    - ``final_train``: mean of the last ``window`` training episodes; ``auc_train``: mean of all;
    - ``early_eval``: mean over the first third of the evaluation points after learning starts
      (:attr:`RunResult.learning_starts`: the points before score the untrained policy, the same
      for every buffer);
    - UUV, with a PID reference: ``crossing`` (episode at which the moving average first exceeds
      the PID's training reading, else None), ``eval_crossing`` (steps at which the evaluation
      first exceeds the PID on baseline, else None), ``spread`` (std of the training episodes'
      normalised return over the second half of the run), ``drops`` (share of the second half's
      episodes more than :data:`DROP_MARGIN` below the PID), ``eval_reach`` and
      ``eval_reach_episodes`` (:class:`~.survival.Reach`: the steps, and the training episodes
      finished by then, until the evaluation first exceeds the PID on baseline; censored at the
      run's end when it never does; None without the episode lengths' log).
    """
    _, train = run.scalar(run.train_metric)
    steps, ev = run.scalar(run.eval_metric)
    out = {
        "episodes": len(train),
        "frames": run.summary.get("frames", run.meta.get("frames")),
        "final_train": float(train[-window:].mean()) if len(train) else math.nan,
        "auc_train": float(train.mean()) if len(train) else math.nan,
        "final_eval": float(ev[-1]) if len(ev) else math.nan,
        "auc_eval": float(ev.mean()) if len(ev) else math.nan,
        "early_eval": _early(steps, ev, run.learning_starts),
        "late_eval": float(ev[-3:].mean()) if len(ev) else math.nan,
        "eval_steps": steps.tolist(),
        "eval_values": ev.tolist(),
    }
    if run.is_uuv:
        half = train[len(train) // 2 :]
        out["spread"] = float(half.std()) if len(half) else math.nan
        ref = (pid or {}).get("train")
        out["crossing"] = (
            first_crossing(train, threshold=ref, window=window)
            if ref is not None
            else None
        )
        out["drops"] = (
            float(np.mean(half < ref - DROP_MARGIN))
            if ref is not None and len(half)
            else math.nan
        )
        eref = (pid or {}).get("eval")
        out["eval_crossing"] = (
            first_crossing_steps(steps, ev, threshold=eref)
            if eref is not None
            else None
        )
        reach = first_reach(steps, ev, threshold=eref) if eref is not None else None
        out["eval_reach"] = reach
        out["eval_reach_episodes"] = _episodes_at(run, reach)
    return out


def _episodes_at(run: RunResult, reach: Reach | None) -> Reach | None:
    """The training episodes a run had finished at ``reach.time`` steps: those whose cumulative
    length (``episode/length``, all vehicles' episodes in the order they ended) fits in it (the
    episodes still running then are not counted); censored at all of the run's episodes."""
    lengths = run.scalar("episode/length")[1]
    if reach is None or not len(lengths):
        return None
    if not reach.reached:
        return Reach(float(len(lengths)), False)
    done = np.searchsorted(np.cumsum(lengths), reach.time, side="right")
    return Reach(float(done), True)


def _early(steps, values, learning_starts: int) -> float:
    """Mean of the first third (at least one) of the evaluation points after ``learning_starts``.

    Examples:
        >>> _early([10, 20, 30, 40, 50, 60, 70], [0, 3, 6, 9, 9, 9, 9], learning_starts=10)
        4.5
    """
    v = np.asarray(values, dtype=np.float64)[
        np.asarray(steps, dtype=np.float64) > learning_starts
    ]
    return float(v[: max(1, len(v) // 3)].mean()) if len(v) else math.nan
