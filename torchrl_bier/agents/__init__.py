"""SAC agents as the paper configures them (networks, losses, parameter-space noise)."""
from torchrl_bier.agents.fast_sac_loss import FastSACLoss
from torchrl_bier.agents.networks import PaperMLP, make_mlp
from torchrl_bier.agents.sac import SACAgent, SACAgentConfig, make_sac_agent

__all__ = ["FastSACLoss", "PaperMLP", "SACAgent", "SACAgentConfig", "make_mlp", "make_sac_agent"]
