"""Per-episode statistics accumulated across collector batches.

Episodes of a batched environment span several collector batches and end at different
steps. :class:`EpisodeTracker` keeps running sums per environment and emits one record
per finished episode: return, length and, for the UUV task, the paper's RMSE and
normalised return (:guide:`docs/paper.md#the-metrics`):

- RMSE of an episode = sqrt(mean over its steps of e_L2^2);
- normalised return = mean over its steps of exp(-(C2 e_L2)^2) = r_t / C1 without the
  bonus.

Examples:
    >>> import torch
    >>> from tensordict import TensorDict
    >>> tracker = EpisodeTracker(num_envs=1, error_key=None)
    >>> data = TensorDict({"next": {"reward": torch.ones(1, 3, 1),
    ...     "done": torch.tensor([[[False], [False], [True]]])}}, batch_size=[1, 3])
    >>> [ep["return"] for ep in tracker.update(data)]
    [3.0]
"""

from __future__ import annotations

import math

import torch
from tensordict import TensorDictBase


class EpisodeTracker:
    """Accumulates per-environment episode sums over ``[num_envs, T]`` collector batches.

    Args:
        num_envs: number of environments in the batch (first dimension of the data).
        error_key: key under ``"next"`` of the per-step error norm e_L2 (``"e_l2"`` for
            the UUV task), or ``None`` for tasks without one (MuJoCo).
        error_scale: C2 of the paper's reward; only used with ``error_key``.
        success_key: key under ``"next"`` of a per-step success flag, or ``None``.
    """

    def __init__(
        self,
        *,
        num_envs: int,
        error_key: str | None = "e_l2",
        error_scale: float = 10.0,
        success_key: str | None = "success",
    ) -> None:
        if num_envs <= 0:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs}.")
        self.num_envs = num_envs
        self.error_key = error_key
        self.error_scale = float(error_scale)
        self.success_key = success_key
        self.episodes = 0
        self._ret = torch.zeros(num_envs, dtype=torch.float64)
        self._len = torch.zeros(num_envs, dtype=torch.int64)
        self._sq_err = torch.zeros(num_envs, dtype=torch.float64)
        self._norm = torch.zeros(num_envs, dtype=torch.float64)
        self._success = torch.zeros(num_envs, dtype=torch.bool)

    def reset(self) -> None:
        """Forgets the episodes in flight (used when environments restart on resume)."""
        for t in (self._ret, self._len, self._sq_err, self._norm):
            t.zero_()
        self._success.zero_()

    def update(self, data: TensorDictBase) -> list[dict[str, float]]:
        """Consumes one ``[num_envs, T]`` (or ``[T]`` for one env) batch; returns
        finished episodes."""
        if data.ndim == 1:
            data = data.unsqueeze(0)
        if data.shape[0] != self.num_envs:
            raise ValueError(
                f"expected data with {self.num_envs} environments in dim 0, got shape "
                f"{tuple(data.shape)}."
            )
        # the running sums live on the CPU, whatever the collector's device
        reward = (
            data["next", "reward"].reshape(self.num_envs, -1).to("cpu", torch.float64)
        )
        done = data["next", "done"].reshape(self.num_envs, -1).cpu()
        err = None
        if self.error_key is not None:
            err = (
                data["next", self.error_key]
                .reshape(self.num_envs, -1)
                .to("cpu", torch.float64)
            )
        success = None
        if self.success_key is not None and ("next", self.success_key) in data.keys(
            True
        ):
            success = data["next", self.success_key].reshape(self.num_envs, -1).cpu()
        finished = []
        steps = reward.shape[1]
        # A python loop over time only (T is the batch length); everything else is
        # vectorised.
        for t in range(steps):
            self._ret += reward[:, t]
            self._len += 1
            if err is not None:
                e = err[:, t]
                self._sq_err += e * e
                self._norm += torch.exp(-((self.error_scale * e) ** 2))
            if success is not None:
                self._success |= success[:, t]
            ended = done[:, t]
            if ended.any():
                for i in ended.nonzero().flatten().tolist():
                    finished.append(self._record(i))
                    self._ret[i] = 0.0
                    self._len[i] = 0
                    self._sq_err[i] = 0.0
                    self._norm[i] = 0.0
                    self._success[i] = False
        return finished

    def _record(self, i: int) -> dict[str, float]:
        n = int(self._len[i])
        self.episodes += 1
        rec = {"episode": self.episodes, "return": float(self._ret[i]), "length": n}
        if self.error_key is not None:
            rec["rmse"] = math.sqrt(float(self._sq_err[i]) / n)
            rec["norm_return"] = float(self._norm[i]) / n
        if self.success_key is not None:
            rec["success"] = float(self._success[i])
        return rec

    def state_dict(self) -> dict:
        return {
            "episodes": self.episodes,
            "ret": self._ret.clone(),
            "len": self._len.clone(),
            "sq_err": self._sq_err.clone(),
            "norm": self._norm.clone(),
            "success": self._success.clone(),
        }

    def load_state_dict(self, state: dict) -> None:
        self.episodes = int(state["episodes"])
        self._ret.copy_(state["ret"])
        self._len.copy_(state["len"])
        self._sq_err.copy_(state["sq_err"])
        self._norm.copy_(state["norm"])
        self._success.copy_(state["success"])
