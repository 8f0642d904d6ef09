"""The period-``K`` bookkeeping that ERE's ``k / K`` and CER's forced steps read
(:guide:`docs/design-notes.md#samplers-period`)."""

from __future__ import annotations

from torchrl_bier.checks import check_int

__all__ = ["SamplePeriod"]


class SamplePeriod:
    """``K`` (samples per period) and ``k`` (samples since the last ``extend``).

    Args:
        announce_carries: an announcement made when no sample followed the last
            ``extend`` also holds after the next one (BIER's rule; CER's: it does not).
        counts_before_first: samples drawn before the first ``extend`` count as a
            period (BIER's rule; CER's: the first period is ``T``).

    Examples:
        >>> from torchrl_bier.samplers.period import SamplePeriod
        >>> p = SamplePeriod(announce_carries=False, counts_before_first=False)
        >>> p.announce(7); p.start(steps=3)
        >>> p.period
        3
    """

    __slots__ = ("k", "period", "announced", "extended", "_carries", "_counts_first")

    def __init__(
        self, *, announce_carries: bool = True, counts_before_first: bool = True
    ) -> None:
        self._carries = announce_carries
        self._counts_first = counts_before_first
        self.reset()

    def reset(self) -> None:
        """Back to before any ``extend``: ``K = 1``, ``k = 0``."""
        self.k = 0
        self.period = 1
        self.announced = False
        self.extended = False

    def announce(self, num_samples: int) -> None:
        """``num_samples`` samples follow the last ``extend``.

        Raises:
            TypeError, ValueError: ``num_samples`` is not an int ``>= 1``.
        """
        self.period = check_int("num_samples", num_samples, minimum=1)
        self.announced = True

    def sampled(self) -> None:
        """One more sample of this period."""
        self.k += 1

    def start(self, steps: int) -> None:
        """A new period after an ``extend`` of ``steps`` new time steps."""
        if self.k and (self.extended or self._counts_first):
            self.period = self.k
        elif not (self.announced and self._carries):
            self.period = max(int(steps), 1)
        self.announced = False
        self.k = 0
        self.extended = True

    @property
    def progress(self) -> float:
        """``k / K`` in ``(0, 1]`` (``k`` counted from 1)."""
        return min(max(self.k, 1) / self.period, 1.0)
