"""The controllers an evaluation or an episode plot compares, by label.

:func:`named_controllers` assembles them from what a user names: training runs (their
checkpoints), shipped policies, the tuned fixed PID(s) and the UUV Simulator's PID. The
labels are the rows of the evaluation table and the curves of the episode plot, so two
controllers of one label are refused rather than one silently replacing the other.

Examples:
    >>> controllers = named_controllers(fixed_pid_objectives=("full_horizon",), simulator_pid=True)
    >>> list(controllers)
    ['PID', 'simulator PID']
    >>> try:
    ...     named_controllers(policies=("uuv-bier", "uuv-bier"))
    ... except ConfigError as err:
    ...     print(err)
    evaluate: two controllers are labelled 'shipped uuv-bier'; ...
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from torchrl_bier.training.config import ConfigError

#: The label of the tuned fixed PID of each tuning objective.
FIXED_PID_LABELS = {
    "full_horizon": "PID",
    "training_return": "PID (tuned on the training return)",
}
#: The table label of the smooth fixed PID (``--smooth-pid``).
SMOOTH_PID_LABEL = "smooth PID"
#: The table label of the fixed PID tuned on ``train-current`` (``--train-current-pid``): the
#: stronger fixed PID under strong currents (S3-S6), the training-tuned one on baseline-S2.
TRAIN_CURRENT_PID_LABEL = "PID (tuned on train-current)"


def named_controllers(
    *,
    checkpoints: Iterable[str] = (),
    which: str = "last",
    label: str | None = None,
    policies: Iterable[str] = (),
    fixed_pid_objectives: Iterable[str] = (),
    smooth_pid: bool = False,
    simulator_pid: bool = False,
    command: str = "evaluate",
    train_current_pid: bool = False,
) -> dict[str, Any]:
    """``{label: controller}`` in the order of their kinds: ``checkpoints``, ``policies``,
    the fixed PIDs, the simulator's PID.

    Args:
        checkpoints: UUV training run folders or their checkpoint files; each is labelled
            ``label`` or ``SAC+<BUFFER KIND>``.
        which: ``"last"`` (the end of training) or ``"best"`` (``best_policy.pt``).
        label: the checkpoints' label (``None``: by buffer kind).
        policies: shipped policy names, labelled ``shipped <name>``.
        fixed_pid_objectives: the tuning objectives of the fixed PIDs to add (keys of
            :data:`FIXED_PID_LABELS`).
        smooth_pid: add the smooth fixed PID (its record
            ``torchrl_bier/data/fixed_pid_poles_smooth_robust.json``,
            :data:`~torchrl_bier.envs.baseline.SMOOTH_PID_OBJECTIVE`, must exist).
        train_current_pid: add the fixed PID tuned on ``train-current``
            (:data:`TRAIN_CURRENT_PID_LABEL`; with the tuned PID, the better of the two on
            each scenario is the envelope an adaptive controller is held to).
        simulator_pid: add the UUV Simulator's PID.
        command: what the messages name (``evaluate``, ``plot episode``).

    Raises:
        ConfigError: no controller at all, a checkpoint or policy that cannot be loaded,
            a checkpoint of a non-UUV run, or two controllers of one label.
    """
    learned = _learned_controllers(
        checkpoints, which=which, label=label, policies=policies, command=command
    )
    pids = _pids(
        fixed_pid_objectives, smooth_pid, simulator_pid, command, train_current_pid
    )
    controllers = _by_label([*learned, *pids], command)
    if not controllers:
        raise ConfigError(
            f"{command}: give at least one --checkpoint, --policy, --fixed-pid, "
            "--train-current-pid, --smooth-pid or --simulator-pid."
        )
    return controllers


def _by_label(pairs: list[tuple[str, Any]], command: str) -> dict[str, Any]:
    """``{label: controller}`` of ``(label, controller)`` pairs; a repeated label is refused."""
    controllers: dict[str, Any] = {}
    for name, controller in pairs:
        if name in controllers:
            raise ConfigError(
                f"{command}: two controllers are labelled {name!r}; each label names one "
                "row (evaluate such runs one call each, or give them different --label)."
            )
        controllers[name] = controller
    return controllers


def _pids(
    fixed_pid_objectives: Iterable[str],
    smooth_pid: bool,
    simulator_pid: bool,
    command,
    train_current_pid: bool = False,
) -> list[tuple[str, Any]]:
    """``(label, controller)`` of the tuned fixed PIDs, the one tuned on ``train-current``,
    the smooth one, then of the simulator's PID."""
    from torchrl_bier.envs.baseline import SMOOTH_PID_OBJECTIVE, fixed_pid_poles
    from torchrl_bier.envs.simulator_pid import (
        SIMULATOR_PID_LABEL,
        simulator_pid_controller,
    )

    out = [
        (FIXED_PID_LABELS[objective], fixed_pid_poles(objective=objective))
        for objective in fixed_pid_objectives
    ]
    if train_current_pid:
        out.append(
            (TRAIN_CURRENT_PID_LABEL, fixed_pid_poles(objective="train_current"))
        )
    if smooth_pid:
        try:
            out.append(
                (SMOOTH_PID_LABEL, fixed_pid_poles(objective=SMOOTH_PID_OBJECTIVE))
            )
        except FileNotFoundError as err:
            raise ConfigError(f"{command}: --smooth-pid: {err}") from err
    if simulator_pid:
        out.append((SIMULATOR_PID_LABEL, simulator_pid_controller()))
    return out


def _learned_controllers(
    checkpoints: Iterable[str],
    *,
    which: str,
    label: str | None,
    policies: Iterable[str],
    command: str,
) -> list[tuple[str, Any]]:
    """``(label, controller)`` of the checkpoints' runs, then of the shipped policies."""
    from torchrl_bier.training.checkpoint import (
        CheckpointError,
        load_policy,
        policy_path,
    )
    from torchrl_bier.training.evaluation import policy_controller
    from torchrl_bier.training.policies import load_shipped_policy

    out = []
    for path in checkpoints:
        try:
            actor, cfg = load_policy(policy_path(path, which=which))
        except (FileNotFoundError, CheckpointError) as err:
            raise ConfigError(f"{command}: {err}") from err
        if not cfg.is_uuv:
            raise ConfigError(
                f"{command}: {path} is a {cfg.task} run; only UUV runs have controllers."
            )
        name = label or f"SAC+{cfg.buffer.kind.upper()}"
        out.append((name, policy_controller(actor, cfg)))
    for name in policies:
        try:
            actor, cfg, _ = load_shipped_policy(name)
        except FileNotFoundError as err:
            raise ConfigError(f"{command}: {err}") from err
        out.append((f"shipped {name}", policy_controller(actor, cfg)))
    return out
