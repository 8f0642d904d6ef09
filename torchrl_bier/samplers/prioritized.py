"""PER's sampler with a state that loads without running code
(``torch.load(weights_only=True)``; :guide:`docs/design-notes.md#samplers-prioritized`)."""

from __future__ import annotations

from typing import Any

import torch
from torchrl.data import PrioritizedSampler

__all__ = ["TensorStatePrioritizedSampler"]


class TensorStatePrioritizedSampler(PrioritizedSampler):
    """TorchRL's :class:`~torchrl.data.PrioritizedSampler`, its ``state_dict`` tensors and numbers.

    Its state holds the sum and min trees' leaves as two tensors, rebuilt into trees on
    load; ``load_state_dict`` also accepts a stock state dict.

    Examples:
        >>> import torch
        >>> s = TensorStatePrioritizedSampler(4, alpha=0.6, beta=0.4)
        >>> s.update_priority(torch.tensor([0, 1]), torch.tensor([1.0, 3.0]))
        >>> sd = s.state_dict()
        >>> sorted(k for k, v in sd.items() if isinstance(v, torch.Tensor))
        ['max_priority', 'max_priority_index', 'min_tree_leaves', 'sum_tree_leaves']
        >>> t = TensorStatePrioritizedSampler(4, alpha=0.6, beta=0.4)
        >>> t.load_state_dict(sd)
        >>> torch.equal(t.state_dict()["sum_tree_leaves"], sd["sum_tree_leaves"])
        True
    """

    def _leaves(self, tree) -> torch.Tensor:
        return torch.as_tensor(
            tree[torch.arange(self.max_size, device=self.device)]
        ).clone()

    def state_dict(self) -> dict[str, Any]:
        max_p, max_i = self._max_priority
        return {
            "_schema_version": self._STATE_SCHEMA_VERSION,
            "_alpha": float(self.alpha),
            "_beta": float(self.beta),
            "_eps": float(self._eps),
            "max_capacity": int(self.max_size),
            "max_priority": None
            if max_p is None
            else torch.as_tensor(max_p).detach().clone(),
            "max_priority_index": None
            if max_i is None
            else torch.as_tensor(max_i).detach().clone(),
            "sum_tree_leaves": self._leaves(self._sum_tree),
            "min_tree_leaves": self._leaves(self._min_tree),
        }

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        if "_sum_tree" in state_dict:  # TorchRL's own layout
            super().load_state_dict(state_dict)
            return
        capacity = int(state_dict["max_capacity"])
        if capacity != self.max_size:
            raise ValueError(
                f"the PER state holds {capacity} priorities, this sampler's max_capacity is "
                f"{self.max_size}: build the buffer with capacity={capacity}."
            )
        sum_leaves, min_leaves = (
            state_dict["sum_tree_leaves"],
            state_dict["min_tree_leaves"],
        )
        for name, leaves in (
            ("sum_tree_leaves", sum_leaves),
            ("min_tree_leaves", min_leaves),
        ):
            if not isinstance(leaves, torch.Tensor) or leaves.shape != (capacity,):
                raise ValueError(
                    f"{name} must be a tensor of shape ({capacity},), got {leaves!r:.80}"
                )
        self._alpha = state_dict["_alpha"]
        self.beta = state_dict["_beta"]
        self._eps = state_dict["_eps"]
        self._init()  # fresh trees (identity leaves), then the stored leaves where they differ
        device = self.device
        for tree, leaves in (
            (self._sum_tree, sum_leaves),
            (self._min_tree, min_leaves),
        ):
            leaves = leaves.to(device)
            index = (leaves != tree.identity_element).nonzero().flatten()
            if index.numel():
                tree[index] = leaves[index]
        max_p, max_i = state_dict["max_priority"], state_dict["max_priority_index"]
        self._max_priority = (
            None if max_p is None else max_p.clone(),
            None if max_i is None else max_i.clone(),
        )
        if (
            state_dict.get("_schema_version", 0) < 1
            and self._max_priority_within_buffer
            and self._max_priority[0] is not None
        ):
            self._recompute_max_priority_from_tree()
