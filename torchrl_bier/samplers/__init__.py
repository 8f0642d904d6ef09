"""Samplers: how batches are drawn (BIER n-from-each with recency rules, CER)."""

from torchrl_bier.samplers.bier import RECENCY_RULES, BIERSampler
from torchrl_bier.samplers.combined import CombinedSampler

__all__ = ["BIERSampler", "CombinedSampler", "RECENCY_RULES"]
