"""RexROV2Env: thousands of RexROV2 vehicles in one batched TorchRL environment.

The environment is a thin TorchRL shell around pure functions: :func:`plant_step` (thrusters +
RK4 of :mod:`torchrl_bier.envs.dynamics`) and :func:`task_step` (current jump, tracking errors,
reward, success and truncation of :mod:`torchrl_bier.envs.task`). The vehicle state lives in the
environment's tensors; every step writes it out under ``"next"`` (see :class:`RexROV2Env`).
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
from torchrl_bier.envs.task import (
    TaskStepOutput,
    UUVTaskConfig,
    reward_from_error,
    success_outcome,
    tracking_errors,
    update_in_threshold_steps,
)
from torchrl_bier.envs.thrusters import allocate, mean_thrust, thrust_to_rotor_speed

__all__ = [
    "RexROV2Env",
    "plant_step",
    "task_step",
    "TaskStepOutput",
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
    eta: torch.Tensor,
    nu: torch.Tensor,
    omega: torch.Tensor,
    current_ned: torch.Tensor,
    jump_current_ned: torch.Tensor,
    jump_step: torch.Tensor,
    setpoint: torch.Tensor,
    step_count: torch.Tensor,
    in_threshold_steps: torch.Tensor,
    action: torch.Tensor,
    params: RexROV2Tensors,
    *,
    dt: float,
    substeps: int,
    time_constant: float,
    reward_scale: float,
    error_scale: float,
    success_bonus: float,
    max_episode_steps: int,
    success_steps: int,
    success_threshold: float,
    add_success_bonus: bool = False,
    success_mode: str = "terminate",
    bonus_paid: torch.Tensor | None = None,
) -> TaskStepOutput:
    """One step of the tracking task for a batch of vehicles (pure function).

    The current switches to ``jump_current_ned`` on the step whose index (steps already taken)
    equals ``jump_step``; then :func:`plant_step`; then errors, reward, success, truncation.
    Every constant is a plain number (the fields of :class:`UUVTaskConfig`), so a compiled kernel
    is reused by every environment with the same values. The success step pays ``success_bonus``
    alone, or the tracking reward plus ``success_bonus`` with ``add_success_bonus=True``
    (:attr:`UUVTaskConfig.success_reward`). ``success`` is the condition (``success_steps``
    consecutive in-threshold steps) holding at this step. ``success_mode``
    (:data:`~torchrl_bier.envs.task.SUCCESS_MODES`, :func:`~torchrl_bier.envs.task.success_outcome`):
    ``"terminate"`` ends the episode at the success step; ``"terminal_value"`` ends it there and
    adds ``reward_scale x (max_episode_steps - step_count)`` to the bonus; ``"continue"`` ends
    nothing (truncation at ``max_episode_steps``) and pays the bonus on the first step at which a
    run of in-threshold steps reaches ``success_steps``, unless ``bonus_paid`` (``[N, 1]`` bool,
    ``None``: no bonus paid yet) says the episode has paid it already.

    Examples:
        >>> p = RexROV2Params().tensors()
        >>> z6, z3, z1 = torch.zeros(2, 6), torch.zeros(2, 3), torch.zeros(2, 1, dtype=torch.int64)
        >>> out = task_step(z6, z6, z6, z3, z3, z1 - 1, torch.full((2, 1), 0.3), z1, z1, z6, p,
        ...                 dt=0.05, substeps=1, time_constant=0.05, reward_scale=40.0, error_scale=10.0,
        ...                 success_bonus=1000.0, max_episode_steps=500, success_steps=100, success_threshold=0.05)
        >>> out.step_count.tolist(), out.errors.shape
        ([[1], [1]], torch.Size([2, 6]))
    """
    current_ned = torch.where(step_count == jump_step, jump_current_ned, current_ned)
    eta, nu, omega, applied = plant_step(
        eta,
        nu,
        omega,
        action,
        current_ned,
        params,
        dt=dt,
        substeps=substeps,
        time_constant=time_constant,
    )
    eta = torch.cat([eta[..., :3], wrap_angle(eta[..., 3:])], -1)
    step_count = step_count + 1
    errors = tracking_errors(eta, nu, setpoint)
    e_l2 = torch.linalg.vector_norm(errors, dim=-1, keepdim=True)
    in_threshold_steps = update_in_threshold_steps(
        errors, in_threshold_steps, success_threshold
    )
    if bonus_paid is None:
        bonus_paid = torch.zeros_like(in_threshold_steps, dtype=torch.bool)
    success, paid, terminated, truncated, bonus_paid = success_outcome(
        in_threshold_steps,
        step_count,
        bonus_paid,
        success_steps=success_steps,
        max_episode_steps=max_episode_steps,
        success_mode=success_mode,
    )
    steps_left = (
        max_episode_steps - step_count if success_mode == "terminal_value" else None
    )
    reward = reward_from_error(
        e_l2,
        paid,
        reward_scale=reward_scale,
        error_scale=error_scale,
        success_bonus=success_bonus,
        add_success_bonus=add_success_bonus,
        steps_left=steps_left,
    )
    return TaskStepOutput(
        eta,
        nu,
        omega,
        current_ned,
        applied,
        step_count,
        in_threshold_steps,
        errors,
        e_l2,
        success,
        reward,
        terminated,
        truncated,
        terminated | truncated,
        bonus_paid,
    )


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

        self.observation_spec = Composite(
            eta=u(6),
            nu=u(6),
            setpoint=u(1),
            errors=u(6),
            e_l2=u(1),
            applied_wrench=u(6),
            in_threshold_steps=Bounded(
                low=0,
                high=self.max_episode_steps,
                shape=(*n, 1),
                dtype=torch.int64,
                device=dev,
            ),
            step_count=Bounded(
                low=0,
                high=self.max_episode_steps,
                shape=(*n, 1),
                dtype=torch.int64,
                device=dev,
            ),
            success=Bounded(low=0, high=1, shape=(*n, 1), dtype=torch.bool, device=dev),
            current_ned=u(3),
            shape=n,
            device=dev,
        )
        self.action_spec = u(6)
        self.reward_spec = u(1)
        self.full_done_spec = Composite(
            done=Bounded(low=0, high=1, shape=(*n, 1), dtype=torch.bool, device=dev),
            terminated=Bounded(
                low=0, high=1, shape=(*n, 1), dtype=torch.bool, device=dev
            ),
            truncated=Bounded(
                low=0, high=1, shape=(*n, 1), dtype=torch.bool, device=dev
            ),
            shape=n,
            device=dev,
        )

    def _init_state(self) -> None:
        n, dev, dtype = self.num_envs, self.device, self.dtype
        z = lambda k: torch.zeros(n, k, dtype=dtype, device=dev)  # noqa: E731
        zi = lambda: torch.zeros(n, 1, dtype=torch.int64, device=dev)  # noqa: E731
        self._eta, self._nu, self._omega, self._applied = (
            z(6),
            z(6),
            z(self._n_thrusters),
            z(6),
        )
        self._current_ned, self._jump_current_ned = z(3), z(3)
        self._current_params, self._jump_params = z(3), z(3)  # (v_c, h_c, j_c)
        self._setpoint = z(1)
        self._step_count, self._in_thr, self._jump_step = zi(), zi(), zi() - 1
        self._errors, self._e_l2 = z(6), z(1)
        self._success = torch.zeros(n, 1, dtype=torch.bool, device=dev)
        self._bonus_paid = torch.zeros(n, 1, dtype=torch.bool, device=dev)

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
        out = {
            "eta": self._eta,
            "nu": self._nu,
            "setpoint": self._setpoint,
            "errors": self._errors,
            "e_l2": self._e_l2,
            "applied_wrench": self._applied,
            "in_threshold_steps": self._in_thr,
            "step_count": self._step_count,
            "success": self._success,
            "current_ned": self._current_ned,
            "done": done,
            "terminated": terminated,
            "truncated": truncated,
        }
        if reward is not None:
            out["reward"] = reward
        return _new_tensordict(out, n, self.device)

    # ------------------------------------------------------------------ checkpointing
    _STATE = (
        "_eta",
        "_nu",
        "_omega",
        "_applied",
        "_current_ned",
        "_jump_current_ned",
        "_current_params",
        "_jump_params",
        "_setpoint",
        "_step_count",
        "_in_thr",
        "_jump_step",
        "_errors",
        "_e_l2",
        "_success",
        "_bonus_paid",
    )

    def _save_to_state_dict(self, destination, prefix, keep_vars):
        super()._save_to_state_dict(destination, prefix, keep_vars)
        for name in self._STATE:
            destination[prefix + "state" + name] = getattr(self, name).clone()
        destination[prefix + "generator_state"] = self._generator.get_state()

    def _load_from_state_dict(
        self,
        state_dict,
        prefix,
        local_metadata,
        strict,
        missing_keys,
        unexpected_keys,
        error_msgs,
    ):
        own = [prefix + "state" + name for name in self._STATE] + [
            prefix + "generator_state"
        ]
        for key in own:
            if key not in state_dict:
                missing_keys.append(key)
        if all(key in state_dict for key in own):
            for name in self._STATE:
                value = state_dict[prefix + "state" + name]
                current = getattr(self, name)
                if value.shape != current.shape:
                    error_msgs.append(
                        f"{prefix}state{name}: shape {tuple(value.shape)} does not match "
                        f"the environment's {tuple(current.shape)} (num_envs={self.num_envs})"
                    )
                    continue
                setattr(
                    self,
                    name,
                    value.to(device=current.device, dtype=current.dtype).clone(),
                )
            self._generator.set_state(state_dict[prefix + "generator_state"].cpu())
        rest = {k: v for k, v in state_dict.items() if k not in own}
        super()._load_from_state_dict(
            rest,
            prefix,
            local_metadata,
            strict,
            missing_keys,
            unexpected_keys,
            error_msgs,
        )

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
        new = {
            "_eta": eta,
            "_nu": zero6,
            "_omega": torch.zeros(n, self._n_thrusters, dtype=dtype, device=dev),
            "_applied": zero6,
            "_current_ned": cur,
            "_jump_current_ned": jcur,
            "_current_params": s.current,
            "_jump_params": s.jump_current,
            "_setpoint": s.setpoint,
            "_jump_step": s.jump_step,
            "_step_count": torch.zeros(n, 1, dtype=torch.int64, device=dev),
            "_in_thr": torch.zeros(n, 1, dtype=torch.int64, device=dev),
            "_success": torch.zeros(n, 1, dtype=torch.bool, device=dev),
            "_bonus_paid": torch.zeros(n, 1, dtype=torch.bool, device=dev),
        }
        new["_errors"] = tracking_errors(eta, zero6, s.setpoint)
        new["_e_l2"] = torch.linalg.vector_norm(new["_errors"], dim=-1, keepdim=True)
        if mask is None or bool(mask.all()):
            for k, v in new.items():
                setattr(self, k, v)
        else:
            m = mask.reshape(n, 1).to(dev)
            for k, v in new.items():
                setattr(self, k, torch.where(m, v, getattr(self, k)))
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
            self._eta,
            self._nu,
            self._omega,
            self._current_ned,
            self._jump_current_ned,
            self._jump_step,
            self._setpoint,
            self._step_count,
            self._in_thr,
            action,
            self._kernel_params,
            dt=self.dt,
            substeps=self.substeps,
            time_constant=self._time_constant,
            reward_scale=float(self.task.reward_scale),
            error_scale=float(self.task.error_scale),
            success_bonus=float(self.task.success_bonus),
            max_episode_steps=self.max_episode_steps,
            success_steps=self.success_steps,
            success_threshold=self.success_threshold,
            add_success_bonus=self.task.success_reward == "add",
            success_mode=self.success_mode,
            bonus_paid=self._bonus_paid,
        )
        self._eta, self._nu, self._omega, self._current_ned = (
            out.eta,
            out.nu,
            out.omega,
            out.current_ned,
        )
        self._applied, self._step_count, self._in_thr = (
            out.applied_wrench,
            out.step_count,
            out.in_threshold_steps,
        )
        self._errors, self._e_l2, self._success, self._bonus_paid = (
            out.errors,
            out.e_l2,
            out.success,
            out.bonus_paid,
        )
        return self._observation(out.reward, out.terminated, out.truncated, out.done)

    def _gauss_markov_update(self) -> None:
        sc = self.scenario
        jumped = self._step_count == self._jump_step
        params = torch.where(jumped, self._jump_params, self._current_params)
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
        self._current_params = params
        cur = current_velocity_ned(*params.unbind(-1))
        # the kernel switches to the jump current on the jump step: give it the varied value too
        self._jump_current_ned = torch.where(jumped, cur, self._jump_current_ned)
        self._current_ned = cur
