"""Storages: BIER's two memories and their admission rules (what is kept)."""

from torchrl_bier.storages.bier import OPTIMISTIC, SEQUENTIAL, BIERMemory, BIERStorage
from torchrl_bier.storages.defaults import (
    BIER_DEFAULTS,
    BIER_SETTINGS,
    BIERDefaults,
    BIERSettings,
)

__all__ = [
    "BIERStorage",
    "BIERMemory",
    "SEQUENTIAL",
    "OPTIMISTIC",
    "BIER_DEFAULTS",
    "BIERDefaults",
    "BIER_SETTINGS",
    "BIERSettings",
]
