"""Gymnasium registration of ``"torchrl_bier/RexROV2-v0"``.

Gymnasium 1.x (every version this package allows) has no plugin loading: its
``gymnasium/envs/registration.py`` reads no ``gymnasium.envs`` entry point (the plugin
system of Gym 0.2x went in Gymnasium 1.0), so no installed package can register an id
before it is imported, and ``gymnasium.make("torchrl_bier/RexROV2-v0")`` in a fresh
interpreter raises ``NamespaceNotFound``. The registration runs when this module is
imported (``import torchrl_bier`` and ``import torchrl_bier.envs`` import it); the form
that works from a fresh interpreter is Gymnasium's ``"module:id"``, which imports the
module first::

    import gymnasium
    env = gymnasium.make("torchrl_bier:torchrl_bier/RexROV2-v0", scenario="s4")

or, equivalently, ``import torchrl_bier`` and then ``gymnasium.make("torchrl_bier/RexROV2-v0")``
(``gymnasium.register_envs(torchrl_bier)`` keeps linters from calling that import
unused). :func:`register_envs` is idempotent.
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
