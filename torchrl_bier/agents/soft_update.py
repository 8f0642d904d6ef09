"""``FastSoftUpdate``: TorchRL's ``SoftUpdate`` with the Polyak step done by one
``torch._foreach_lerp_`` (same arithmetic; :guide:`docs/design-notes.md#agents-soft-update`).
"""

from __future__ import annotations

import torch
from torchrl.objectives import SoftUpdate


class FastSoftUpdate(SoftUpdate):
    """Polyak averaging ``target <- (1 - tau) target + tau source`` of a loss's targets.

    Same arguments as :class:`torchrl.objectives.SoftUpdate` (``eps`` or ``tau``).

    Examples:
        >>> import torch
        >>> from torchrl.data import Bounded
        >>> from torchrl_bier.agents.sac import (
        ...     SACAgentConfig, make_actor, make_qvalue, make_value, make_sac_loss)
        >>> cfg = SACAgentConfig(num_cells=(4,))
        >>> spec = Bounded(low=-1.0, high=1.0, shape=(2,))
        >>> loss = make_sac_loss(actor=make_actor(observation_dim=3, action_spec=spec, config=cfg),
        ...     qvalue_networks=[make_qvalue(observation_dim=3, action_dim=2,
        ...     config=cfg) for _ in range(2)],
        ...     value_network=make_value(observation_dim=3, config=cfg), config=cfg)
        >>> updater = FastSoftUpdate(loss, tau=0.5)
        >>> with torch.no_grad():
        ...     _ = loss.value_network_params["module", "0", "bias"].add_(2.0)
        >>> updater.step()
        >>> float((loss.target_value_network_params["module", "0",
        ...     "bias"] - loss.value_network_params["module", "0", "bias"]).abs().max())
        1.0
    """

    def step(self) -> None:
        if not self.initialized:
            raise RuntimeError(
                f"{type(self).__name__} must be initialized (`init_()`) before calling step()"
            )
        for name in self._target_names:
            getattr(self.loss_module, name)
        keys = self.__dict__.get("_fast_keys")
        if keys is None:
            keys = self.__dict__["_fast_keys"] = sorted(
                self._sources.keys(True, True), key=str
            )
        sources, targets = self._sources, self._targets
        src, tgt = [], []
        for key in keys:
            full = key if isinstance(key, tuple) else (key,)
            target = targets.get(("target_" + full[0], *full[1:]))
            if target.requires_grad:
                raise RuntimeError("the target parameter is part of a graph.")
            src.append(sources.get(key).data)
            tgt.append(target.data)
        torch._foreach_lerp_(tgt, src, 1 - self.eps)
