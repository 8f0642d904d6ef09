"""Writers: how rows reach a storage (BIER's two memories, flat rows for the baselines)."""

from torchrl_bier.writers.bier import BIERWriter
from torchrl_bier.writers.flat import FlatteningWriter

__all__ = ["BIERWriter", "FlatteningWriter"]
