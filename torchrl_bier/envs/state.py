"""The state of a batch of RexROV2 vehicles: one named structure, from the env to the kernels.

:class:`VehicleState` holds every tensor the environment carries from one step to the
next; the step kernels take one and return the next in a :class:`StepResult`; the
``state_dict`` keys are :func:`checkpoint_key`'s (:guide:`docs/design-notes.md#envs-state`).

Examples:
    >>> s = VehicleState.zeros(2, num_thrusters=6, dtype=torch.float64)
    >>> s.eta.shape, s.step_count.dtype, s.jump_step.tolist()
    (torch.Size([2, 6]), torch.int64, [[-1], [-1]])
    >>> checkpoint_key("in_threshold_steps")
    'state_in_thr'
"""

from __future__ import annotations

from typing import NamedTuple

import torch

__all__ = ["VehicleState", "StepResult", "checkpoint_key"]


class VehicleState(NamedTuple):
    """Every per-vehicle tensor of the environment, all ``[N, k]`` (N vehicles).

    Attributes:
        eta: ``[N, 6]`` NED position (m) and Euler angles phi, theta, psi (rad, wrapped
            to (-pi, pi] after a step).
        nu: ``[N, 6]`` body velocity over ground u, v, w (m/s), p, q, r (rad/s).
        omega: ``[N, n_thrusters]`` rotor speeds (rad/s).
        current_ned: ``[N, 3]`` ocean current velocity in NED (m/s), held over a step.
        jump_current_ned: ``[N, 3]`` the current after the jump (scenario s6).
        current_params: ``[N, 3]`` the current's (v_c, h_c, j_c): speed (m/s),
            horizontal and vertical angles (rad), what the Gauss-Markov process varies.
        jump_params: ``[N, 3]`` the same for the jump current.
        jump_step: ``[N, 1]`` int64, the step index at which the current jumps (``-1``:
            never).
        setpoint: ``[N, 1]`` surge set point v_x (m/s).
        step_count: ``[N, 1]`` int64, steps taken in the episode.
        in_threshold_steps: ``[N, 1]`` int64, consecutive steps with every ``|e_i|``
            within the success threshold.
        bonus_paid: ``[N, 1]`` bool, whether the episode has paid its success bonus.
        applied_wrench: ``[N, 6]`` wrench the thrusters delivered over the last step (N,
            N m).
        errors: ``[N, 6]`` tracking errors ``[u - v_x, v, w, phi, theta, psi]``.
        e_l2: ``[N, 1]`` Euclidean norm of ``errors``.
        success: ``[N, 1]`` bool, the success condition at the last step.
    """

    eta: torch.Tensor
    nu: torch.Tensor
    omega: torch.Tensor
    current_ned: torch.Tensor
    jump_current_ned: torch.Tensor
    current_params: torch.Tensor
    jump_params: torch.Tensor
    jump_step: torch.Tensor
    setpoint: torch.Tensor
    step_count: torch.Tensor
    in_threshold_steps: torch.Tensor
    bonus_paid: torch.Tensor
    applied_wrench: torch.Tensor
    errors: torch.Tensor
    e_l2: torch.Tensor
    success: torch.Tensor

    @classmethod
    def zeros(
        cls,
        num_envs: int,
        *,
        num_thrusters: int,
        dtype: torch.dtype = torch.float32,
        device: torch.device | str = "cpu",
    ) -> VehicleState:
        """A state of ``num_envs`` vehicles at rest: zeros, no current jump (``jump_step=-1``)."""

        def z(k: int, kind: torch.dtype = dtype) -> torch.Tensor:
            return torch.zeros(num_envs, k, dtype=kind, device=device)

        return cls(
            eta=z(6),
            nu=z(6),
            omega=z(num_thrusters),
            current_ned=z(3),
            jump_current_ned=z(3),
            current_params=z(3),
            jump_params=z(3),
            jump_step=z(1, torch.int64) - 1,
            setpoint=z(1),
            step_count=z(1, torch.int64),
            in_threshold_steps=z(1, torch.int64),
            bonus_paid=z(1, torch.bool),
            applied_wrench=z(6),
            errors=z(6),
            e_l2=z(1),
            success=z(1, torch.bool),
        )


class StepResult(NamedTuple):
    """What one step of the kernels returns: the next state and the step's outcome (``[N, 1]``)."""

    state: VehicleState
    reward: torch.Tensor
    terminated: torch.Tensor
    truncated: torch.Tensor
    done: torch.Tensor


#: Fields whose ``state_dict`` key keeps the environment's earlier attribute name.
_CHECKPOINT_NAMES = {"applied_wrench": "applied", "in_threshold_steps": "in_thr"}


def checkpoint_key(field: str) -> str:
    """The ``state_dict`` key of a :class:`VehicleState` field (the format checkpoints hold)."""
    return "state_" + _CHECKPOINT_NAMES.get(field, field)
