"""RexROV2Env: thousands of RexROV2 vehicles in one batched TorchRL environment.

A thin TorchRL shell around pure functions: :func:`plant_step` (thrusters + RK4) and
:func:`task_step` (current jump, errors, reward, success, truncation) on the env's
:class:`~torchrl_bier.envs.state.VehicleState`.
"""

from __future__ import annotations

import dataclasses
import math

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Composite, Unbounded
from torchrl.envs import EnvBase

from torchrl_bier.checks import check_bool, check_finite, check_int, check_number
from torchrl_bier.envs.current import current_velocity_ned, gauss_markov_step
from torchrl_bier.envs.dynamics import rk4_step
from torchrl_bier.envs.geometry import vecmat, wrap_angle
from torchrl_bier.envs.params import RexROV2Params, RexROV2Tensors
from torchrl_bier.envs.scalar_step import (
    SCALAR_MAX_ENVS,
    scalar_constants,
    task_step_scalar,
)
from torchrl_bier.envs.scenarios import Scenario, get_scenario, sample_scenario
from torchrl_bier.envs.state import StepResult, VehicleState, checkpoint_key
from torchrl_bier.envs.task import (
    UUVTaskConfig,
    success_outcome,
    tracking_errors,
    tracking_reward,
    update_in_threshold_steps,
    wrench_rate_cost,
)
from torchrl_bier.envs.thrusters import allocate, mean_thrust, thrust_to_rotor_speed

__all__ = [
    "RexROV2Env",
    "plant_step",
    "task_step",
    "StepResult",
    "VehicleState",
    "DEFAULT_SUBSTEPS",
    "KERNELS",
]

#: ``kernel`` values of :class:`RexROV2Env`.
KERNELS = ("auto", "tensor", "scalar")

#: RK4 sub-steps per 0.05 s control step: a closed-loop episode stays within 1e-6
#: (relative) of a 100x finer integration (:guide:`docs/design-notes.md#envs-rexrov2`).
DEFAULT_SUBSTEPS = 2


def plant_step(
    eta: torch.Tensor,
    nu: torch.Tensor,
    omega: torch.Tensor,
    wrench_cmd: torch.Tensor,
    current_ned: torch.Tensor,
    params: RexROV2Tensors,
    *,
    dt: float,
    substeps: int,
    time_constant: float,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """One control step of the vehicle with its thrusters (pure function).

    Allocation, clipping, rotor lag, then RK4 under the exact mean of the delivered
    wrench (:guide:`docs/design-notes.md#envs-rexrov2`).

    Args:
        eta, nu: vehicle state [..., 6].
        omega: rotor speeds [..., n_thrusters].
        wrench_cmd: commanded body wrench [..., 6] (FRD; N, N m).
        current_ned: [..., 3] current (NED, m/s), held over the step.
        params: :class:`RexROV2Tensors`.
        dt: control step (s).
        substeps: RK4 steps per control step.
        time_constant: rotor lag T (s).

    Returns:
        ``(eta, nu, omega, applied_wrench)`` after ``dt`` (angles not wrapped); the
        wrench is the one delivered over the step.

    Examples:
        >>> z = torch.zeros(1, 6, dtype=torch.float64)
        >>> cmd = torch.tensor([[500.0, 0, 0, 0, 0, 0]], dtype=torch.float64)
        >>> p = RexROV2Params().tensors(dtype=torch.float64)
        >>> out = plant_step(z, z, z, cmd, z[:, :3], p, dt=0.05, substeps=1,
        ...     time_constant=0.05)
        >>> 0 < out[3][0, 0].item() < 500  # the rotors are still spinning up
        True
    """
    f_cmd = allocate(wrench_cmd, params.tam_pinv, params.max_thrust)
    omega_cmd = thrust_to_rotor_speed(f_cmd, params.rotor_constant)
    thrust = mean_thrust(omega, omega_cmd, dt, time_constant, params.rotor_constant)
    applied = vecmat(thrust, params.tam.transpose(-1, -2))
    eta, nu = rk4_step(eta, nu, applied, current_ned, params, dt, substeps)
    omega = omega_cmd + (omega - omega_cmd) * math.exp(-dt / time_constant)
    return eta, nu, omega, applied


def task_step(
    state: VehicleState,
    action: torch.Tensor,
    params: RexROV2Tensors,
    task: UUVTaskConfig,
    *,
    substeps: int,
    time_constant: float,
) -> StepResult:
    """One step of the tracking task for a batch of vehicles (pure function).

    The current jumps at ``state.jump_step``, then :func:`plant_step`, then errors,
    reward, success, truncation (:guide:`docs/design-notes.md#envs-rexrov2`).

    Args:
        state: the vehicles before the step.
        action: ``[N, 6]`` body wrench (N, N m).
        params: :class:`RexROV2Tensors` in the state's dtype and device.
        task: the task's constants.
        substeps: RK4 steps per control step.
        time_constant: rotor lag T (s).

    Returns:
        :class:`~torchrl_bier.envs.state.StepResult` (the new state; ``[N, 1]`` flags).

    Examples:
        >>> from torchrl_bier.envs import UUVTaskConfig
        >>> s = VehicleState.zeros(2, num_thrusters=6)._replace(setpoint=torch.full((2, 1), 0.3))
        >>> out = task_step(s, torch.zeros(2, 6), RexROV2Params().tensors(), UUVTaskConfig(),
        ...                 substeps=1, time_constant=0.05)
        >>> out.state.step_count.tolist(), out.state.errors.shape, out.reward.shape
        ([[1], [1]], torch.Size([2, 6]), torch.Size([2, 1]))
    """
    current_ned = torch.where(
        state.step_count == state.jump_step, state.jump_current_ned, state.current_ned
    )
    eta, nu, omega, applied = plant_step(
        state.eta,
        state.nu,
        state.omega,
        action,
        current_ned,
        params,
        dt=task.control_dt,
        substeps=substeps,
        time_constant=time_constant,
    )
    eta = torch.cat([eta[..., :3], wrap_angle(eta[..., 3:])], -1)
    rate_cost = (  # off by default: no work on the step when c = 0
        wrench_rate_cost(applied, state.applied_wrench, state.step_count, task)
        if task.wrench_rate_penalty
        else None
    )
    moved = state._replace(
        eta=eta, nu=nu, omega=omega, current_ned=current_ned, applied_wrench=applied
    )
    return _task_outcome(moved, task, rate_cost)


def _task_outcome(
    state: VehicleState, task: UUVTaskConfig, rate_cost: torch.Tensor | None
) -> StepResult:
    """:func:`task_step` after the plant: errors, success, reward of the moved vehicles
    (``rate_cost``: :func:`~torchrl_bier.envs.task.wrench_rate_cost`, subtracted; None:
    off)."""
    step_count = state.step_count + 1
    errors = tracking_errors(state.eta, state.nu, state.setpoint)
    e_l2 = torch.linalg.vector_norm(errors, dim=-1, keepdim=True)
    in_threshold_steps = update_in_threshold_steps(
        errors, state.in_threshold_steps, task.success_threshold
    )
    success, paid, terminated, truncated, bonus_paid = success_outcome(
        in_threshold_steps,
        step_count,
        state.bonus_paid,
        success_steps=task.success_steps,
        max_episode_steps=task.max_episode_steps,
        success_mode=task.success_mode,
    )
    terminal_value = task.success_mode == "terminal_value"
    steps_left = task.max_episode_steps - step_count if terminal_value else None
    reward = tracking_reward(e_l2, paid, task, steps_left=steps_left)
    if rate_cost is not None:
        reward = reward - rate_cost
    after = state._replace(
        step_count=step_count,
        in_threshold_steps=in_threshold_steps,
        bonus_paid=bonus_paid,
        errors=errors,
        e_l2=e_l2,
        success=success,
    )
    return StepResult(after, reward, terminated, truncated, terminated | truncated)


def _new_tensordict(
    source: dict, batch_size: torch.Size, device: torch.device
) -> TensorDict:
    """A TensorDict of already-valid tensors, skipping the constructor's checks when
    tensordict allows it."""
    new_unsafe = getattr(TensorDict, "_new_unsafe", None)
    if new_unsafe is not None:
        return new_unsafe(source, batch_size=batch_size, device=device)
    return TensorDict(source, batch_size=batch_size, device=device)


def _task_with_overrides(
    task: UUVTaskConfig | None,
    *,
    dt: float | None,
    max_episode_steps: int | None,
    success_steps: int | None,
    success_threshold: float | None,
) -> UUVTaskConfig:
    """``task`` (default :class:`UUVTaskConfig`) with the env's overrides, checked."""
    task = task if task is not None else UUVTaskConfig()
    _check_type("task", task, UUVTaskConfig)

    def pick(value, default):
        return default if value is None else value

    dt = check_number("dt", pick(dt, task.control_dt), low=0.0, low_open=True)
    max_steps = pick(max_episode_steps, task.max_episode_steps)
    max_steps = check_int("max_episode_steps", max_steps, minimum=1)
    steps = check_int(
        "success_steps", pick(success_steps, task.success_steps), minimum=1
    )
    threshold = pick(success_threshold, task.success_threshold)
    threshold = check_number("success_threshold", threshold, low=0.0, low_open=True)
    return dataclasses.replace(
        task,
        control_dt=float(dt),
        max_episode_steps=int(max_steps),
        success_steps=int(steps),
        success_threshold=float(threshold),
    )


def _check_type(name: str, value, cls: type) -> None:
    if not isinstance(value, cls):
        raise TypeError(f"{name} must be a {cls.__name__}, got {type(value).__name__}")


def _check_run_options(dtype, terminate_on_success, compile_step, kernel, device):
    if dtype not in (torch.float32, torch.float64):
        raise ValueError(f"dtype must be torch.float32 or torch.float64, got {dtype!r}")
    check_bool("terminate_on_success", terminate_on_success)
    check_bool("compile_step", compile_step)
    if kernel not in KERNELS:
        raise ValueError(f"kernel must be one of {KERNELS}, got {kernel!r}")
    if kernel == "scalar" and compile_step:
        raise ValueError(
            "kernel='scalar' cannot be compiled: use kernel='tensor' (or 'auto') "
            "with compile_step=True"
        )
    if kernel == "scalar" and torch.device(device).type != "cpu":
        raise ValueError(
            f"kernel='scalar' runs on CPU tensors only, got device={str(device)!r}"
        )


class RexROV2Env(EnvBase):
    """Batched RexROV2 velocity-tracking environment (Chaffre et al. 2023); action = wrench.

    ``batch_size = [num_envs]``. A step holds the commanded body wrench (FRD; N, N m)
    over ``dt`` (:func:`plant_step`); a reset draws each vehicle's orientation, set
    point and current from the scenario, at 40 m depth and at rest.

    Keys (root after reset, under ``"next"`` after a step), all ``[N, k]``: ``"eta"``
    [6] (NED position, m; angles, rad, in (-pi, pi]), ``"nu"`` [6] (body velocity),
    ``"setpoint"`` [1] (surge v_x, m/s), ``"errors"`` [6] (``[u - v_x, v, w, phi,
    theta, psi]``), ``"e_l2"`` [1], ``"applied_wrench"`` [6], ``"in_threshold_steps"``,
    ``"step_count"`` [1] int64, ``"success"`` [1] bool, ``"current_ned"`` [3],
    ``"reward"`` [1], ``"done"`` / ``"terminated"`` (success: :attr:`success_mode`) /
    ``"truncated"`` [1] bool. Outputs are the env's state tensors: read-only.
    ``state_dict()`` restores the batch and the generator
    (:guide:`docs/design-notes.md#envs-rexrov2`).

    Keyword Args:
        num_envs: number of vehicles N (>= 1).
        scenario: a name of :data:`~torchrl_bier.envs.scenarios.SCENARIOS` or a
            ``Scenario``. params: :class:`RexROV2Params`. task: :class:`UUVTaskConfig`.
        dt: control step (s), > 0.
        substeps: RK4 steps per control step, >= 1.
        max_episode_steps, success_steps, success_threshold: override ``task``'s.
        device, dtype: ``torch.float32`` (default) or ``torch.float64``.
        seed: seed of the env's own ``torch.Generator`` (random if ``None``).
        terminate_on_success: ``False``: every episode runs to ``max_episode_steps``.
        compile_step: wrap :func:`task_step` in ``torch.compile`` (off by default).
        kernel: ``"tensor"`` (:func:`task_step`), ``"scalar"`` (float64 Python, CPU
            only) or ``"auto"`` (default: scalar on the CPU for at most
            :data:`~torchrl_bier.envs.scalar_step.SCALAR_MAX_ENVS` vehicles).

    Examples:
        >>> from torchrl.envs.utils import check_env_specs
        >>> env = RexROV2Env(num_envs=4, scenario="s2", seed=0)
        >>> check_env_specs(env)
        >>> env.rollout(3)["next", "errors"].shape
        torch.Size([4, 3, 6])
    """

    def __init__(
        self,
        *,
        num_envs: int = 1,
        scenario: str | Scenario = "train",
        params: RexROV2Params | None = None,
        task: UUVTaskConfig | None = None,
        dt: float | None = None,
        substeps: int = DEFAULT_SUBSTEPS,
        max_episode_steps: int | None = None,
        success_steps: int | None = None,
        success_threshold: float | None = None,
        device: torch.device | str = "cpu",
        dtype: torch.dtype = torch.float32,
        seed: int | None = None,
        terminate_on_success: bool = True,
        compile_step: bool = False,
        kernel: str = "auto",
    ) -> None:
        params = params if params is not None else RexROV2Params()
        _check_type("params", params, RexROV2Params)
        num_envs = check_int("num_envs", num_envs, minimum=1)
        substeps = check_int("substeps", substeps, minimum=1)
        task = _task_with_overrides(
            task,
            dt=dt,
            max_episode_steps=max_episode_steps,
            success_steps=success_steps,
            success_threshold=success_threshold,
        )
        _check_run_options(dtype, terminate_on_success, compile_step, kernel, device)
        super().__init__(device=device, batch_size=torch.Size([int(num_envs)]))
        self.task = task
        self.substeps = int(substeps)
        self.terminate_on_success = terminate_on_success
        self.scenario = get_scenario(scenario)
        self.params = params
        self.dtype = dtype
        self._tensors = params.tensors(dtype=dtype, device=self.device)
        self._time_constant = float(params.thruster_time_constant)
        self._n_thrusters = len(params.thruster_positions_flu)
        self._set_kernel(kernel, compile_step, terminate_on_success)
        self._make_specs()
        self._init_state()
        self._generator = torch.Generator(device=self.device)
        self._set_seed(seed)

    # ------------------------------------------------------------------ settings
    # each setting lives once, in ``self.task`` (or the batch size): these read it
    @property
    def dt(self) -> float:
        """The control step (s): ``task.control_dt``."""
        return self.task.control_dt

    @property
    def max_episode_steps(self) -> int:
        """``task.max_episode_steps``."""
        return self.task.max_episode_steps

    @property
    def success_steps(self) -> int:
        """``task.success_steps``."""
        return self.task.success_steps

    @property
    def success_threshold(self) -> float:
        """``task.success_threshold``."""
        return self.task.success_threshold

    @property
    def success_mode(self) -> str:
        """What success does here (``task.success_mode``; ``"continue"`` without
        ``terminate_on_success``)."""
        return self._kernel_task.success_mode

    @property
    def num_envs(self) -> int:
        """The number of vehicles N (``batch_size[0]``)."""
        return int(self.batch_size[0])

    def _set_kernel(
        self, kernel: str, compile_step: bool, terminate_on_success
    ) -> None:
        #: The constants the step kernel takes: the task with the success mode in force
        #: here (``"continue"`` without ``terminate_on_success``).
        self._kernel_task = dataclasses.replace(
            self.task,
            success_mode=self.task.success_mode if terminate_on_success else "continue",
            reward_scale=float(self.task.reward_scale),
            error_scale=float(self.task.error_scale),
            success_bonus=float(self.task.success_bonus),
        )
        if kernel == "auto":
            small = self.num_envs <= SCALAR_MAX_ENVS and self.device.type == "cpu"
            kernel = "scalar" if small and not compile_step else "tensor"
        self.kernel = kernel
        if kernel == "scalar":
            self._kernel = task_step_scalar
            self._kernel_params = scalar_constants(self.params)
        else:
            self._kernel = (
                torch.compile(task_step, options={"cpp_wrapper": True})
                if compile_step
                else task_step
            )
            self._kernel_params = self._tensors

    # ------------------------------------------------------------------ specs and state
    def _make_specs(self) -> None:
        n, dev, dtype = self.batch_size, self.device, self.dtype

        def u(k, dtype=dtype):
            return Unbounded(shape=(*n, k), dtype=dtype, device=dev)

        def counter():  # a step counter of the episode
            high = self.max_episode_steps
            return Bounded(
                low=0, high=high, shape=(*n, 1), dtype=torch.int64, device=dev
            )

        def flag():
            return Bounded(low=0, high=1, shape=(*n, 1), dtype=torch.bool, device=dev)

        self.observation_spec = Composite(
            eta=u(6),
            nu=u(6),
            setpoint=u(1),
            errors=u(6),
            e_l2=u(1),
            applied_wrench=u(6),
            in_threshold_steps=counter(),
            step_count=counter(),
            success=flag(),
            current_ned=u(3),
            shape=n,
            device=dev,
        )
        self.action_spec = u(6)
        self.reward_spec = u(1)
        self.full_done_spec = Composite(
            done=flag(),
            terminated=flag(),
            truncated=flag(),
            shape=n,
            device=dev,
        )

    def _init_state(self) -> None:
        self._state = VehicleState.zeros(
            self.num_envs,
            num_thrusters=self._n_thrusters,
            dtype=self.dtype,
            device=self.device,
        )

    @property
    def state(self) -> VehicleState:
        """The vehicles' state now (the tensors the last step returned; treat as read-only)."""
        return self._state

    def _set_seed(self, seed: int | None) -> None:
        if seed is None:
            seed = int(torch.empty((), dtype=torch.int64).random_().item())
        self._generator.manual_seed(int(seed))

    def _observation(
        self,
        reward: torch.Tensor | None = None,
        terminated=None,
        truncated=None,
        done=None,
    ) -> TensorDict:
        n = self.batch_size
        if done is None:
            terminated = torch.zeros(*n, 1, dtype=torch.bool, device=self.device)
            truncated = done = terminated
        s = self._state
        out = {
            "eta": s.eta,
            "nu": s.nu,
            "setpoint": s.setpoint,
            "errors": s.errors,
            "e_l2": s.e_l2,
            "applied_wrench": s.applied_wrench,
            "in_threshold_steps": s.in_threshold_steps,
            "step_count": s.step_count,
            "success": s.success,
            "current_ned": s.current_ned,
            "done": done,
            "terminated": terminated,
            "truncated": truncated,
        }
        if reward is not None:
            out["reward"] = reward
        return _new_tensordict(out, n, self.device)

    # ------------------------------------------------------------------ checkpointing
    def _save_to_state_dict(self, destination, prefix, keep_vars):
        super()._save_to_state_dict(destination, prefix, keep_vars)
        for name, value in zip(VehicleState._fields, self._state, strict=True):
            destination[prefix + checkpoint_key(name)] = value.clone()
        destination[prefix + "generator_state"] = self._generator.get_state()

    def _load_from_state_dict(self, state_dict, prefix, *args):
        # args, in torch's order: local_metadata, strict, missing_keys, unexpected_keys,
        # error_msgs
        missing_keys, error_msgs = args[2], args[4]
        keys = {name: prefix + checkpoint_key(name) for name in VehicleState._fields}
        own = [*keys.values(), prefix + "generator_state"]
        missing_keys.extend(key for key in own if key not in state_dict)
        if all(key in state_dict for key in own):
            loaded = {}
            for name, current in zip(VehicleState._fields, self._state, strict=True):
                value = state_dict[keys[name]]
                if value.shape != current.shape:
                    error_msgs.append(
                        f"{keys[name]}: shape {tuple(value.shape)} does not match "
                        f"the environment's {tuple(current.shape)} (num_envs={self.num_envs})"
                    )
                    value = current
                loaded[name] = value.to(
                    device=current.device, dtype=current.dtype
                ).clone()
            self._state = VehicleState(**loaded)
            self._generator.set_state(state_dict[prefix + "generator_state"].cpu())
        rest = {k: v for k, v in state_dict.items() if k not in own}
        super()._load_from_state_dict(rest, prefix, *args)

    # ------------------------------------------------------------------ reset / step
    def _reset(
        self, tensordict: TensorDictBase | None = None, **kwargs
    ) -> TensorDictBase:
        mask = None
        if tensordict is not None:
            mask = tensordict.get("_reset", None)
        n, dev, dtype = self.num_envs, self.device, self.dtype
        s = sample_scenario(
            self.scenario, n, generator=self._generator, dtype=dtype, device=dev
        )
        eta = torch.zeros(n, 6, dtype=dtype, device=dev)
        eta[:, 2] = self.task.initial_depth
        eta[:, 3:] = s.orientation
        cur = current_velocity_ned(*s.current.unbind(-1))
        jcur = current_velocity_ned(*s.jump_current.unbind(-1))
        zero6 = torch.zeros(n, 6, dtype=dtype, device=dev)
        errors = tracking_errors(eta, zero6, s.setpoint)
        new = VehicleState.zeros(
            n, num_thrusters=self._n_thrusters, dtype=dtype, device=dev
        )._replace(
            eta=eta,
            current_ned=cur,
            jump_current_ned=jcur,
            current_params=s.current,
            jump_params=s.jump_current,
            setpoint=s.setpoint,
            jump_step=s.jump_step,
            errors=errors,
            e_l2=torch.linalg.vector_norm(errors, dim=-1, keepdim=True),
        )
        if mask is None or bool(mask.all()):
            self._state = new
        else:
            m = mask.reshape(n, 1).to(dev)
            self._state = VehicleState(
                *(torch.where(m, a, b) for a, b in zip(new, self._state, strict=True))
            )
        return self._observation()

    #: Check every action before the step: a NaN or inf wrench raises a ``ValueError``
    #: naming the env rows, before any state changes. ``False`` on an instance skips it.
    validate_action: bool = True

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get("action")
        if action.dtype != self.dtype:
            action = action.to(self.dtype)
        if self.validate_action and not math.isfinite(action.sum().item()):
            check_finite(
                action,
                name="'action' (body wrench, N and N m)",
                allowed=f"finite wrenches (each thruster's command is clipped to "
                f"+-{self.params.max_thrust:g} N)",
            )
        if self.scenario.has_gauss_markov:
            self._gauss_markov_update()
        out = self._kernel(
            self._state,
            action,
            self._kernel_params,
            self._kernel_task,
            substeps=self.substeps,
            time_constant=self._time_constant,
        )
        self._state = out.state
        return self._observation(out.reward, out.terminated, out.truncated, out.done)

    def _gauss_markov_update(self) -> None:
        sc, state = self.scenario, self._state
        jumped = state.step_count == state.jump_step
        params = torch.where(jumped, state.jump_params, state.current_params)
        uni = torch.rand(
            params.shape,
            generator=self._generator,
            dtype=self.dtype,
            device=self.device,
        )
        speeds = [
            iv
            for ivs in (sc.current_speed, sc.jump_speed or sc.current_speed)
            for iv in ivs
        ]
        lo = torch.tensor(
            [min(a for a, _ in speeds), -math.inf, -math.inf],
            dtype=self.dtype,
            device=self.device,
        )
        hi = torch.tensor(
            [max(b for _, b in speeds), math.inf, math.inf],
            dtype=self.dtype,
            device=self.device,
        )
        noise = torch.tensor(
            sc.gauss_markov_noise, dtype=self.dtype, device=self.device
        )
        params = gauss_markov_step(
            params,
            uni,
            mu=sc.gauss_markov_mu,
            noise=noise,
            dt=self.dt,
            lower=lo,
            upper=hi,
        )
        cur = current_velocity_ned(*params.unbind(-1))
        # the kernel switches to the jump current on the jump step: give it the varied
        # value too
        self._state = state._replace(
            current_params=params,
            current_ned=cur,
            jump_current_ned=torch.where(jumped, cur, state.jump_current_ned),
        )
