"""A naive pure-Python reference of BIER's two admission rules (for the tests).

Rows are dicts ``{"id", "reward", "key"}`` fed one at a time in time order;
``key`` identifies the row's trajectory. Nothing here uses torch.
"""

from __future__ import annotations

import math
from collections import deque


class NaiveBIER:
    def __init__(
        self, *, cap1: int, cap2: int, stride: int, window: int, rtol: float = 1e-9
    ):
        self.b1 = deque(maxlen=cap1)
        self.b2 = deque(maxlen=cap2)
        self.rewards = deque(maxlen=window)
        self.stride = stride
        self.rtol = rtol
        self.count = {}

    def feed(self, row: dict) -> tuple[bool, bool]:
        """Returns (kept by B1, admitted by B2)."""
        if self.rewards:
            mean = math.fsum(self.rewards) / len(self.rewards)
            admitted = row["reward"] >= mean - self.rtol * abs(mean)
        else:
            admitted = True
        self.rewards.append(row["reward"])
        if admitted:
            self.b2.append(row["id"])
        c = self.count.get(row["key"], 0)
        kept = c % self.stride == 0
        self.count[row["key"]] = c + 1
        if kept:
            self.b1.append(row["id"])
        return kept, admitted
