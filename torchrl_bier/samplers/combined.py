"""Combined Experience Replay (Zhang & Sutton 2017), the paper's baseline, for a trainer
that extends ``T`` new steps and then draws ``K`` samples: sample ``k`` forces the new
steps ``[floor(k T / K), floor((k + 1) T / K))`` into a uniform batch
(:guide:`docs/design-notes.md#samplers-combined`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from torchrl.data.replay_buffers.samplers import Sampler

from torchrl_bier.checks import check_int
from torchrl_bier.samplers.period import SamplePeriod

__all__ = ["CombinedSampler"]


def forced_steps(k: int, steps: int, period: int) -> tuple[int, int]:
    """The new time steps ``[lo, hi)`` that sample ``k`` of a period of ``period`` samples forces.

    ``lo = floor(k T / K)``, ``hi = max(floor((k + 1) T / K), lo + 1)``; ``k`` wraps
    around modulo ``K``.

    Examples:
        >>> [forced_steps(k, 4, 2) for k in range(3)]  # K < T: two steps per sample, then wrap
        [(0, 2), (2, 4), (0, 2)]
        >>> [forced_steps(k, 2, 4) for k in range(4)]  # K > T: each step in two samples
        [(0, 1), (0, 1), (1, 2), (1, 2)]
    """
    k = k % period
    lo = k * steps // period
    hi = max((k + 1) * steps // period, lo + 1)
    return lo, min(hi, steps)


class CombinedSampler(Sampler):
    """Uniform sampling with the newest transitions forced into the batches, in time order (CER).

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
        >>> from torchrl_bier.samplers import CombinedSampler
        >>> rb = TensorDictReplayBuffer(storage=LazyTensorStorage(100),
        ...     sampler=CombinedSampler(), batch_size=4)
        >>> _ = rb.extend(TensorDict({"x": torch.arange(50)}, [50]))
        >>> rb.sampler.set_period(50)  # one update per new step
        >>> rb.sampler.forced_rows()  # the first sample forces step 0
        tensor([0])
        >>> _ = rb.sample()
        >>> rb.sampler.forced_rows(), rb.sampler.samples_since_extend
        (tensor([1]), 1)
    """

    requires_shared_state = True

    def __init__(self) -> None:
        self._reset()

    def _reset(self) -> None:
        # [T, E] rows of the new steps
        self._steps = torch.zeros(0, 0, dtype=torch.long)
        self._period = SamplePeriod(announce_carries=False, counts_before_first=False)

    @property
    def samples_since_extend(self) -> int:
        """Samples drawn since the last ``extend`` (``k``)."""
        return self._period.k

    @property
    def period(self) -> int:
        """``K``: the samples the new steps are spread over."""
        return self._period.period

    def set_period(self, num_samples: int) -> None:
        """Announces that ``num_samples`` samples follow the last ``extend`` (call it
        after the extend)."""
        self._period.announce(num_samples)

    def extend(self, index) -> None:
        if isinstance(index, tuple):
            raise ValueError(
                "CombinedSampler works on one-dimensional storages (ndim=1)."
            )
        # on the CPU, like the rows sample() draws (the writer returns the index on the
        # data's device)
        index = torch.as_tensor(index, dtype=torch.long, device="cpu")
        if index.ndim >= 2:
            steps = index.shape[-1]
            rows = index.reshape(-1, steps).t()  # [T, E]
        else:  # one stream: [N, 1]
            rows = index.reshape(-1, 1)
        self._period.start(rows.shape[0])
        self._steps = rows.clone()

    def add(self, index) -> None:
        self.extend(torch.as_tensor(index, dtype=torch.long).reshape(1))

    def forced_rows(self) -> torch.Tensor:
        """The storage rows the next sample forces (``[0]`` before any extend)."""
        steps = self._steps.shape[0]
        if steps == 0:
            return torch.zeros(0, dtype=torch.long)
        lo, hi = forced_steps(self._period.k, steps, self._period.period)
        rows = self._steps[lo:hi].reshape(-1)
        return rows[rows >= 0]

    def sample(self, storage, batch_size: int) -> tuple[torch.Tensor, dict]:
        check_int("batch_size", batch_size, minimum=1)
        if storage.ndim != 1:
            raise ValueError(
                "CombinedSampler works on one-dimensional storages (ndim=1)."
            )
        n = len(storage)
        if n == 0:
            raise RuntimeError("Cannot sample from an empty storage: extend it first.")
        index = torch.randint(n, (batch_size,), generator=self._rng)
        forced = self.forced_rows()
        forced = forced[forced < n][:batch_size]
        if forced.numel():
            slots = torch.randperm(batch_size, generator=self._rng)[: forced.numel()]
            index[slots] = forced
        self._period.sampled()
        return index, {}

    def state_dict(self) -> dict[str, Any]:
        return {
            "steps": self._steps.clone(),
            "k": self._period.k,
            "period": self._period.period,
            "extended": self._period.extended,
        }

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        if "steps" not in state_dict:
            raise ValueError(
                "This CombinedSampler state was written by an older torchrl-bier (newest-row CER) "
                "and cannot be loaded."
            )
        self._steps = torch.as_tensor(state_dict["steps"], dtype=torch.long).clone()
        period = self._period
        period.k = int(state_dict["k"])
        period.period = int(state_dict["period"])
        period.extended = bool(state_dict["extended"])
        period.announced = False

    def _empty(self) -> None:
        self._reset()

    def dumps(self, path) -> None:
        path = Path(path)
        path.mkdir(exist_ok=True)
        torch.save(self.state_dict(), path / "combined_sampler.pt")

    def loads(self, path) -> None:
        self.load_state_dict(
            torch.load(Path(path) / "combined_sampler.pt", weights_only=True)
        )

    def __repr__(self) -> str:
        return (
            f"CombinedSampler(new_steps={self._steps.shape[0]}, envs={self._steps.shape[1]}, "
            f"k={self._period.k}, period={self._period.period})"
        )
