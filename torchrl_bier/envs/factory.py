"""``make_uuv_env``: the whole UUV stack of the paper in one call.

``TransformedEnv(RexROV2Env(...), Compose(PolePlacementPID(...),
UUVObservation(...)))``: action ``"action"`` ``[N, 18]`` (poles, s), observation
``"observation"`` ``[N, 126]``; reward, done flags and the base env's info keys pass
through under ``"next"``. Options (off by default): a longer history and the PID's
integral state in the observation, and a ``"privileged"`` entry for an asymmetric
critic (:class:`~torchrl_bier.envs.privileged.PrivilegedState`).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torchrl.envs import Compose, TransformedEnv

from torchrl_bier.envs.baseline import fixed_pid_poles
from torchrl_bier.envs.observation import UUVObservation
from torchrl_bier.envs.pid import (
    DEFAULT_PID_CONFIG,
    DEFAULT_RESIDUAL_SCALE,
    NUM_DOF,
    RESIDUAL_ACTION_DIMS,
    PIDConfig,
    PolePlacementPID,
    _as_float64,
    pole_placement_gains,
)
from torchrl_bier.envs.privileged import PrivilegedState
from torchrl_bier.envs.rexrov2 import RexROV2Env
from torchrl_bier.envs.scenarios import Scenario

__all__ = ["make_uuv_env"]


def make_uuv_env(
    scenario: str | Scenario = "train",
    *,
    num_envs: int = 1,
    device: str | torch.device = "cpu",
    seed: int | None = None,
    dtype: torch.dtype = torch.float32,
    pid_config: PIDConfig = DEFAULT_PID_CONFIG,
    normalize_observation: bool = False,
    default_action: Sequence[float] | torch.Tensor | None = None,
    compile: bool = False,
    action_mode: str = "absolute",
    residual_scale: float = DEFAULT_RESIDUAL_SCALE,
    base_poles: Sequence[float] | torch.Tensor | None = None,
    observation_frames: int = 2,
    observation_integral: bool = False,
    privileged_state: bool = False,
    **env_kwargs,
) -> TransformedEnv:
    """Build the batched RexROV2 environment with the pole-placement PID and the paper's state.

    Args:
        scenario: a name of :data:`~torchrl_bier.envs.scenarios.SCENARIOS` or a
            ``Scenario``.
        num_envs: number of vehicles simulated together (``batch_size=[num_envs]``).
        device, dtype: of every tensor (``torch.float32`` or ``torch.float64``). seed:
            of the environment's generator (None: not seeded).
        pid_config, action_mode, residual_scale, base_poles: see
            :class:`~torchrl_bier.envs.PolePlacementPID` (default ``base_poles``: the
            tuned PID's).
        normalize_observation, default_action: ``normalize``, ``default_action`` of
            :class:`~torchrl_bier.envs.UUVObservation` (default: mid-range; residual:
            base poles).
        observation_frames, observation_integral: ``frames`` of the observation (2:
            the paper's), and whether it ends with the PID's integral state scaled by
            ``k_i / wrench_limit`` of ``default_action``'s poles (the base poles in a
            residual mode): the integral wrench of that PID as a fraction of the limit.
        privileged_state: also write ``"privileged"`` (the body-frame current and the
            set point; :class:`~torchrl_bier.envs.privileged.PrivilegedState`).
        compile: ``torch.compile`` the base env's step kernel.
        **env_kwargs: forwarded to :class:`~torchrl_bier.envs.RexROV2Env`.

    Raises:
        ValueError, TypeError: an invalid scenario, action mode, size, dtype or config.

    Examples:
        >>> env = make_uuv_env("s2", num_envs=4, seed=0)
        >>> env.full_action_spec["action"].shape, env.full_observation_spec["observation"].shape
        (torch.Size([4, 18]), torch.Size([4, 126]))
    """
    base = RexROV2Env(
        num_envs=num_envs,
        scenario=scenario,
        device=device,
        dtype=dtype,
        seed=seed,
        compile_step=compile,
        **env_kwargs,
    )
    base_poles = _default_base_poles(action_mode, base_poles)
    pid = _pid(base, pid_config, action_mode, base_poles, residual_scale)
    obs = _observation(
        base,
        pid_config,
        action_mode,
        base_poles,
        default_action,
        normalize_observation,
        frames=observation_frames,
        integral=observation_integral,
    )
    transforms = [pid, obs] + ([PrivilegedState()] if privileged_state else [])
    return TransformedEnv(base, Compose(*transforms))


def _default_base_poles(action_mode: str, base_poles):
    """The tuned fixed PID's poles where a residual mode has none."""
    if action_mode in RESIDUAL_ACTION_DIMS and base_poles is None:
        return fixed_pid_poles(torch.float64)
    return base_poles


def _pid(
    base: RexROV2Env, config: PIDConfig, action_mode: str, base_poles, residual_scale
) -> PolePlacementPID:
    """The PID transform of ``base``'s vehicle and control step."""
    if not isinstance(config, PIDConfig):
        raise TypeError(f"pid_config must be a PIDConfig, got {type(config).__name__}")
    return PolePlacementPID(
        inertia=base.params.effective_inertia,
        wrench_limit=base.params.max_axis_wrench,
        dt=base.dt,
        config=config,
        action_mode=action_mode,
        base_poles=base_poles,
        residual_scale=residual_scale,
    )


def _observation(
    base: RexROV2Env,
    config: PIDConfig,
    action_mode,
    base_poles,
    default_action,
    normalize,
    *,
    frames: int = 2,
    integral: bool = False,
) -> UUVObservation:
    """The observation transform; ``a_{t-1}`` at a reset defaults to the base poles in
    the residual modes."""
    if action_mode in RESIDUAL_ACTION_DIMS and default_action is None:
        default_action = base_poles
    return UUVObservation(
        frames=frames,
        integral_scale=_integral_scale(base, config, default_action)
        if integral
        else None,
        dt=base.dt,
        success_steps=int(base.task.success_steps),
        pole_low=config.tau_min,
        pole_high=config.tau_max,
        default_action=default_action,
        normalize=normalize,
        wrench_limit=base.params.max_axis_wrench,
    )


def _integral_scale(
    base: RexROV2Env, config: PIDConfig, default_action
) -> torch.Tensor:
    """``k_i / wrench_limit`` per DoF (float64 [6]) of the poles ``default_action``
    (mid-range where None)."""
    if default_action is None:
        poles = torch.full((3 * NUM_DOF,), 0.5 * (config.tau_min + config.tau_max))
    else:
        poles = _as_float64(default_action).flatten()
    inertia = _as_float64(base.params.effective_inertia)
    _, k_i, _ = pole_placement_gains(poles, inertia)
    limit = _as_float64(base.params.max_axis_wrench)
    return k_i / limit
