"""Time to reach a level, with the runs that never reach it kept (right-censored).

A run that has not reached a level by its end is not dropped: its time is *censored* at its
length ("at least this long"). Per buffer, the Kaplan-Meier estimate of the survival function
(``scipy.stats.ecdf`` on ``scipy.stats.CensoredData``) gives the median time to reach the
level, with the 95 % CI read off the pointwise log-log band (Brookmeyer and Crowley's
construction: the times at which the band crosses one half); a median or bound that the
curve never gets to is ``inf`` ("not reached").

Examples:
    >>> first_reach([10, 20, 30], [0.1, 0.6, 0.9], threshold=0.5)
    Reach(time=20.0, reached=True)
    >>> first_reach([10, 20, 30], [0.1, 0.2, 0.3], threshold=0.5)
    Reach(time=30.0, reached=False)
    >>> km_median([3, 5, 5, 8, 6, 10], [True, True, True, True, False, False])
    (5.0, 3.0, inf)
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Sequence

import numpy as np

from .statistics import first_crossing_steps


@dataclasses.dataclass(frozen=True)
class Reach:
    """When a curve first exceeds a level: ``time`` (the first point above it), or, when it
    never does (``reached=False``), the curve's last point, a lower bound (right-censored)."""

    time: float
    reached: bool

    def text(self, unit: str = "steps") -> str:
        """``"20,000"`` or ``"not within 100,000 steps"``.

        Examples:
            >>> Reach(20000.0, True).text(), Reach(1e5, False).text()
            ('20,000', 'not within 100,000 steps')
        """
        return (
            f"{self.time:,.0f}"
            if self.reached
            else f"not within {self.time:,.0f} {unit}"
        )


def first_reach(
    steps: Sequence[float], values: Sequence[float], *, threshold: float
) -> Reach | None:
    """The first step at which ``values`` exceeds ``threshold``
    (:func:`~.statistics.first_crossing_steps`), censored at the last step when it never does;
    ``None`` for an empty curve."""
    if not len(steps):
        return None
    t = first_crossing_steps(steps, values, threshold=threshold)
    return Reach(float(max(steps)), False) if t is None else Reach(t, True)


def km_median(
    times: Sequence[float], reached: Sequence[bool], *, ci: float = 0.95
) -> tuple[float, float, float]:
    """The Kaplan-Meier median time to the event and its CI (``inf``: not reached).

    ``times[i]`` is run ``i``'s time to the event when ``reached[i]``, else the time it was
    followed for (censored). The median is the first time at which the estimated survival
    S(t) = P(T > t) is at most one half; the CI's bounds are the first times at which the lower
    and the upper bound of the pointwise log-log band of S are (Brookmeyer and Crowley 1982;
    the construction of ``lifelines``' ``median_survival_times`` on the band).

    Raises:
        ValueError: when ``times`` and ``reached`` differ in length or are empty.
    """
    from scipy import stats

    t = np.asarray(times, dtype=np.float64)
    hit = np.asarray(reached, dtype=bool)
    if t.shape != hit.shape or t.ndim != 1 or not len(t):
        raise ValueError(
            f"times and reached must be non-empty and of one length, got {t.shape} "
            f"and {hit.shape}."
        )
    if not hit.any():
        return math.inf, math.inf, math.inf
    sf = stats.ecdf(stats.CensoredData(uncensored=t[hit], right=t[~hit])).sf
    with warnings.catch_warnings():
        # the log-log band is undefined where S is 0 or 1: it is S itself there
        warnings.simplefilter("ignore", RuntimeWarning)
        band = sf.confidence_interval(ci, method="log-log")
    q, p = sf.quantiles, sf.probabilities
    low = np.where(np.isnan(band.low.probabilities), p, band.low.probabilities)
    high = np.where(np.isnan(band.high.probabilities), p, band.high.probabilities)

    def first_at_half(s):
        below = np.nonzero(s <= 0.5 + 1e-12)[0]
        return float(q[below[0]]) if len(below) else math.inf

    return first_at_half(p), first_at_half(low), first_at_half(high)


def fmt_time(x: float) -> str:
    """A time as the tables print it: grouped thousands, ``not reached`` for ``inf``.

    Examples:
        >>> fmt_time(24000.0), fmt_time(math.inf)
        ('24,000', 'not reached')
    """
    return "not reached" if math.isinf(x) else f"{x:,.0f}"
