"""The statistics of the study, as pure functions of per-seed scores.

rliable (Agarwal et al. 2021) for means and IQMs with stratified-bootstrap CIs and the
probability of improvement; ``scipy.stats.bootstrap`` for differences and ratios of two
independent groups; ``arch``'s bootstrap of whole seeds for the curves' bands. With 2-5 seeds a
bootstrap CI is coarse (it cannot be wider than the range of the seeds' values).

Examples:
    >>> first_crossing([0.0] * 150 + [1.0] * 200, threshold=0.5, window=100)
    201
    >>> first_crossing([0.0] * 50, threshold=0.5, window=10) is None
    True
    >>> verdict(0.1, 0.3), verdict(-0.3, 0.1), verdict(-0.3, -0.1)
    ('holds', 'not determinable (CI includes 0)', 'does not hold (CI below 0)')
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Mapping, Sequence

import numpy as np

from .paper import WINDOW


@contextlib.contextmanager
def _numpy_seed(seed: int):
    """rliable 1.2.0's StratifiedBootstrap draws from NumPy's global generator: seed it here and
    restore it afterwards, so every interval is reproducible."""
    state = np.random.get_state()
    np.random.seed(seed)
    try:
        yield
    finally:
        np.random.set_state(state)


def moving_average(values: Sequence[float], window: int) -> np.ndarray:
    """Trailing mean over full windows: element ``i`` is the mean of ``values[i : i + window]``
    (episodes ``i + 1 .. i + window``); empty when there are fewer than ``window`` values.

    Examples:
        >>> moving_average([1, 2, 3, 4], 2).tolist()
        [1.5, 2.5, 3.5]
    """
    if not isinstance(window, int) or window < 1:
        raise ValueError(f"window must be a positive integer, got {window!r}.")
    v = np.asarray(values, dtype=np.float64)
    if len(v) < window:
        return np.zeros(0)
    # each window summed on its own (no running-sum drift over long runs)
    return np.lib.stride_tricks.sliding_window_view(v, window).mean(axis=1)


def first_crossing(
    values: Sequence[float], *, threshold: float, window: int = WINDOW
) -> int | None:
    """The first episode (1-based) at which the mean of the last ``window`` episodes exceeds
    ``threshold`` (full windows only, so the first ``window - 1`` episodes cannot count); ``None``
    when it never does."""
    ma = moving_average(values, window)
    above = np.nonzero(ma > threshold)[0]
    return int(above[0]) + window if len(above) else None


def first_crossing_steps(
    steps: Sequence[float], values: Sequence[float], *, threshold: float
) -> float | None:
    """The first step at which a curve (e.g. the periodic evaluation) exceeds ``threshold``."""
    above = [s for s, v in zip(steps, values, strict=True) if v > threshold]
    return float(above[0]) if above else None


def interval_estimates(
    scores: Mapping[str, Sequence[float]],
    *,
    reps: int = 10_000,
    seed: int = 0,
    ci: float = 0.95,
) -> dict[str, dict[str, float]]:
    """Per key, the mean and the IQM of its per-seed scores with stratified-bootstrap CIs (rliable).

    Keys with the same number of seeds are bootstrapped together as the "tasks" of one rliable
    score matrix ``[seeds, keys]``: the stratified bootstrap resamples the seeds of each task on its
    own, so each key's interval is the one a bootstrap of that key alone gives, at the cost of one.

    Returns ``{key: {"n", "mean", "mean_lo", "mean_hi", "iqm", "iqm_lo", "iqm_hi"}}``.

    Examples:
        >>> est = interval_estimates({"a": [1.0, 2.0, 3.0, 4.0]}, reps=200)
        >>> est["a"]["mean"], est["a"]["mean_lo"] <= 2.5 <= est["a"]["mean_hi"]
        (2.5, True)
    """
    from rliable import library as rly
    from scipy import stats

    groups: dict[int, list[str]] = {}
    for k, v in scores.items():
        if len(v):
            groups.setdefault(len(v), []).append(k)
    out = {}
    for n, keys in groups.items():
        # [seeds, keys]
        matrix = np.stack(
            [np.asarray(scores[k], dtype=np.float64) for k in keys], axis=1
        )

        # per task: mean, then IQM (rliable's aggregate_iqm is trim_mean(0.25))
        def aggregate(s):
            return np.concatenate(
                [s.mean(axis=0), stats.trim_mean(s, proportiontocut=0.25, axis=0)]
            )

        with _numpy_seed(seed):
            point, interval = rly.get_interval_estimates(
                {"m": matrix}, aggregate, reps=reps, confidence_interval_size=ci
            )
        p, lo, hi = point["m"], interval["m"][0], interval["m"][1]
        m = len(keys)
        for j, k in enumerate(keys):
            out[k] = {
                "n": n,
                "mean": float(p[j]),
                "mean_lo": float(lo[j]),
                "mean_hi": float(hi[j]),
                "iqm": float(p[m + j]),
                "iqm_lo": float(lo[m + j]),
                "iqm_hi": float(hi[m + j]),
            }
    return {k: out[k] for k in scores if k in out}


def probability_of_improvement(
    x: Sequence[float],
    y: Sequence[float],
    *,
    reps: int = 10_000,
    seed: int = 0,
    ci: float = 0.95,
) -> tuple[float, float, float]:
    """P(X > Y) over seeds (ties count one half; rliable) and its stratified-bootstrap CI.

    ``x`` and ``y`` are the scores of one task (1-D), or ``[runs, tasks]`` matrices with the
    same tasks as columns (the runs may differ in number): the average over tasks of each
    task's P(X > Y), as rliable defines it across tasks.

    Examples:
        >>> probability_of_improvement([1.0, 2.0, 3.0], [1.0, 2.0, 3.0], reps=100)[0]
        0.5
        >>> probability_of_improvement([[2.0, 0.0]], [[1.0, 1.0]], reps=10)[0]  # 1 and 0
        0.5
    """
    from rliable import library as rly
    from rliable import metrics

    a, b = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    a = a.reshape(-1, 1) if a.ndim == 1 else a
    b = b.reshape(-1, 1) if b.ndim == 1 else b
    if a.ndim != 2 or b.ndim != 2 or a.shape[1] != b.shape[1]:
        raise ValueError(
            "x and y must be 1-D or [runs, tasks] with the same tasks, got shapes "
            f"{a.shape} and {b.shape}."
        )
    with _numpy_seed(seed):
        point, interval = rly.get_interval_estimates(
            {"p": (a, b)},
            metrics.probability_of_improvement,
            reps=reps,
            confidence_interval_size=ci,
        )
    return (
        float(point["p"]),
        float(np.ravel(interval["p"])[0]),
        float(np.ravel(interval["p"])[1]),
    )


def across_tasks(
    scores: Mapping[str, np.ndarray],
    *,
    reps: int = 10_000,
    seed: int = 0,
    ci: float = 0.95,
) -> dict[str, tuple[float, float, float]]:
    """Per key, the IQM over runs and tasks of a ``[runs, tasks]`` score matrix, with its
    stratified-bootstrap CI (rliable: the runs of each task are resampled on their own, so every
    task keeps its weight; the tasks are the columns, in one order for every key).

    Examples:
        >>> m = np.array([[1.0, 2.0], [2.0, 3.0], [3.0, 4.0], [4.0, 5.0]])
        >>> across_tasks({"a": m}, reps=200)["a"][0]  # the mean of the middle half: 2,3 and 3,4
        3.0
    """
    from rliable import library as rly
    from rliable import metrics

    matrices = {k: np.asarray(v, dtype=np.float64) for k, v in scores.items()}
    for k, m in matrices.items():
        if m.ndim != 2 or 0 in m.shape:
            raise ValueError(
                f"scores[{k!r}] must be a non-empty [runs, tasks] matrix, got shape {m.shape}."
            )
    with _numpy_seed(seed):
        point, interval = rly.get_interval_estimates(
            matrices,
            lambda m: np.array([metrics.aggregate_iqm(m)]),
            reps=reps,
            confidence_interval_size=ci,
        )
    return {
        k: (
            float(point[k][0]),
            float(np.ravel(interval[k])[0]),
            float(np.ravel(interval[k])[1]),
        )
        for k in matrices
    }


def _two_sample_ci(
    x, y, statistic, *, reps: int, seed: int, ci: float
) -> tuple[float, float, float]:
    from scipy import stats

    a, b = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    point = float(statistic(a, b, axis=-1))
    if len(a) < 2 or len(b) < 2:
        return point, math.nan, math.nan
    if np.ptp(a) == 0 and np.ptp(b) == 0:  # no spread: every resample gives the point
        return point, point, point
    res = stats.bootstrap(
        (a, b),
        statistic,
        paired=False,
        vectorized=True,
        method="percentile",
        n_resamples=reps,
        confidence_level=ci,
        rng=np.random.default_rng(seed),
    )
    return (
        point,
        float(res.confidence_interval.low),
        float(res.confidence_interval.high),
    )


def difference_ci(
    x: Sequence[float],
    y: Sequence[float],
    *,
    reps: int = 10_000,
    seed: int = 0,
    ci: float = 0.95,
) -> tuple[float, float, float]:
    """mean(x) - mean(y) with a percentile bootstrap CI (scipy.stats.bootstrap, seeds resampled
    independently in each group); the bounds are NaN when a group has fewer than two seeds."""
    return _two_sample_ci(
        x,
        y,
        lambda a, b, axis=-1: a.mean(axis=axis) - b.mean(axis=axis),
        reps=reps,
        seed=seed,
        ci=ci,
    )


def ratio_ci(
    x: Sequence[float],
    y: Sequence[float],
    *,
    reps: int = 10_000,
    seed: int = 0,
    ci: float = 0.95,
) -> tuple[float, float, float]:
    """mean(x) / mean(y) with a percentile bootstrap CI (as :func:`difference_ci`); meaningful for
    positive scores only (NaN when mean(y) <= 0)."""
    if np.mean(y) <= 0:
        return math.nan, math.nan, math.nan

    def ratio(a, b, axis=-1):
        den = b.mean(axis=axis)
        return np.where(
            den > 0, a.mean(axis=axis) / np.where(den > 0, den, 1.0), np.nan
        )

    p, lo, hi = _two_sample_ci(x, y, ratio, reps=reps, seed=seed, ci=ci)
    return float(p), lo, hi


def curve_band(
    curves: np.ndarray, *, reps: int = 2_000, seed: int = 0, ci: float = 0.95
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean over seeds of ``curves`` ``[seeds, T]`` and its 95% percentile-bootstrap band.

    Whole seeds are resampled (arch's ``IIDBootstrap``, the bootstrap rliable builds on; with one
    task the stratified bootstrap is this one), so each resample is a set of complete curves and
    the band is as smooth as the curves.
    """
    from arch.bootstrap import IIDBootstrap

    c = np.asarray(curves, dtype=np.float64)
    if c.ndim != 2 or c.shape[1] == 0:
        raise ValueError(
            f"curves must be a non-empty [seeds, T] array, got shape {c.shape}."
        )
    mean = c.mean(axis=0)
    if c.shape[0] < 2 or np.ptp(c, axis=0).max() == 0:
        return mean, mean.copy(), mean.copy()
    bs = IIDBootstrap(c, seed=np.random.default_rng(seed))
    lo, hi = bs.conf_int(
        lambda x: x.mean(axis=0), reps=reps, method="percentile", size=ci
    )
    return mean, lo, hi


def verdict(lo: float, hi: float, *, null: float = 0.0) -> str:
    """The mechanical reading of an effect's CI: ``"holds"`` when it lies above
    ``null``, ``"does not hold (CI below ...)"`` when below, ``"not determinable (CI
    includes ...)"`` otherwise."""
    if lo != lo or hi != hi:
        return "not determinable (too few seeds for a CI)"
    if lo > null:
        return "holds"
    if hi < null:
        return f"does not hold (CI below {null:g})"
    return f"not determinable (CI includes {null:g})"
