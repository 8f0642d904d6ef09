"""The UUV Simulator's off-the-shelf PID (the paper's baseline), on this package's task.

Per DoF, ``tau = -(K_p p + K_d v + K_i I)`` on the pose error ``p`` (for the velocity
DoFs, the time integral of the velocity error), the velocity error ``v`` and the
trapezoidal integral ``I`` of ``p``, each axis clamped to ``+-5000``; a gains PID
(:class:`SimulatorPID`). The reading: :guide:`docs/design-notes.md#envs-simulator-pid`.

Examples:
    >>> from torchrl_bier.envs.metrics import evaluate_controller
    >>> gains, env_kwargs = simulator_pid_controller()
    >>> out = evaluate_controller(gains, scenario="s1", num_episodes=2, **env_kwargs)
    >>> out["length"].tolist()
    [500, 500]
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.data import Composite
from torchrl.envs import TransformedEnv
from torchrl.envs.transforms import Transform

from torchrl_bier.checks import check_finite, check_number
from torchrl_bier.envs.pid import (
    NUM_DOF,
    bounded_action_input_spec,
    pid_state_specs,
    reset_pid_state,
)
from torchrl_bier.envs.rexrov2 import RexROV2Env
from torchrl_bier.envs.scenarios import Scenario

__all__ = [
    "SIMULATOR_PID_GAINS",
    "SIMULATOR_PID_LABEL",
    "SIMULATOR_PID_SATURATION",
    "SIMULATOR_PID_STATE_KEYS",
    "SimulatorPID",
    "make_simulator_pid_env",
    "position_error_step",
    "simulator_pid_controller",
    "simulator_pid_gains",
    "simulator_pid_law",
]

#: The controller's name in an evaluation table (``torchrl-bier evaluate --simulator-pid``).
SIMULATOR_PID_LABEL = "simulator PID"
#: The RexROV2 gains of ``start_pid_controller.launch`` (linear x3, angular x3).
SIMULATOR_PID_GAINS = {
    "Kp": (11993.888,) * 3 + (19460.069,) * 3,
    "Ki": (321.417,) * 3 + (2096.951,) * 3,
    "Kd": (9077.459,) * 3 + (18880.925,) * 3,
}
#: Per-axis saturation of the commanded wrench (N, N m): ``DPControllerBase``'s
#: ``_control_saturation``.
SIMULATOR_PID_SATURATION = 5000.0
#: TensorDict keys of the controller's state, each ``[N, 6]``: the velocity DoFs'
#: position error (entries 3..5 unused, 0), the previous pose error ``p_{k-1}`` and the
#: integral ``I_{k-1}``.
SIMULATOR_PID_STATE_KEYS = (
    "sim_pid_position",
    "sim_pid_prev_pose",
    "sim_pid_integral",
)
#: Upper bound of a gain in the action spec of :class:`SimulatorPID`.
MAX_GAIN = 1.0e7
_LINEAR = slice(0, 3)
_ANGULAR = slice(3, 6)


def simulator_pid_gains(dtype: torch.dtype = torch.float32) -> torch.Tensor:
    """The simulator's gains as the action of :class:`SimulatorPID`: ``[K_p, K_i, K_d]`` ``[18]``.

    Examples:
        >>> g = simulator_pid_gains(torch.float64)
        >>> g.shape, g[0].item(), g[6].item(), g[17].item()
        (torch.Size([18]), 11993.888, 321.417, 18880.925)
    """
    values = [*SIMULATOR_PID_GAINS["Kp"], *SIMULATOR_PID_GAINS["Ki"]]
    return torch.tensor(values + list(SIMULATOR_PID_GAINS["Kd"]), dtype=dtype)


def position_error_step(
    position: torch.Tensor, prev_error: torch.Tensor, error: torch.Tensor, *, dt: float
) -> torch.Tensor:
    """One trapezoidal step of the velocity DoFs' position error: ``P + dt (e_k + e_{k+1}) / 2``.

    Args:
        position: ``P_k`` ``[..., 6]`` (entries 3..5 are kept at 0).
        prev_error, error: the task errors ``e_k`` and ``e_{k+1}`` ``[..., 6]`` (only
            the velocity entries 0..2 are read).
        dt: control step (s).

    Examples:
        >>> z = torch.zeros(6)
        >>> P = position_error_step(z, z + 0.2, z + 0.4, dt=0.5)
        >>> [round(x, 6) for x in P.tolist()]
        [0.15, 0.15, 0.15, 0.0, 0.0, 0.0]
    """
    step = torch.zeros_like(position)
    step[..., _LINEAR] = 0.5 * dt * (prev_error[..., _LINEAR] + error[..., _LINEAR])
    return position + step


def simulator_pid_law(
    pose_error: torch.Tensor,
    velocity_error: torch.Tensor,
    prev_pose_error: torch.Tensor,
    integral: torch.Tensor,
    k_p: torch.Tensor,
    k_i: torch.Tensor,
    k_d: torch.Tensor,
    *,
    dt: float,
    saturation: float = SIMULATOR_PID_SATURATION,
) -> tuple[torch.Tensor, torch.Tensor]:
    """One step of the simulator's PID (pure).

    Args:
        pose_error, velocity_error: ``p_k``, ``v_k``, each ``[..., 6]``.
        prev_pose_error, integral: ``p_{k-1}`` (0 after a reset), ``I_{k-1}`` ``[...,
            6]``.
        k_p, k_i, k_d: gains ``[..., 6]``.
        dt: control step (s).
        saturation: per-axis bound of the output (> 0).

    Returns:
        ``(wrench, integral)``: ``clamp(-(K_p p + K_d v + K_i I_k), +-saturation)`` and
        ``I_k = I_{k-1} + dt (p_k + p_{k-1}) / 2`` (not frozen at saturation: no
        anti-windup).

    Examples:
        >>> z, one = torch.zeros(6), torch.ones(6)
        >>> w, i = simulator_pid_law(one, z, z, z, one, one, one, dt=0.1)
        >>> round(w[0].item(), 6), round(i[0].item(), 6)  # -(1 + 1 * 0.05)
        (-1.05, 0.05)
    """
    integral = integral + 0.5 * dt * (pose_error + prev_pose_error)
    raw = -(k_p * pose_error + k_d * velocity_error + k_i * integral)
    return raw.clamp(-saturation, saturation), integral


def pose_and_velocity_errors(
    errors: torch.Tensor, nu: torch.Tensor, position: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """``(p, v)`` ``[..., 6]`` from the task errors, ``nu`` and the velocity DoFs' position
    error (:guide:`docs/design-notes.md#envs-simulator-pid`).

    Examples:
        >>> e = torch.tensor([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
        >>> nu = torch.tensor([9.0, 9.0, 9.0, 0.7, 0.8, 0.9])
        >>> p, v = pose_and_velocity_errors(e, nu, torch.full((6,), 2.0))
        >>> [round(x, 6) for x in p.tolist()]
        [2.0, 2.0, 2.0, 0.4, 0.5, 0.6]
        >>> [round(x, 6) for x in v.tolist()]
        [0.1, 0.2, 0.3, 0.7, 0.8, 0.9]
    """
    pose = torch.cat([position[..., _LINEAR], errors[..., _ANGULAR]], -1)
    velocity = torch.cat([errors[..., _LINEAR], nu[..., _ANGULAR]], -1)
    return pose, velocity


class SimulatorPID(Transform):
    """TorchRL transform: 18 PID gains in, the simulator PID's body wrench out.

    ``"action"`` ``[N, 18]``, ``[K_p, K_i, K_d]`` per DoF (``Bounded`` in ``[0, 1e7]``;
    :func:`simulator_pid_gains`), becomes the base env's wrench ``[N, 6]``. It reads
    ``"errors"``, ``"nu"``; its state (:data:`SIMULATOR_PID_STATE_KEYS`) is zero at a
    reset.

    Keyword Args:
        dt: control step (s), > 0.
        saturation: per-axis bound of the commanded wrench (default 5000), > 0.

    Examples:
        >>> env = make_simulator_pid_env("s1", num_envs=2, seed=0)
        >>> td = env.reset().set("action", simulator_pid_gains().expand(2, 18))
        >>> env.step(td)["next", "applied_wrench"].shape
        torch.Size([2, 6])
    """

    def __init__(
        self, *, dt: float = 0.05, saturation: float = SIMULATOR_PID_SATURATION
    ):
        super().__init__(
            in_keys=[], out_keys=[], in_keys_inv=["action"], out_keys_inv=["action"]
        )
        check_number("dt", dt, low=0.0, low_open=True)
        check_number("saturation", saturation, low=0.0, low_open=True)
        self.dt = float(dt)
        self.saturation = float(saturation)

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        dtype = observation_spec["errors"].dtype
        states = pid_state_specs(SIMULATOR_PID_STATE_KEYS, observation_spec, dtype)
        observation_spec.update(states)
        return observation_spec

    def transform_input_spec(self, input_spec: Composite) -> Composite:
        return bounded_action_input_spec(
            input_spec,
            action_key="action",
            low=0.0,
            high=MAX_GAIN,
            dim=3 * NUM_DOF,
            state_keys=SIMULATOR_PID_STATE_KEYS,
        )

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        gains = tensordict.get("action")
        if gains.shape[-1] != 3 * NUM_DOF:
            raise ValueError(
                f"SimulatorPID expects 'action' with 18 gains [K_p, K_i, K_d] in the last "
                f"dimension, got shape {tuple(gains.shape)}"
            )
        check_finite(gains, name="'action'", allowed="gains in [0, 1e7]")
        errors = tensordict.get("errors")
        gains = gains.to(errors.dtype)
        k_p, k_i, k_d = gains.unflatten(-1, (3, NUM_DOF)).unbind(-2)
        position, prev_pose, integral = (
            tensordict.get(key) for key in SIMULATOR_PID_STATE_KEYS
        )
        pose, velocity = pose_and_velocity_errors(
            errors, tensordict.get("nu"), position
        )
        wrench, integral = simulator_pid_law(
            pose,
            velocity,
            prev_pose,
            integral,
            k_p,
            k_i,
            k_d,
            dt=self.dt,
            saturation=self.saturation,
        )
        tensordict.set("action", wrench)
        tensordict.set(SIMULATOR_PID_STATE_KEYS[1], pose)
        tensordict.set(SIMULATOR_PID_STATE_KEYS[2], integral)
        return tensordict

    def _step(
        self, tensordict: TensorDictBase, next_tensordict: TensorDictBase
    ) -> TensorDictBase:
        position = position_error_step(
            tensordict.get(SIMULATOR_PID_STATE_KEYS[0]),
            tensordict.get("errors"),
            next_tensordict.get("errors"),
            dt=self.dt,
        )
        next_tensordict.set(SIMULATOR_PID_STATE_KEYS[0], position)
        for key in SIMULATOR_PID_STATE_KEYS[1:]:
            next_tensordict.set(key, tensordict.get(key))
        return next_tensordict

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        errors = tensordict_reset.get("errors")
        fresh = dict.fromkeys(SIMULATOR_PID_STATE_KEYS, torch.zeros_like(errors))
        return reset_pid_state(
            tensordict, tensordict_reset, fresh, batch_dims=errors.ndim - 1
        )

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Maps gains to the wrench on a TensorDict holding the errors, ``nu`` and the state."""
        return self._inv_call(tensordict)


def make_simulator_pid_env(
    scenario: str | Scenario = "train",
    *,
    saturation: float = SIMULATOR_PID_SATURATION,
    **env_kwargs,
) -> TransformedEnv:
    """The batched RexROV2 environment driven by :class:`SimulatorPID` (action: 18 gains).

    The same episodes as :func:`~torchrl_bier.envs.make_uuv_env` for the same scenario
    and keywords; no observation transform.

    Args:
        scenario: as :func:`~torchrl_bier.envs.make_uuv_env`.
        saturation: per-axis bound of the commanded wrench (default 5000).
        **env_kwargs: :class:`~torchrl_bier.envs.RexROV2Env`'s keywords (``num_envs``,
            ``device``, ``seed``, ``dtype``, ...: those of ``make_uuv_env``, with the
            same defaults).

    Examples:
        >>> env = make_simulator_pid_env("baseline", num_envs=3, seed=0)
        >>> env.full_action_spec["action"].shape
        torch.Size([3, 18])
    """
    base = RexROV2Env(scenario=scenario, **env_kwargs)
    return TransformedEnv(base, SimulatorPID(dt=base.dt, saturation=saturation))


def simulator_pid_controller(
    dtype: torch.dtype = torch.float32,
) -> tuple[torch.Tensor, dict]:
    """The ``(controller, env_kwargs)`` pair of
    :func:`~torchrl_bier.training.evaluation.evaluate_table` for the simulator's PID.

    Examples:
        >>> gains, kwargs = simulator_pid_controller()
        >>> gains.shape, kwargs["env_factory"].__name__
        (torch.Size([18]), 'make_simulator_pid_env')
    """
    return simulator_pid_gains(dtype), {"env_factory": make_simulator_pid_env}
