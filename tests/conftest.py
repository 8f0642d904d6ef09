"""Test-suite wide settings: one thread per process (the machine has two cores)."""
import torch

torch.set_num_threads(1)
