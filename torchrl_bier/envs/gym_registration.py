"""Gymnasium registration of ``"torchrl_bier/RexROV2-v0"``, run when this module is imported.

Gymnasium 1.x loads no plugins, so from a fresh interpreter use the ``"module:id"`` form
(:guide:`docs/design-notes.md#envs-gym`)::

    import gymnasium
    env = gymnasium.make("torchrl_bier:torchrl_bier/RexROV2-v0", scenario="s4")
"""

from __future__ import annotations

import gymnasium

__all__ = ["GYM_ENV_ID", "register_envs"]

#: The Gymnasium id of the single-vehicle RexROV2 task.
GYM_ENV_ID = "torchrl_bier/RexROV2-v0"


def register_envs() -> None:
    """Register :class:`~torchrl_bier.envs.gym_env.RexROV2GymEnv` under
    :data:`GYM_ENV_ID` (idempotent; no ``TimeLimit``: the env truncates itself).

    Examples:
        >>> import gymnasium
        >>> register_envs(); register_envs()
        >>> GYM_ENV_ID in gymnasium.registry
        True
    """
    if GYM_ENV_ID in gymnasium.registry:
        return
    gymnasium.register(
        id=GYM_ENV_ID,
        entry_point="torchrl_bier.envs.gym_env:RexROV2GymEnv",
        kwargs={"scenario": "train"},
    )


register_envs()
