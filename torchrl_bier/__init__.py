"""torchrl-bier: Bio-Inspired Experience Replay for TorchRL."""
__version__ = "0.1.0"
from torchrl_bier.replay_buffers import BIERReplayBuffer, CERReplayBuffer, make_replay_buffer  # noqa: F401
