"""SAC agents as the paper configures them (networks, losses, parameter-space noise)."""

from torchrl_bier.agents.fast_sac_loss import FastSACLoss
from torchrl_bier.agents.networks import PaperMLP
from torchrl_bier.agents.parameter_noise import (
    AdaptiveParameterNoise,
    ParameterNoiseConfig,
)
from torchrl_bier.agents.sac import SACAgent, SACAgentConfig, make_sac_agent
from torchrl_bier.agents.soft_update import FastSoftUpdate

__all__ = [
    "AdaptiveParameterNoise",
    "FastSACLoss",
    "FastSoftUpdate",
    "PaperMLP",
    "ParameterNoiseConfig",
    "SACAgent",
    "SACAgentConfig",
    "make_sac_agent",
]
