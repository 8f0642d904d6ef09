"""The fixed-pole PID baseline: one set of 18 poles tuned offline on the training distribution.

The poles ship as data (``torchrl_bier/data/fixed_pid_poles.json``) together with the metadata of
the run that produced them (optimiser, budget, seed, score, date, command); the run is
``experiments/tune_fixed_pid.py``. Feed them to :func:`~torchrl_bier.envs.evaluate_controller` or
as a constant action of :func:`~torchrl_bier.envs.make_uuv_env`.
"""
from __future__ import annotations

import json
from importlib import resources

import torch

from torchrl_bier.envs.pid import NUM_POLES, PIDConfig

__all__ = ["FIXED_PID_POLES_FILE", "fixed_pid_metadata", "fixed_pid_poles"]

#: File name of the tuned poles inside the ``torchrl_bier.data`` package directory.
FIXED_PID_POLES_FILE = "fixed_pid_poles.json"


def fixed_pid_metadata() -> dict:
    """The whole JSON record: ``poles`` (18, DoF-major) and how they were obtained.

    Examples:
        >>> meta = fixed_pid_metadata()
        >>> len(meta["poles"]), "optimiser" in meta
        (18, True)
    """
    path = resources.files("torchrl_bier") / "data" / FIXED_PID_POLES_FILE
    try:
        text = path.read_text()
    except FileNotFoundError as err:  # pragma: no cover - only when the package data is missing
        raise FileNotFoundError(
            f"{FIXED_PID_POLES_FILE} is missing from torchrl_bier/data; run "
            "experiments/tune_fixed_pid.py to produce it"
        ) from err
    return json.loads(text)


def fixed_pid_poles(dtype: torch.dtype = torch.float32) -> torch.Tensor:
    """The 18 tuned pole time constants (s), DoF-major ``[u, v, w, phi, theta, psi] x 3``.

    Args:
        dtype: dtype of the returned tensor.

    Examples:
        >>> poles = fixed_pid_poles()
        >>> poles.shape, bool(((poles >= 0.025) & (poles <= 3.338)).all())
        (torch.Size([18]), True)
    """
    poles = torch.tensor(fixed_pid_metadata()["poles"], dtype=torch.float64)
    if poles.shape != (NUM_POLES,):
        raise ValueError(f"{FIXED_PID_POLES_FILE} must hold 18 poles, got shape {tuple(poles.shape)}")
    if not bool(((poles >= PIDConfig.tau_min) & (poles <= PIDConfig.tau_max)).all()):
        raise ValueError(
            f"{FIXED_PID_POLES_FILE} poles must lie in [{PIDConfig.tau_min}, {PIDConfig.tau_max}]"
        )
    return poles.to(dtype)
