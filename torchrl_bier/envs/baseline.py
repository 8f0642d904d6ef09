"""The fixed-pole PID baseline: one set of 18 poles tuned offline on the training distribution.

The poles ship as data with the metadata of the run that produced them
(``experiments/tune_fixed_pid.py``), one record per tuning objective
(:data:`FIXED_PID_FILES`): ``"full_horizon"`` (default, the Table-1 metric) and
``"training_return"`` (:guide:`docs/design-notes.md#envs-baseline`); and, once tuned, the smooth
fixed PIDs (:data:`OPTIONAL_FIXED_PID_FILES`: the normalised return under a steady-state
smoothness bound; :guide:`docs/design-notes.md#pid-steady-state-chatter`): ``"smooth"``, the
bound on the mean over the training episodes, and ``"smooth_robust"``, the bound on the mean
over the worst 20 % of them, the smooth PID of the tables (:data:`SMOOTH_PID_OBJECTIVE`).
"""

from __future__ import annotations

import json
from importlib import resources

import torch

from torchrl_bier.envs.pid import NUM_POLES, PIDConfig

__all__ = [
    "FIXED_PID_FILES",
    "FIXED_PID_POLES_FILE",
    "OPTIONAL_FIXED_PID_FILES",
    "RESIDUAL_BASES",
    "SMOOTH_PID_OBJECTIVE",
    "TRAIN_CURRENT_PID_FILE",
    "fixed_pid_metadata",
    "has_fixed_pid",
    "fixed_pid_poles",
    "residual_base_poles",
]

#: File name of each tuning objective's record inside the ``torchrl_bier.data`` package
#: directory.
FIXED_PID_FILES = {
    "full_horizon": "fixed_pid_poles.json",
    "training_return": "fixed_pid_poles_training_return.json",
}
#: File name of the default (full-horizon) record.
FIXED_PID_POLES_FILE = FIXED_PID_FILES["full_horizon"]
#: Records that exist once their tuning has run (``experiments/tune_fixed_pid.py
#: --smooth``), read like the shipped ones.
OPTIONAL_FIXED_PID_FILES = {
    "smooth": "fixed_pid_poles_smooth.json",
    "smooth_robust": "fixed_pid_poles_smooth_robust.json",
}
_TUNING_COMMAND = {
    "smooth": "--smooth",
    "smooth_robust": "--smooth --smooth-worst 0.2 --scenario train-current --out "
    "torchrl_bier/data/fixed_pid_poles_smooth_robust.json",
}
#: The record of the smooth fixed PID that the tables, the demo and ``--smooth-pid`` show:
#: the bound held on the worst 20 % of the tuning episodes, so that it holds on every
#: Table-1 scenario (the mean-bound ``"smooth"`` record breaks it on S6, where most episodes
#: enter the loop's limit cycle after the current's jump).
SMOOTH_PID_OBJECTIVE = "smooth_robust"
#: File name of the fixed PID tuned (full-horizon objective) on the ``train-current``
#: scenario (``python -m experiments.current_pid``), the stronger PID under strong currents;
#: its record is ``"train_current"``.
TRAIN_CURRENT_PID_FILE = "fixed_pid_poles_train_current.json"
#: File name of the oracle inside the midpoint box: the fixed PID tuned on ``train-current``
#: with its poles held to ``midpoint * exp(+-ln 1.5)`` (``python -m experiments.box_oracle``,
#: cell ``train-current-ln1.5-midpoint``); its record is ``"box_current"``.
BOX_CURRENT_PID_FILE = "fixed_pid_poles_box_current.json"
_OTHER_FIXED_PID_FILES = {
    "train_current": TRAIN_CURRENT_PID_FILE,
    "box_current": BOX_CURRENT_PID_FILE,
}
#: ``residual_base`` values: the poles of ``a = 0`` in the residual action modes
#: (:func:`residual_base_poles`; :guide:`docs/design-notes.md#envs-residual-base`).
RESIDUAL_BASES = (
    "tuned",
    "train-current",
    "midpoint",
    "box-current",
    "smooth",
    "smooth-robust",
)


def _record_path(objective: str):
    files = {**FIXED_PID_FILES, **OPTIONAL_FIXED_PID_FILES, **_OTHER_FIXED_PID_FILES}
    if objective not in files:
        raise ValueError(f"objective must be one of {sorted(files)}, got {objective!r}")
    return files[objective], resources.files("torchrl_bier") / "data" / files[objective]


def has_fixed_pid(objective: str) -> bool:
    """Whether the record of ``objective`` is installed (the optional ones once tuned).

    Examples:
        >>> has_fixed_pid("full_horizon")
        True
    """
    return _record_path(objective)[1].is_file()


def fixed_pid_metadata(objective: str = "full_horizon") -> dict:
    """The whole JSON record of ``objective``: ``poles`` (18, DoF-major) and how they were obtained.

    Args:
        objective: ``"full_horizon"`` (default) or ``"training_return"``
            (:data:`FIXED_PID_FILES`), or ``"smooth"`` / ``"smooth_robust"`` once tuned
            (:data:`OPTIONAL_FIXED_PID_FILES`).

    Raises:
        ValueError: an unknown ``objective``.
        FileNotFoundError: its record is not installed (the message names the command
            that produces it).

    Examples:
        >>> meta = fixed_pid_metadata()
        >>> comparison = meta["constant_pole_comparison"]
        >>> len(meta["poles"]), meta["objective"], comparison["beats_every_constant"]
        (18, 'full_horizon', True)
        >>> fixed_pid_metadata("training_return")["objective"]
        'training_return'
    """
    name, path = _record_path(objective)
    try:
        text = path.read_text()
    except FileNotFoundError as err:
        flag = _TUNING_COMMAND.get(objective, f"--objective {objective}")
        raise FileNotFoundError(
            f"{name} is missing from torchrl_bier/data: run `python -m "
            f"experiments.tune_fixed_pid {flag}` to produce it"
        ) from err
    return json.loads(text)


def fixed_pid_poles(
    dtype: torch.dtype = torch.float32, *, objective: str = "full_horizon"
) -> torch.Tensor:
    """The 18 tuned pole time constants (s), DoF-major ``[u, v, w, phi, theta, psi] x 3``.

    Args:
        dtype: dtype of the returned tensor.
        objective: which record, ``"full_horizon"`` (default, tuned on the Table-1
            metric) or ``"training_return"`` (tuned on the training return).

    Examples:
        >>> poles = fixed_pid_poles()
        >>> poles.shape, bool(((poles >= 0.025) & (poles <= 3.338)).all())
        (torch.Size([18]), True)
        >>> fixed_pid_poles(objective="training_return").shape
        torch.Size([18])
    """
    name = _record_path(objective)[0]
    poles = torch.tensor(fixed_pid_metadata(objective)["poles"], dtype=torch.float64)
    if poles.shape != (NUM_POLES,):
        raise ValueError(f"{name} must hold 18 poles, got shape {tuple(poles.shape)}")
    if not bool(((poles >= PIDConfig.tau_min) & (poles <= PIDConfig.tau_max)).all()):
        raise ValueError(
            f"{name} poles must lie in [{PIDConfig.tau_min}, {PIDConfig.tau_max}]"
        )
    return poles.to(dtype)


def residual_base_poles(
    base: str = "tuned", dtype: torch.dtype = torch.float64
) -> torch.Tensor:
    """The 18 poles of ``a = 0`` in the residual action modes, by name.

    Args:
        base: one of :data:`RESIDUAL_BASES`: ``"tuned"`` (the training-tuned fixed PID,
            :func:`fixed_pid_poles`; the default), ``"train-current"`` (the fixed PID
            tuned on ``train-current``, :data:`TRAIN_CURRENT_PID_FILE`) or
            ``"midpoint"`` (their geometric mean, pole by pole: the centre of a box
            that holds both) or ``"box-current"`` (the PID tuned on ``train-current``
            inside the midpoint box, :data:`BOX_CURRENT_PID_FILE`: it beats both PIDs on
            S3-S6 and loses 0.001-0.002 to the training-tuned one on baseline-S2) or
            ``"smooth"`` (the mean-bound smooth fixed PID,
            ``fixed_pid_poles(objective="smooth")``) or ``"smooth-robust"`` (the smooth
            PID of the tables, :data:`SMOOTH_PID_OBJECTIVE`): the bases of a learner held
            to the steady-state smoothness bound.
        dtype: dtype of the returned tensor.

    Examples:
        >>> tuned, current = residual_base_poles(), residual_base_poles("train-current")
        >>> mid = residual_base_poles("midpoint")
        >>> bool(torch.allclose(mid.log(), (tuned.log() + current.log()) / 2))
        True
        >>> box = residual_base_poles("box-current")
        >>> bool(((box.log() - mid.log()).abs() <= 0.405466).all())  # ln 1.5
        True
    """
    if base not in RESIDUAL_BASES:
        raise ValueError(f"residual_base must be one of {RESIDUAL_BASES}, got {base!r}")
    if base == "tuned":
        return fixed_pid_poles(dtype)
    if base in ("box-current", "smooth", "smooth-robust"):
        return fixed_pid_poles(dtype, objective=base.replace("-", "_"))
    current = fixed_pid_poles(torch.float64, objective="train_current")
    if base == "train-current":
        return current.to(dtype)
    return torch.sqrt(fixed_pid_poles(torch.float64) * current).to(dtype)
