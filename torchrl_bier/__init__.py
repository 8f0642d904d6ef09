"""torchrl-bier: Bio-Inspired Experience Replay (BIER) for TorchRL.

Public names (re-exports only):

- replay buffers: :func:`BIERReplayBuffer`, :func:`CERReplayBuffer`,
  :func:`make_replay_buffer` (storages, samplers and writers live in
  :mod:`torchrl_bier.storages`, :mod:`torchrl_bier.samplers`,
  :mod:`torchrl_bier.writers`);
- the UUV task: :mod:`torchrl_bier.envs` (``make_uuv_env``, ``RexROV2Env``, ...);
  importing the package registers ``gymnasium.make("torchrl_bier/RexROV2-v0")``;
- agents: :func:`make_sac_agent`, :class:`SACAgentConfig`,
  :class:`AdaptiveParameterNoise`;
- training: :mod:`torchrl_bier.training` and the ``torchrl-bier`` console script.
"""

__version__ = "0.1.0"

from torchrl_bier import (
    envs,  # noqa: F401  (registers gymnasium's "torchrl_bier/RexROV2-v0")
)
from torchrl_bier.agents.parameter_noise import AdaptiveParameterNoise  # noqa: F401
from torchrl_bier.agents.sac import SACAgentConfig, make_sac_agent  # noqa: F401
from torchrl_bier.replay_buffers import (
    BIERReplayBuffer,
    CERReplayBuffer,
    make_replay_buffer,
)  # noqa: F401

__all__ = [
    "AdaptiveParameterNoise",
    "BIERReplayBuffer",
    "CERReplayBuffer",
    "SACAgentConfig",
    "make_replay_buffer",
    "make_sac_agent",
]
