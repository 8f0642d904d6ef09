"""A light policy for data collection that acts exactly as the SAC actor, without its overhead.

:class:`TanhNormalCollectionPolicy` runs the actor's network and draws the same action
with :mod:`torchrl_bier.agents.tanh_normal` (no distribution object), writes only
``"action"`` and shares the actor's parameters
(:guide:`docs/design-notes.md#agents-collection-policy`).

Examples:
    >>> import torch
    >>> from tensordict import TensorDict
    >>> from torchrl.data import Bounded
    >>> from torchrl.envs.utils import ExplorationType, set_exploration_type
    >>> from torchrl_bier.agents.sac import SACAgentConfig, make_actor
    >>> actor = make_actor(observation_dim=3, action_spec=Bounded(-1.0, 1.0, shape=(2,)),
    ...                    config=SACAgentConfig(num_cells=(8, 8)))
    >>> policy = TanhNormalCollectionPolicy(actor)
    >>> td = TensorDict({"observation": torch.zeros(4, 3)}, [4])
    >>> with set_exploration_type(ExplorationType.DETERMINISTIC):
    ...     torch.equal(policy(td.clone())["action"], actor(td.clone())["action"])
    True
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs.utils import ExplorationType, exploration_type
from torchrl.modules import ProbabilisticActor

from torchrl_bier.agents.tanh_normal import (
    squash,
    squash_constants,
    tanh_normal_rsample_and_log_prob,
)

_DETERMINISTIC = (
    ExplorationType.DETERMINISTIC,
    ExplorationType.MODE,
    ExplorationType.MEAN,
)


class TanhNormalCollectionPolicy(TensorDictModuleBase):
    """Acts as ``actor`` (a :func:`~torchrl_bier.agents.sac.make_actor` policy) with less overhead.

    Under ``ExplorationType.RANDOM`` it samples; under ``DETERMINISTIC``, ``MODE`` or
    ``MEAN`` it returns the squashed mean.

    Args:
        actor: a ``ProbabilisticActor`` whose module writes ``"loc"`` and ``"scale"``
            and whose distribution is a ``TanhNormal`` bounded by its ``spec``.

    Raises:
        ValueError: ``actor`` is not a ``ProbabilisticActor``.
    """

    def __init__(self, actor: ProbabilisticActor) -> None:
        super().__init__()
        if not isinstance(actor, ProbabilisticActor):
            raise ValueError(
                f"actor must be a ProbabilisticActor, got {type(actor).__name__}."
            )
        # TensorDictModule: observation -> (loc, scale)
        self.net = actor.module[0]
        self.in_keys = list(self.net.in_keys)
        self.out_keys = ["action"]
        spec = actor.spec["action"] if "action" in actor.spec.keys() else actor.spec
        low, high = spec.space.low, spec.space.high
        center, half_range, log_half = squash_constants(low, high)
        self.register_buffer("_center", center)
        self.register_buffer("_half_range", half_range)
        self.register_buffer("_log_half", log_half)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        obs = tensordict.get(self.in_keys[0])
        with torch.no_grad():
            loc, scale = self.net.module(obs)
            constants = (self._center, self._half_range, self._log_half)
            if exploration_type() in _DETERMINISTIC:
                action = squash(loc, constants=constants)
            else:
                action, _ = tanh_normal_rsample_and_log_prob(
                    loc, scale, constants=constants
                )
        tensordict.set("action", action)
        return tensordict
