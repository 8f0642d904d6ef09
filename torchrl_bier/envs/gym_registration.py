"""Gymnasium registration of ``"torchrl_bier/RexROV2-v0"``.

Gymnasium 1.x no longer loads ``gymnasium.envs`` entry points, so the registration runs
when this module is imported (``import torchrl_bier.envs`` imports it). Without that
import, Gymnasium's ``"module:id"`` form imports it for you::

    gymnasium.make("torchrl_bier.envs:torchrl_bier/RexROV2-v0", scenario="s4")

:func:`register_envs` is idempotent and stays the entry point declared in
``pyproject.toml`` for older Gymnasium versions.
"""

from __future__ import annotations

import gymnasium

__all__ = ["GYM_ENV_ID", "register_envs"]

#: The Gymnasium id of the single-vehicle RexROV2 task.
GYM_ENV_ID = "torchrl_bier/RexROV2-v0"


def register_envs() -> None:
    """Register :class:`~torchrl_bier.envs.gym_env.RexROV2GymEnv` under
    :data:`GYM_ENV_ID` (idempotent).

    The environment truncates itself after 500 steps, so no Gymnasium ``TimeLimit`` is
    added; ``gymnasium.make(GYM_ENV_ID, scenario="s4")`` selects a scenario.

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
