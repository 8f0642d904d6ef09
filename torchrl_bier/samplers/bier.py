"""BIER's mini-batch: ``round(optimistic_fraction * batch_size)`` rows from B2 (uniform),
the rest from B1 by a recency rule, each row's memory in ``"memory"`` (0 = B1, 1 = B2);
:guide:`docs/design-notes.md#samplers-bier`.

Examples:
    >>> import torch
    >>> from tensordict import TensorDict
    >>> from torchrl.data import TensorDictReplayBuffer
    >>> from torchrl_bier.samplers import BIERSampler
    >>> from torchrl_bier.storages import BIERStorage
    >>> from torchrl_bier.writers import BIERWriter
    >>> rb = TensorDictReplayBuffer(
    ...     storage=BIERStorage(sequential_capacity=10_000, optimistic_capacity=1000),
    ...     sampler=BIERSampler(recency="exponential", exponential_half_life=100.0),
    ...     writer=BIERWriter(), batch_size=256)
    >>> rb.set_rng(torch.Generator().manual_seed(0))
    >>> _ = rb.extend(TensorDict({("next", "reward"): torch.randn(4000, 1)}, [4000]))
    >>> batch = rb.sample()
    >>> int((batch["memory"] == 1).sum()), int((batch["memory"] == 0).sum())
    (128, 128)
"""

from __future__ import annotations

from typing import Any

import torch
from torchrl.data.replay_buffers.samplers import Sampler

from torchrl_bier.checks import check_int, check_number
from torchrl_bier.samplers.period import SamplePeriod
from torchrl_bier.samplers.recency import (
    ere_window,
    sample_ages_exponential,
    sample_ages_slices,
    sample_ages_uniform,
    sample_trajectory_runs,
)
from torchrl_bier.storages.bier import BIERStorage
from torchrl_bier.storages.defaults import (  # noqa: F401 (RECENCY_RULES: re-exported)
    RECENCY_RULES,
    SAMPLER_FIELDS,
    SamplerSettings,
    settings_from,
)
from torchrl_bier.storages.state_file import JsonStateFile

__all__ = ["BIERSampler", "RECENCY_RULES"]


class BIERSampler(JsonStateFile, Sampler):
    """Samples n transitions from each BIER memory.

    Keyword Args:
        settings (SamplerSettings, optional): the sampling settings (a
            :class:`~torchrl_bier.storages.defaults.BIERSettings` also fits; ``None``:
            the defaults). Each field is also an attribute (``sampler.recency``).
        **overrides: :class:`~torchrl_bier.storages.defaults.SamplerSettings` fields
            (``recency=``, ``sequence_length=``, ...) applied on top of ``settings``.

    Raises:
        TypeError, ValueError: a setting of the wrong type or out of range (named).

    Sampling uses the generator set by ``rb.set_rng`` when there is one.

    Examples:
        >>> from torchrl_bier.samplers import BIERSampler
        >>> sampler = BIERSampler(recency="ere")
        >>> sampler.set_period(400)  # 400 updates follow this extend
        >>> sampler.state_dict()["period"], sampler.settings.recency
        (400, 'ere')
    """

    requires_shared_state = True
    state_file = "bier_sampler.json"  # of dumps / loads

    def __init__(
        self, *, settings: SamplerSettings | None = None, **overrides: Any
    ) -> None:
        settings = settings_from(
            SamplerSettings, settings, overrides, owner="BIERSampler"
        )
        for name in SAMPLER_FIELDS:
            setattr(self, name, getattr(settings, name))
        self._period = SamplePeriod()
        self._progress: float | None = None

    @property
    def settings(self) -> SamplerSettings:
        """The sampling settings (as the attributes hold them now)."""
        return SamplerSettings(**{name: getattr(self, name) for name in SAMPLER_FIELDS})

    # ---------------------------------------------------------------- progress
    def set_period(self, num_samples: int) -> None:
        """Announces that ``num_samples`` samples follow the last ``extend`` (ERE's ``K``;
        :guide:`docs/design-notes.md#samplers-period`)."""
        self._period.announce(num_samples)

    def set_progress(self, fraction: float | None) -> None:
        """Fixes ERE's ``k / K`` to ``fraction`` in ``[0, 1]``; ``None`` returns to counting."""
        if fraction is not None:
            fraction = check_number("fraction", fraction, low=0.0, high=1.0)
        self._progress = fraction

    @property
    def progress(self) -> float:
        """ERE's current ``k / K``."""
        if self._progress is not None:
            return self._progress
        return self._period.progress

    def ere_window(self, n: int) -> int:
        """The number of most recent B1 rows ERE draws from, for ``n`` stored rows."""
        return ere_window(
            n,
            progress=self.progress,
            eta=self.ere_eta,
            c_min=self.ere_c_min,
            horizon=self.ere_horizon,
        )

    def extend(self, index) -> None:
        shape = getattr(index, "shape", ())
        self._period.start(int(shape[-1]) if len(shape) else 1)

    def add(self, index) -> None:
        self.extend(torch.as_tensor(index).reshape(1))  # one new step

    # ---------------------------------------------------------------- sampling
    def split(
        self, batch_size: int, n_sequential: int, n_optimistic: int
    ) -> tuple[int, int]:
        """Rows drawn from (B1, B2) for a batch, given the rows each memory holds."""
        if n_sequential == 0:
            return 0, batch_size
        want = int(round(batch_size * self.optimistic_fraction))
        m2 = min(want, n_optimistic)
        return batch_size - m2, m2

    def _sequential_ages(self, num: int, n: int) -> torch.Tensor:
        g = self._rng
        if self.recency == "ere":
            return sample_ages_uniform(num, self.ere_window(n), generator=g)
        if self.recency == "exponential":
            return sample_ages_exponential(
                num, n, half_life=self.exponential_half_life, generator=g
            )
        if self.recency == "slices":
            return sample_ages_slices(
                num, n, slice_len=self.slice_len, window=self.slice_window, generator=g
            )
        return sample_ages_uniform(num, n, generator=g)

    def _sequence_slots(self, storage: BIERStorage, num: int, n: int) -> torch.Tensor:
        g = self._rng
        if self.sequence_weighting == "exponential":
            half_life = self.exponential_half_life

            def ages(count):
                return sample_ages_exponential(
                    count, n, half_life=half_life, generator=g
                )
        else:
            window = min(self.sequence_window, n)

            def ages(count):
                return sample_ages_uniform(count, window, generator=g)

        numbers, previous = storage.trajectory_links()
        slots, _ = sample_trajectory_runs(
            num,
            n=n,
            cursor=storage.sequential.cursor,
            capacity=storage.sequential.capacity,
            numbers=numbers,
            previous=previous,
            length=self.sequence_length,
            sample_ages=ages,
        )
        return slots

    def sample(
        self, storage: BIERStorage, batch_size: int
    ) -> tuple[torch.Tensor, dict]:
        if not isinstance(storage, BIERStorage):
            raise ValueError(
                f"BIERSampler samples a BIERStorage, got {type(storage).__name__}."
            )
        check_int("batch_size", batch_size, minimum=1)
        n1, n2 = len(storage.sequential), len(storage.optimistic)
        if n1 + n2 == 0:
            raise RuntimeError(
                "Cannot sample from an empty BIER buffer: extend it first."
            )
        self._period.sampled()
        m1, m2 = self.split(batch_size, n1, n2)
        cap1 = storage.sequential.capacity
        if m1:
            if self.recency == "sequences":
                index = self._sequence_slots(storage, m1, n1)
            else:
                ages = self._sequential_ages(m1, n1)
                index = (storage.sequential.cursor - 1 - ages).remainder_(cap1)
        if m2:
            b2 = torch.randint(cap1, cap1 + n2, (m2,), generator=self._rng)
            index = torch.cat([index, b2]) if m1 else b2
        # i.i.d. draws from one memory are already in random order; mixed batches and
        # runs are not
        if self.shuffle and (
            (m1 and m2) or (m1 and self.recency in ("slices", "sequences"))
        ):
            index = index[torch.randperm(batch_size, generator=self._rng)]
        # B1 rows live below cap1, B2 rows from cap1 on
        memory = index >= cap1 if m1 else torch.ones(batch_size, dtype=torch.bool)
        return index, {"memory": memory.long()}

    # ------------------------------------------------------------------ state
    def state_dict(self) -> dict[str, Any]:
        period = self._period
        return {
            "samples_since_extend": period.k,
            "period": period.period,
            "period_set": period.announced,
            "progress": self._progress,
        }

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        period = self._period
        period.k = int(state_dict["samples_since_extend"])
        period.period = int(state_dict["period"])
        period.announced = bool(state_dict.get("period_set", False))
        self._progress = state_dict["progress"]

    def _empty(self) -> None:
        self._period.reset()

    def __repr__(self) -> str:
        rule = {
            "sequences": ("sequence_length", "sequence_weighting")
            + (
                ("exponential_half_life",)
                if self.sequence_weighting == "exponential"
                else ("sequence_window",)
            ),
            "ere": ("ere_eta", "ere_c_min", "ere_horizon"),
            "exponential": ("exponential_half_life",),
            "slices": ("slice_len", "slice_window"),
            "uniform": (),
        }[self.recency]
        fields = ", ".join(
            f"{name}={getattr(self, name)!r}"
            for name in ("optimistic_fraction", *rule, "shuffle")
        )
        return f"BIERSampler(recency={self.recency!r}, {fields})"
