"""RexROV2Env: thousands of RexROV2 vehicles in one batched TorchRL environment.

The environment is a thin TorchRL shell around pure functions: :func:`plant_step` (thrusters +
RK4 of :mod:`torchrl_bier.envs.dynamics`) and :func:`task_step` (current jump, tracking errors,
reward, success and truncation of :mod:`torchrl_bier.envs.task`). The vehicle state lives in the
environment's :class:`~torchrl_bier.envs.state.VehicleState`; every step writes it out under
``"next"`` (see :class:`RexROV2Env`).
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

#: RK4 sub-steps per 0.05 s control step, chosen by a convergence study (``benchmarks/bench_dynamics.py
#: --convergence-only``; guarded by ``tests/envs/test_rexrov2_env.py::test_default_substeps_converge``):
#: over a whole 500-step closed-loop episode (float64) the largest error per state component relative
#: to its range, against 100x finer integration (200 sub-steps), is 2.2e-6 (train) / 3.0e-6 (s5)
#: with 1 sub-step, 1.4e-7 / 1.8e-7 with 2 and 2.7e-8 / 3.7e-8 with 3. The study runs closed loop,
#: as the environment always does: open loop, the yaw motion is directionally unstable (the Munk
#: moment), so any integration error grows exponentially and no sub-step count converges uniformly.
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

    The commanded wrench is held over ``dt``; it is allocated by ``pinv(TAM)``, clipped per
    thruster, converted to rotor-speed commands; the rotors follow the exact exponential of their
    first-order lag, ``omega(t) = omega_cmd + (omega_0 - omega_cmd) exp(-t / T)`` (exact update),
    and the wrench they deliver, ``TAM k |omega| omega``, is averaged exactly over the step
    (:func:`~torchrl_bier.envs.thrusters.mean_thrust`) and held over it for the RK4 integration:
    the vehicle receives the exact impulse of the thrusters in every control step.

    Args:
        eta, nu: vehicle state [..., 6]. omega: rotor speeds [..., n_thrusters].
        wrench_cmd: commanded body wrench [..., 6] (FRD).
        current_ned: [..., 3] current (NED), held over the step.
        params: :class:`RexROV2Tensors`.
        dt: control step (s). substeps: RK4 steps per control step. time_constant: rotor lag T (s).

    Returns:
        ``(eta, nu, omega, applied_wrench)``: state after ``dt`` (angles not wrapped), rotor speeds
        after ``dt``, and the wrench delivered over the step (its exact time average).

    Examples:
        >>> p = RexROV2Params().tensors(dtype=torch.float64)
        >>> out = plant_step(torch.zeros(1, 6, dtype=torch.float64), torch.zeros(1, 6, dtype=torch.float64),
        ...                  torch.zeros(1, 6, dtype=torch.float64),
        ...                  torch.tensor([[500.0, 0, 0, 0, 0, 0]], dtype=torch.float64),
        ...                  torch.zeros(1, 3, dtype=torch.float64), p, dt=0.05, substeps=1, time_constant=0.05)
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

    The current switches to ``state.jump_current_ned`` on the step whose index (steps already
    taken) equals ``state.jump_step``; then :func:`plant_step` over ``task.control_dt`` with the
    commanded wrench ``action``; then errors, reward, success, truncation. The constants are
    ``task``'s fields (:class:`UUVTaskConfig`, frozen, plain numbers), so a compiled kernel is
    reused by every environment with the same values. The success step pays
    ``task.success_bonus`` alone, or the tracking reward plus the bonus with
    ``success_reward="add"``. ``success`` is the condition (``success_steps`` consecutive
    in-threshold steps) holding at this step. ``task.success_mode``
    (:data:`~torchrl_bier.envs.task.SUCCESS_MODES`,
    :func:`~torchrl_bier.envs.task.success_outcome`):
    ``"terminate"`` ends the episode at the success step; ``"terminal_value"`` ends it there and
    adds ``reward_scale x (max_episode_steps - step_count)`` to the bonus; ``"continue"`` ends
    nothing (truncation at ``max_episode_steps``) and pays the bonus on the first step at which
    a run of in-threshold steps reaches ``success_steps``, unless ``state.bonus_paid`` says the
    episode has paid it already.

    Args:
        state: the vehicles before the step (:class:`~torchrl_bier.envs.state.VehicleState`).
        action: ``[N, 6]`` commanded body wrench (FRD; N, N m).
        params: :class:`RexROV2Tensors` in the state's dtype and device.
        task: the task's constants (``control_dt`` is the step, s).
        substeps: RK4 steps per control step (>= 1). time_constant: rotor lag T (s).

    Returns:
        :class:`~torchrl_bier.envs.state.StepResult`: the state after the step (the current
        parameters, jump, set point carried over) and ``reward``, ``terminated``,
        ``truncated``, ``done``, all ``[N, 1]``.

    Examples:
        >>> p = RexROV2Params().tensors()
        >>> s = VehicleState.zeros(2, num_thrusters=6)._replace(setpoint=torch.full((2, 1), 0.3))
        >>> kw = dict(substeps=1, time_constant=0.05)
        >>> out = task_step(s, torch.zeros(2, 6), p, UUVTaskConfig(), **kw)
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
    step_count = state.step_count + 1
    errors = tracking_errors(eta, nu, state.setpoint)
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
    after = state._replace(
        eta=eta,
        nu=nu,
        omega=omega,
        current_ned=current_ned,
        applied_wrench=applied,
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
    """A TensorDict of already-valid tensors, skipping the constructor's checks when tensordict allows it."""
    new_unsafe = getattr(TensorDict, "_new_unsafe", None)
    if new_unsafe is not None:
        return new_unsafe(source, batch_size=batch_size, device=device)
    return TensorDict(source, batch_size=batch_size, device=device)


class RexROV2Env(EnvBase):
    """Batched RexROV2 velocity-tracking environment (Chaffre et al. 2023), action = body wrench.

    ``batch_size = [num_envs]``. Each step holds the commanded body wrench (FRD) over ``dt``,
    allocates it to the 6 thrusters (pinv of the TAM, +-1540 N per thruster), lets the rotors
    follow their exact first-order lag, and integrates Fossen's model with ``substeps`` RK4 steps
    under the wrench the thrusters deliver, averaged exactly over the step (:func:`plant_step`). At reset every vehicle in ``"_reset"`` draws from the scenario its
    orientation, set point and current (and the current jump of s6), and starts at 40 m depth,
    zero velocity, rotors at rest.

    Keys (root after reset, under ``"next"`` after a step), all ``[N, k]``:

    * ``"eta"`` [6]: NED x, y, z and phi, theta, psi wrapped to (-pi, pi].
    * ``"nu"`` [6]: body velocity over ground u, v, w, p, q, r.
    * ``"setpoint"`` [1]: surge set point v_x.
    * ``"errors"`` [6]: ``[u - v_x, v, w, phi, theta, psi]``; ``"e_l2"`` [1]: its Euclidean norm.
    * ``"applied_wrench"`` [6]: wrench the thrusters delivered over the last step (zeros at reset).
    * ``"in_threshold_steps"`` [1] int64: consecutive steps with every ``|e_i| <= threshold``.
    * ``"step_count"`` [1] int64; ``"success"`` [1] bool.
    * ``"current_ned"`` [3]: the current (diagnostic only, not an observation of the paper).
    * ``"reward"`` [1] (``C1 exp(-(C2 e_L2)^2)``; ``success_bonus`` on the success step, or the
      two added with ``UUVTaskConfig(success_reward="add")``), ``"done"``,
      ``"terminated"`` (success), ``"truncated"`` (``max_episode_steps``) [1] bool. What success
      does is :attr:`success_mode` (``task.success_mode``, see :mod:`torchrl_bier.envs.task`):
      ``"terminate"`` ends the episode on the success step, ``"terminal_value"`` ends it and adds
      ``reward_scale x steps left`` to the bonus, ``"continue"`` ends nothing (the vehicle keeps
      going until ``max_episode_steps``) and pays the bonus at most once per episode, on the first
      step at which a run of in-threshold steps reaches ``success_steps``. ``"success"`` tells
      whether the condition holds at the step. ``terminate_on_success=False`` (the full-horizon
      evaluation of Table 1) makes the mode ``"continue"`` whatever the task says.

    The environment is stateful: it steps its own tensors and ignores the state entries of the
    input TensorDict (only ``"action"`` and ``"_reset"`` are read). The output tensors are the
    environment's state tensors themselves (no copies, for speed): treat them as read-only.
    ``state_dict()`` / ``load_state_dict()`` save and restore the whole vehicle batch and the
    generator, so a restored environment continues the same trajectories.

    Sub-steps: ``DEFAULT_SUBSTEPS`` RK4 steps per control step keep a whole episode within 1e-6
    (relative) of an integration 100x finer (test ``test_default_substeps_converge``).

    Keyword Args:
        num_envs: number of vehicles N (>= 1).
        scenario: a name of :data:`~torchrl_bier.envs.scenarios.SCENARIOS` or a ``Scenario``.
        params: :class:`RexROV2Params`.
        task: :class:`UUVTaskConfig` (reward constants and defaults of the next three arguments).
        dt: control step (s), > 0.
        substeps: RK4 steps per control step, >= 1.
        max_episode_steps, success_steps, success_threshold: override ``task``'s values.
        device: torch device. dtype: ``torch.float32`` (default) or ``torch.float64``.
        seed: seed of the environment's own ``torch.Generator`` (random if ``None``).
        terminate_on_success: True (default): success does what ``task.success_mode`` says;
            False: every episode runs to ``max_episode_steps`` (``success_mode="continue"``, the
            full-horizon evaluation).
        compile_step: wrap :func:`task_step` in ``torch.compile`` (fast at small N after a
            compilation of tens of seconds per batch size; off by default).
        kernel: how a step is computed. ``"tensor"``: :func:`task_step`, batched tensor
            operations in ``dtype`` (what ``compile_step`` compiles). ``"scalar"``:
            :func:`~torchrl_bier.envs.scalar_step.task_step_scalar`, the same step in float64
            Python arithmetic, one vehicle after the other (several times faster than eager tensor
            operations at a few vehicles, slower at many; CPU tensors only; not with
            ``compile_step``). ``"auto"`` (default): ``"scalar"`` on the CPU for at most
            :data:`~torchrl_bier.envs.scalar_step.SCALAR_MAX_ENVS` vehicles without
            ``compile_step``, else ``"tensor"``. The two agree to 1e-9 in float64; in float32 the
            scalar step rounds once per step, not at every operation. :attr:`kernel` tells which
            one runs.

    Examples:
        >>> from torchrl.envs.utils import check_env_specs
        >>> env = RexROV2Env(num_envs=4, scenario="s2", seed=0)
        >>> check_env_specs(env)
        >>> td = env.rollout(3)
        >>> td["next", "errors"].shape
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
        task = task if task is not None else UUVTaskConfig()
        if not isinstance(task, UUVTaskConfig):
            raise TypeError(f"task must be a UUVTaskConfig, got {type(task).__name__}")
        params = params if params is not None else RexROV2Params()
        if not isinstance(params, RexROV2Params):
            raise TypeError(
                f"params must be a RexROV2Params, got {type(params).__name__}"
            )
        num_envs = check_int("num_envs", num_envs, minimum=1)
        substeps = check_int("substeps", substeps, minimum=1)
        dt = task.control_dt if dt is None else dt
        dt = check_number("dt", dt, low=0.0, low_open=True)
        max_episode_steps = (
            task.max_episode_steps if max_episode_steps is None else max_episode_steps
        )
        max_episode_steps = check_int("max_episode_steps", max_episode_steps, minimum=1)
        success_steps = task.success_steps if success_steps is None else success_steps
        success_steps = check_int("success_steps", success_steps, minimum=1)
        success_threshold = (
            task.success_threshold if success_threshold is None else success_threshold
        )
        success_threshold = check_number(
            "success_threshold", success_threshold, low=0.0, low_open=True
        )
        if dtype not in (torch.float32, torch.float64):
            raise ValueError(
                f"dtype must be torch.float32 or torch.float64, got {dtype!r}"
            )
        check_bool("terminate_on_success", terminate_on_success)
        check_bool("compile_step", compile_step)
        if kernel not in KERNELS:
            raise ValueError(f"kernel must be one of {KERNELS}, got {kernel!r}")
        if kernel == "scalar" and compile_step:
            raise ValueError(
                "kernel='scalar' cannot be compiled: use kernel='tensor' (or 'auto') with compile_step=True"
            )
        if kernel == "scalar" and torch.device(device).type != "cpu":
            raise ValueError(
                f"kernel='scalar' runs on CPU tensors only, got device={str(device)!r}"
            )
        super().__init__(device=device, batch_size=torch.Size([int(num_envs)]))
        self.terminate_on_success = terminate_on_success
        #: What success does here (``task.success_mode``; ``"continue"`` without ``terminate_on_success``).
        self.success_mode = task.success_mode if terminate_on_success else "continue"
        self.scenario = get_scenario(scenario)
        self.params = params
        self.task = dataclasses.replace(
            task,
            control_dt=float(dt),
            max_episode_steps=int(max_episode_steps),
            success_steps=int(success_steps),
            success_threshold=float(success_threshold),
        )
        #: The constants the step kernel takes: the task with the success mode in force here.
        self._kernel_task = dataclasses.replace(
            self.task,
            success_mode=self.success_mode,
            reward_scale=float(task.reward_scale),
            error_scale=float(task.error_scale),
            success_bonus=float(task.success_bonus),
        )
        self.dt = float(dt)
        self.substeps = int(substeps)
        self.max_episode_steps = int(max_episode_steps)
        self.success_steps = int(success_steps)
        self.success_threshold = float(success_threshold)
        self.num_envs = int(num_envs)
        self.dtype = dtype
        self._tensors = params.tensors(dtype=dtype, device=self.device)
        self._time_constant = float(params.thruster_time_constant)
        self._n_thrusters = len(params.thruster_positions_flu)
        if kernel == "auto":
            small = int(num_envs) <= SCALAR_MAX_ENVS and self.device.type == "cpu"
            kernel = "scalar" if small and not compile_step else "tensor"
        self.kernel = kernel
        if kernel == "scalar":
            self._kernel, self._kernel_params = (
                task_step_scalar,
                scalar_constants(params),
            )
        else:
            self._kernel = (
                torch.compile(task_step, options={"cpp_wrapper": True})
                if compile_step
                else task_step
            )
            self._kernel_params = self._tensors
        self._make_specs()
        self._init_state()
        self._generator = torch.Generator(device=self.device)
        self._set_seed(seed)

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
        # args, in torch's order: local_metadata, strict, missing_keys, unexpected_keys, error_msgs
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

    #: Check every action before the step: a NaN or inf wrench raises a ``ValueError`` naming the
    #: env rows, before any state changes. ``False`` on an instance skips the check (its cost per
    #: step is measured in ``docs/benchmarks/env.md``).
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
        # the kernel switches to the jump current on the jump step: give it the varied value too
        self._state = state._replace(
            current_params=params,
            current_ned=cur,
            jump_current_ned=torch.where(jumped, cur, state.jump_current_ned),
        )
