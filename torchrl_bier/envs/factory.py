"""``make_uuv_env``: the whole UUV stack of the paper in one call.

``TransformedEnv(RexROV2Env(...), Compose(PolePlacementPID(...),
UUVObservation(...)))``:

- action ``"action"`` ``[N, 18]``: pole time constants, ``Bounded`` in ``[0.025,
  3.338]`` s;
- observation ``"observation"`` ``[N, 126]``: ``s_t = [o_t; o_{t-1}; o_{t-1} - o_t]``;
- reward, done, terminated (success), truncated (500 steps) and the base env's info keys
  (``"errors"``, ``"e_l2"``, ``"applied_wrench"``, ``"success"``, ...) pass through
  under ``"next"``.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torchrl.envs import Compose, TransformedEnv

from torchrl_bier.checks import check_choice, check_int
from torchrl_bier.envs.baseline import fixed_pid_poles
from torchrl_bier.envs.observation import UUVObservation
from torchrl_bier.envs.pid import (
    ACTION_MODES,
    DEFAULT_PID_CONFIG,
    DEFAULT_RESIDUAL_SCALE,
    RESIDUAL_ACTION_DIMS,
    PIDConfig,
    PolePlacementPID,
)
from torchrl_bier.envs.rexrov2 import RexROV2Env
from torchrl_bier.envs.scenarios import Scenario, get_scenario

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
    **env_kwargs,
) -> TransformedEnv:
    """Build the batched RexROV2 environment with the pole-placement PID and the paper's state.

    Args:
        scenario: ``"train"``, ``"baseline"`` (= train), ``"s1"`` .. ``"s6"`` or a
            :class:`~torchrl_bier.envs.Scenario`.
        num_envs: number of vehicles simulated together (``batch_size=[num_envs]``).
        device, dtype: of every tensor (``torch.float32`` or ``torch.float64``).
        seed: seed of the environment's generator (None: not seeded).
        pid_config: pole bounds, derivative filter and anti-windup of the PID.
        normalize_observation: see :class:`~torchrl_bier.envs.UUVObservation`.
        default_action: ``a_{t-1}`` at a reset (default: mid-range poles; the base poles
            in the residual modes).
        compile: ``torch.compile`` the base env's step kernel.
        action_mode, residual_scale, base_poles: see
            :class:`~torchrl_bier.envs.PolePlacementPID` (``base_poles`` default: the tuned
            fixed PID's).
        **env_kwargs: forwarded to :class:`~torchrl_bier.envs.RexROV2Env`.

    Raises:
        ValueError, TypeError: an invalid scenario, action mode, size, dtype or config.

    Examples:
        >>> from torchrl_bier.envs import make_uuv_env
        >>> env = make_uuv_env("s2", num_envs=4, seed=0)
        >>> env.full_action_spec["action"].shape, env.full_observation_spec["observation"].shape
        (torch.Size([4, 18]), torch.Size([4, 126]))
        >>> env.rollout(3, break_when_any_done=False)["next", "e_l2"].shape
        torch.Size([4, 3, 1])
    """
    get_scenario(scenario)  # validates the name early, with the allowed values
    check_choice("action_mode", action_mode, ACTION_MODES)
    check_int("num_envs", num_envs, minimum=1)
    if dtype not in (torch.float32, torch.float64):
        raise ValueError(f"dtype must be torch.float32 or torch.float64, got {dtype}")
    if not isinstance(pid_config, PIDConfig):
        raise TypeError(
            f"pid_config must be a PIDConfig, got {type(pid_config).__name__}"
        )
    base = RexROV2Env(
        num_envs=num_envs,
        scenario=scenario,
        device=device,
        dtype=dtype,
        seed=seed,
        compile_step=compile,
        **env_kwargs,
    )
    params = base.params
    if action_mode in RESIDUAL_ACTION_DIMS:
        base_poles = (
            fixed_pid_poles(torch.float64) if base_poles is None else base_poles
        )
        default_action = base_poles if default_action is None else default_action
    pid = PolePlacementPID(
        inertia=params.effective_inertia,
        wrench_limit=params.max_axis_wrench,
        dt=base.dt,
        config=pid_config,
        action_mode=action_mode,
        base_poles=base_poles,
        residual_scale=residual_scale,
    )
    obs = UUVObservation(
        dt=base.dt,
        success_steps=int(base.task.success_steps),
        pole_low=pid_config.tau_min,
        pole_high=pid_config.tau_max,
        default_action=default_action,
        normalize=normalize_observation,
        wrench_limit=params.max_axis_wrench,
    )
    return TransformedEnv(base, Compose(pid, obs))
