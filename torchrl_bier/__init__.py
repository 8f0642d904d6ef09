"""torchrl-bier: Bio-Inspired Experience Replay for TorchRL."""
__version__ = "0.1.0"
