"""A tiny TorchRL environment for the multi-process collector tests (importable by spawned workers).

:class:`TaggedEnv` tags every row: its observation is ``[worker, episode, t, frame]`` (the
worker's id, the episode number and step within it, the worker's frame counter), so a
test can tell which worker produced each stored row and rebuild the trajectories without
trusting the collector's ids. Rewards are pseudo-random (seeded by the worker); episodes
end after ``episode_length`` steps. ``crash_after=n`` ends the worker process abruptly
(``os._exit``) at its ``n``-th step, or raises when ``crash_mode="raise"``.
"""

from __future__ import annotations

import os

import torch
from tensordict import TensorDict
from torchrl.data import Bounded, Composite, Unbounded
from torchrl.envs import EnvBase


class TaggedEnv(EnvBase):
    def __init__(
        self,
        *,
        worker: int = 0,
        episode_length: int = 7,
        crash_after: int | None = None,
        crash_mode: str = "exit",
    ) -> None:
        super().__init__(batch_size=torch.Size([]))
        self.worker = worker
        self.episode_length = episode_length
        self.crash_after = crash_after
        self.crash_mode = crash_mode
        self.observation_spec = Composite(
            observation=Unbounded(shape=(4,), dtype=torch.float32)
        )
        self.action_spec = Bounded(low=-1.0, high=1.0, shape=(1,))
        self.reward_spec = Unbounded(shape=(1,))
        self._gen = torch.Generator().manual_seed(1000 + worker)
        self._episode = -1
        self._t = 0
        self._frame = 0

    def _obs(self) -> torch.Tensor:
        return torch.tensor(
            [self.worker, self._episode, self._t, self._frame], dtype=torch.float32
        )

    def _reset(self, tensordict=None, **kwargs):
        self._episode += 1
        self._t = 0
        return TensorDict(
            {
                "observation": self._obs(),
                "done": torch.zeros(1, dtype=torch.bool),
                "terminated": torch.zeros(1, dtype=torch.bool),
            },
            [],
        )

    def _step(self, tensordict):
        if self.crash_after is not None and self._frame >= self.crash_after:
            if self.crash_mode == "raise":
                raise RuntimeError(
                    f"TaggedEnv of worker {self.worker} fails on purpose"
                )
            os._exit(3)
        self._t += 1
        self._frame += 1
        done = self._t >= self.episode_length
        reward = torch.randn(1, generator=self._gen)
        return TensorDict(
            {
                "observation": self._obs(),
                "reward": reward,
                "done": torch.tensor([done]),
                "terminated": torch.tensor([done]),
            },
            [],
        )

    def _set_seed(self, seed):
        return seed
