"""Training and evaluation: configuration presets, the trainer loop, checkpoints,
evaluation, plots."""

from torchrl_bier.training.config import (  # noqa: F401
    PRESETS,
    BufferConfig,
    ConfigError,
    ExplorationConfig,
    TrainConfig,
    apply_overrides,
    get_preset,
)
from torchrl_bier.training.trainer import Trainer  # noqa: F401
