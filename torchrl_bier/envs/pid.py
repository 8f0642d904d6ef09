"""PID pole placement: 18 poles -> PID gains per DoF -> body wrench.

Three real poles ``lambda_i = -1/tau_i`` per DoF (Chaffre et al. 2023, section III-B)
give the gains of ``tau_cmd = -(k_p e + k_i z + k_d d)`` on the errors of ``[u, v, w,
phi, theta, psi]``, clamped per axis to
:attr:`~torchrl_bier.envs.RexROV2Params.max_axis_wrench`. The gains, discretisation,
anti-windup and closed loop: :guide:`docs/design-notes.md#envs-pid`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.data import Bounded, Composite, Unbounded
from torchrl.envs.transforms import Transform

from torchrl_bier.checks import check_finite, check_number

__all__ = [
    "ACTION_MODES",
    "DEFAULT_RESIDUAL_SCALE",
    "PIDConfig",
    "RESIDUAL_ACTION_DIMS",
    "action_dim",
    "residual_poles",
    "residual_scales",
    "PolePlacementPID",
    "monic_coefficients",
    "pid_control",
    "pole_placement_gains",
    "pole_placement_pid_step",
    "reset_pid_state",
    "POLES_KEY",
    "PID_STATE_KEYS",
]

#: Key under which :class:`PolePlacementPID` leaves the poles it applied (for the
#: observation).
POLES_KEY = "pid_poles"
#: TensorDict keys of the PID state (integrator, filtered derivative, previous error),
#: each [N, 6].
PID_STATE_KEYS = ("pid_integral", "pid_derivative", "pid_prev_error")

NUM_DOF = 6
POLES_PER_DOF = 3
NUM_POLES = NUM_DOF * POLES_PER_DOF
#: ``action_mode`` values of :class:`PolePlacementPID` (see :func:`residual_poles`).
ACTION_MODES = ("absolute", "residual", "residual_dof")
#: The residual modes and the size of their action.
RESIDUAL_ACTION_DIMS = {"residual": NUM_POLES, "residual_dof": NUM_DOF}
#: Default ``kappa`` of the residual mode: an action of +-1 scales a pole by 3 or 1/3.
DEFAULT_RESIDUAL_SCALE = math.log(3.0)


@dataclass(frozen=True)
class PIDConfig:
    """Defaults of the pole-placement PID (the one place they live).

    Attributes:
        tau_min: smallest pole time constant, s (paper eq. 7).
        tau_max: largest pole time constant, s; ``10 / ln 20`` (10 s settling at 5 %).
        derivative_filter_time: ``T_f`` of the derivative low-pass filter, s (0: none).
        anti_windup: conditional integration and integrator clamp.
        angle_dofs: indices of the DoFs whose error is an angle (wrapped differences).

    Examples:
        >>> cfg = PIDConfig()
        >>> cfg.tau_min, round(cfg.tau_max, 3), cfg.derivative_filter_time
        (0.025, 3.338, 0.1)
    """

    tau_min: float = 0.025
    tau_max: float = 10.0 / math.log(20.0)
    derivative_filter_time: float = 0.1
    anti_windup: bool = True
    angle_dofs: tuple[int, ...] = (3, 4, 5)

    def __post_init__(self):
        if not (0.0 < self.tau_min < self.tau_max):
            raise ValueError(
                f"tau_min and tau_max must satisfy 0 < tau_min < tau_max, got "
                f"tau_min={self.tau_min}, tau_max={self.tau_max}"
            )
        if self.derivative_filter_time < 0:
            raise ValueError(
                f"derivative_filter_time must be >= 0, got {self.derivative_filter_time}"
            )
        if any(not 0 <= i < NUM_DOF for i in self.angle_dofs):
            raise ValueError(f"angle_dofs must lie in [0, 5], got {self.angle_dofs}")


#: The default :class:`PIDConfig` (one shared frozen instance).
DEFAULT_PID_CONFIG = PIDConfig()


def _as_float64(x) -> torch.Tensor:
    """A float64 CPU copy of a sequence, numpy array or tensor (safe for read-only arrays)."""
    if isinstance(x, torch.Tensor):
        return x.detach().to(device="cpu", dtype=torch.float64).clone()
    return torch.tensor(np.array(x, dtype=np.float64))


def monic_coefficients(
    tau: torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Coefficients of ``prod_i (lambda + 1/tau_i)`` for three poles per row.

    Args:
        tau: time constants ``[..., 3]`` (s), all > 0.

    Returns:
        ``(k_d, k_p, k_i)`` ``[...]``: ``sum 1/tau_i``, ``sum_{i<j} 1/(tau_i tau_j)``,
        ``prod 1/tau_i``.

    Examples:
        >>> kd, kp, ki = monic_coefficients(torch.tensor([1.0, 0.5, 0.25]))
        >>> [round(float(x), 6) for x in (kd, kp, ki)]
        [7.0, 14.0, 8.0]
    """
    if tau.shape[-1] != POLES_PER_DOF:
        raise ValueError(
            f"tau must have a last dimension of 3, got shape {tuple(tau.shape)}"
        )
    s = tau.reciprocal()
    s1, s2, s3 = s.unbind(-1)
    s12 = s1 * s2
    k_d = s1 + s2 + s3
    k_p = s12 + (s1 + s2) * s3
    k_i = s12 * s3
    return k_d, k_p, k_i


def pole_placement_gains(
    poles: torch.Tensor, inertia: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """PID gains from 18 pole time constants, scaled by the effective inertia.

    Args:
        poles: ``[..., 18]`` time constants, DoF-major: ``3 d .. 3 d + 2`` are DoF ``d``
            of ``[u, v, w, phi, theta, psi]``.
        inertia: ``[6]`` effective inertia per DoF (kg, kg m^2), ``diag(M_RB + M_A)``.

    Returns:
        ``(k_p, k_i, k_d)``, each ``[..., 6]``.

    Examples:
        >>> kp, ki, kd = pole_placement_gains(torch.ones(18), torch.full((6,), 2.0))
        >>> kp[0].item(), ki[0].item(), kd[0].item()
        (6.0, 2.0, 6.0)
    """
    if poles.shape[-1] != NUM_POLES:
        raise ValueError(
            f"poles must have a last dimension of 18, got shape {tuple(poles.shape)}"
        )
    # sum_{i<j} s_i s_j = (prod_k s_k) (sum_k tau_k) with s = 1/tau: no cancellation
    tau = poles.unflatten(-1, (NUM_DOF, POLES_PER_DOF))
    k_i = inertia / tau.prod(-1)
    k_p = k_i * tau.sum(-1)
    k_d = tau.reciprocal().sum(-1) * inertia
    return k_p, k_i, k_d


def pid_control(
    errors: torch.Tensor,
    integral: torch.Tensor,
    derivative: torch.Tensor,
    prev_error: torch.Tensor,
    k_p: torch.Tensor,
    k_i: torch.Tensor,
    k_d: torch.Tensor,
    *,
    dt: float,
    filter_alpha: float,
    wrench_limit: torch.Tensor,
    angle_mask: torch.Tensor,
    anti_windup: bool = True,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """One step of the per-DoF PID (pure; see the module docstring for the law).

    Args:
        errors: ``e_k = x - x_ref``, ``[..., 6]`` (angle errors already wrapped).
        integral, derivative, prev_error: the state ``z_{k-1}``, ``d_{k-1}`` (filtered
            derivative) and ``e_{k-1}``, each ``[..., 6]``.
        k_p, k_i, k_d: gains ``[..., 6]``.
        wrench_limit: ``[6]`` per-axis output limit.
        dt: control step (s).
        filter_alpha: ``exp(-dt / T_f)`` (0 = no filter).
        angle_mask: ``[6]`` 1.0 for angle DoFs (differences wrapped), 0.0 otherwise.
        anti_windup: conditional integration + integrator clamp.

    Returns:
        ``(wrench, integral, derivative)`` at step k; the caller keeps ``errors`` as the
        next ``prev_error``.

    Examples:
        >>> e, z, one = torch.tensor([[0.1, 0, 0, 0, 0, 0]]), torch.zeros(1, 6), torch.ones(1, 6)
        >>> w, z1, d1 = pid_control(e, z, z, e, one, one, one, dt=0.05, filter_alpha=0.0,
        ...     wrench_limit=torch.full((6,), 1e3), angle_mask=torch.zeros(6))
        >>> round(float(w[0, 0]), 6)  # -(k_p e + k_i z) with z = 0.05 * 0.1
        -0.105
    """
    diff = errors - prev_error
    two_pi = 2.0 * math.pi
    diff = diff - two_pi * torch.round(diff / two_pi) * angle_mask
    derivative = filter_alpha * derivative + (1.0 - filter_alpha) / dt * diff
    step = dt * errors
    new_integral = integral + step
    raw = -(k_p * errors + k_i * new_integral + k_d * derivative)
    if anti_windup:
        raw, new_integral = _anti_windup(
            raw, errors, integral, new_integral, step, k_i, wrench_limit
        )
    wrench = raw.clamp(-wrench_limit, wrench_limit)
    return wrench, new_integral, derivative


def _anti_windup(raw, errors, integral, new_integral, step, k_i, wrench_limit):
    """Conditional integration and integrator clamp: ``(raw output, integral)``."""
    # conditional integration: freeze the integrator where the output is saturated
    # and integrating pushes it further (raw and errors of opposite signs).
    freeze = (raw.abs() > wrench_limit) & (raw * errors < 0)
    new_integral = torch.where(freeze, integral, new_integral)
    raw = torch.where(freeze, raw + k_i * step, raw)
    z_max = wrench_limit / k_i
    clamped = new_integral.clamp(-z_max, z_max)
    raw = raw + k_i * (new_integral - clamped)
    return raw, clamped


def pole_placement_pid_step(
    poles: torch.Tensor,
    errors: torch.Tensor,
    integral: torch.Tensor,
    derivative: torch.Tensor,
    prev_error: torch.Tensor,
    inertia: torch.Tensor,
    wrench_limit: torch.Tensor,
    angle_mask: torch.Tensor,
    *,
    dt: float,
    filter_alpha: float,
    tau_min: float,
    tau_max: float,
    anti_windup: bool = True,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """Poles -> gains -> one PID step (pure; the kernel of :class:`PolePlacementPID`).

    Poles are clamped to ``[tau_min, tau_max]`` first.

    Returns:
        ``(wrench, integral, derivative, poles)`` (the clamped poles).

    Examples:
        >>> z = torch.zeros(1, 6)
        >>> one = torch.ones(6)
        >>> w, *_ = pole_placement_pid_step(torch.ones(1, 18), z, z, z, z, one, one, 0 * one,
        ...     dt=0.05, filter_alpha=0.0, tau_min=0.025, tau_max=3.338)
        >>> w.tolist()
        [[0.0, 0.0, 0.0, 0.0, 0.0, 0.0]]
    """
    poles = poles.clamp(tau_min, tau_max)
    k_p, k_i, k_d = pole_placement_gains(poles, inertia)
    wrench, integral, derivative = pid_control(
        errors,
        integral,
        derivative,
        prev_error,
        k_p,
        k_i,
        k_d,
        dt=dt,
        filter_alpha=filter_alpha,
        wrench_limit=wrench_limit,
        angle_mask=angle_mask,
        anti_windup=anti_windup,
    )
    return wrench, integral, derivative, poles


def residual_poles(
    action: torch.Tensor,
    base_poles: torch.Tensor,
    *,
    scale: float,
    tau_min: float,
    tau_max: float,
) -> torch.Tensor:
    """Poles of the residual modes: ``clamp(base_poles * exp(scale * clamp(a, -1, 1)),
    tau_min, tau_max)`` (``a = 0``: ``base_poles`` exactly).

    Args:
        action: ``[..., 18]``, or ``[..., 6]`` (``"residual_dof"``: one factor for the
            three poles of each DoF), in [-1, 1] (finite values outside are clamped).
        base_poles: ``[18]`` time constants (s), e.g. the tuned fixed PID's.
        scale: ``kappa`` > 0, a number or a tensor broadcasting with the 18 poles.
        tau_min, tau_max: pole bounds (s).

    Examples:
        >>> base, kw = torch.full((18,), 0.5), dict(scale=math.log(3), tau_min=0.025, tau_max=3.338)
        >>> bool(torch.equal(residual_poles(torch.zeros(1, 18), base, **kw), base.expand(1, 18)))
        True
        >>> per_dof = residual_poles(torch.tensor([[1.0, 0, 0, 0, 0, 0]]), base, **kw)
        >>> [round(x, 4) for x in per_dof[0, :4].tolist()]
        [1.5, 1.5, 1.5, 0.5]
    """
    action = action.clamp(-1.0, 1.0)
    if action.shape[-1] == NUM_DOF:
        action = action.repeat_interleave(POLES_PER_DOF, dim=-1)
    poles = base_poles * torch.exp(scale * action)
    return poles.clamp(tau_min, tau_max)


def action_dim(action_mode: str) -> int:
    """The size of the policy's action in ``action_mode`` (18 poles, 18 or 6 residuals).

    Examples:
        >>> [action_dim(m) for m in ACTION_MODES]
        [18, 18, 6]
    """
    if action_mode not in ACTION_MODES:
        raise ValueError(
            f"action_mode must be one of {ACTION_MODES}, got {action_mode!r}"
        )
    return RESIDUAL_ACTION_DIMS.get(action_mode, NUM_POLES)


def pid_state_specs(keys, like: Composite, dtype: torch.dtype) -> dict:
    """``Unbounded`` ``[*like.shape, 6]`` specs of a PID transform's state ``keys``.

    Examples:
        >>> sorted(pid_state_specs(PID_STATE_KEYS, Composite(shape=(2,)), torch.float32))
        ['pid_derivative', 'pid_integral', 'pid_prev_error']
    """
    shape = (*like.shape, NUM_DOF)
    return {
        key: Unbounded(shape=shape, dtype=dtype, device=like.device) for key in keys
    }


def bounded_action_input_spec(
    input_spec: Composite, *, action_key, low: float, high: float, dim: int, state_keys
) -> Composite:
    """``input_spec`` (a copy) with a ``Bounded`` ``[..., dim]`` action in
    ``[low, high]`` and the PID state ``state_keys`` in the state spec.

    Examples:
        >>> spec = Composite(full_action_spec=Composite(action=Unbounded((2, 6)),
        ...     shape=(2,)), shape=(2,))
        >>> out = bounded_action_input_spec(spec, action_key="action", low=0.0, high=1.0,
        ...     dim=18, state_keys=PID_STATE_KEYS)
        >>> out["full_action_spec", "action"].shape, len(out["full_state_spec"].keys())
        (torch.Size([2, 18]), 3)
    """
    input_spec = input_spec.clone()
    action_spec = input_spec["full_action_spec"]
    leaf = action_spec[action_key]
    action_spec[action_key] = Bounded(
        low=low,
        high=high,
        shape=(*action_spec.shape, dim),
        dtype=leaf.dtype,
        device=leaf.device,
    )
    state_spec = input_spec.get("full_state_spec", None)
    if state_spec is None:
        state_spec = Composite(shape=input_spec.shape, device=input_spec.device)
    state_spec.update(pid_state_specs(state_keys, state_spec, leaf.dtype))
    input_spec["full_state_spec"] = state_spec
    return input_spec


def reset_pid_state(
    tensordict: TensorDictBase | None,
    tensordict_reset: TensorDictBase,
    fresh: dict[str, torch.Tensor],
    *,
    batch_dims: int,
) -> TensorDictBase:
    """A PID transform's ``_reset``: sets each state key of ``fresh`` in
    ``tensordict_reset``, its fresh value in the environments ``tensordict["_reset"]``
    marks and the old one in the others (a full reset without ``"_reset"``).

    ``batch_dims`` is the number of batch dimensions of the state (its last one is the
    DoF dimension).

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> old = TensorDict({"i": torch.ones(3, 6), "_reset": torch.tensor(
        ...     [[True], [False], [True]])}, [3])
        >>> new = reset_pid_state(old, TensorDict({}, [3]), {"i": torch.zeros(3, 6)},
        ...     batch_dims=1)
        >>> new["i"][:, 0].tolist()
        [0.0, 1.0, 0.0]
    """
    reset = tensordict.get("_reset", None) if tensordict is not None else None
    for key, value in fresh.items():
        old = tensordict.get(key, None) if tensordict is not None else None
        if reset is not None and old is not None and not bool(reset.all()):
            value = torch.where(reset.reshape(*reset.shape[:batch_dims], 1), value, old)
        tensordict_reset.set(key, value)
    return tensordict_reset


def buffer_like(module: torch.nn.Module, name: str, like: torch.Tensor) -> torch.Tensor:
    """The module's buffer ``name`` in ``like``'s dtype and device, converted (and kept)
    on first use."""
    buf = getattr(module, name)
    if buf.dtype != like.dtype or buf.device != like.device:
        buf = buf.to(device=like.device, dtype=like.dtype)
        setattr(module, name, buf)
    return buf


def _check_limits(inertia, wrench_limit, dt, config) -> tuple:
    """The PID's ``inertia``, ``wrench_limit`` (as float64 [6]), ``dt`` and ``config``, checked."""
    inertia = _as_float64(inertia).flatten()
    wrench_limit = _as_float64(wrench_limit).flatten()
    if inertia.numel() != NUM_DOF or not bool((inertia > 0).all()):
        raise ValueError(f"inertia must be 6 positive values, got {inertia.tolist()}")
    if wrench_limit.numel() != NUM_DOF or not bool((wrench_limit > 0).all()):
        raise ValueError(
            f"wrench_limit must be 6 positive values, got {wrench_limit.tolist()}"
        )
    if not dt > 0:
        raise ValueError(f"dt must be > 0, got {dt}")
    if not isinstance(config, PIDConfig):
        raise TypeError(f"config must be a PIDConfig, got {type(config).__name__}")
    return inertia, wrench_limit


def _check_residual(action_mode, base_poles, residual_scale, config):
    """The residual modes' ``base_poles`` (float64 [18]; None in ``"absolute"``), checked."""
    if action_mode not in RESIDUAL_ACTION_DIMS:
        if base_poles is not None:
            raise ValueError("base_poles is used by the residual action modes only")
        return None
    if base_poles is None:
        raise ValueError(
            f"action_mode={action_mode!r} needs base_poles (18 time constants, e.g. "
            "fixed_pid_poles())"
        )
    base_poles = _as_float64(base_poles).flatten()
    if base_poles.numel() != NUM_POLES or not bool(
        ((base_poles >= config.tau_min) & (base_poles <= config.tau_max)).all()
    ):
        raise ValueError(
            f"base_poles must be 18 values in [{config.tau_min:g}, {config.tau_max:g}], "
            f"got {base_poles.tolist()}"
        )
    return base_poles


def residual_scales(residual_scale) -> float | torch.Tensor:
    """``kappa`` checked: a number > 0, or per DoF (6 values, each for its three poles) or
    per pole (18 values) as a float64 ``[18]`` tensor.

    Examples:
        >>> residual_scales(0.5)
        0.5
        >>> residual_scales([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])[:4].tolist()
        [0.1, 0.1, 0.1, 0.2]
    """
    if isinstance(residual_scale, (int, float)) and not isinstance(
        residual_scale, bool
    ):
        check_number("residual_scale", residual_scale, low=0.0, low_open=True)
        return float(residual_scale)
    scale = _as_float64(residual_scale).flatten()
    if scale.numel() not in (NUM_DOF, NUM_POLES) or not bool(
        (torch.isfinite(scale) & (scale > 0)).all()
    ):
        raise ValueError(
            "residual_scale must be a number > 0, or 6 (one per DoF) or 18 (one per pole) "
            f"finite numbers > 0, got {scale.tolist()}"
        )
    if scale.numel() == NUM_DOF:
        scale = scale.repeat_interleave(POLES_PER_DOF)
    return scale


def _allowed_actions(action_mode: str, config: PIDConfig) -> str:
    """What a valid action is, for the error message of a NaN or inf action."""
    if action_mode == "absolute":
        return (
            f"pole time constants in [{config.tau_min:g}, {config.tau_max:g}] s "
            f"(finite values outside are clamped to it)"
        )
    return "residual actions in [-1, 1] (finite values outside are clamped to it)"


class PolePlacementPID(Transform):
    """TorchRL transform: the policy's 18 poles in, the PID's body wrench out.

    ``"action"`` ``[N, 18]`` (``Bounded`` in ``[tau_min, tau_max]``, s) becomes the base
    env's ``"action"`` ``[N, 6]``, the body wrench (FRD; N, N m). The state lives under
    :data:`PID_STATE_KEYS`, the applied poles under :data:`POLES_KEY`. Out-of-range
    actions are clamped; a NaN or inf action raises ``ValueError`` before any state
    changes (:guide:`docs/design-notes.md#envs-pid`).

    Args:
        inertia: effective inertia per DoF ``diag(M_RB + M_A)``, 6 values (kg, kg m^2).
        wrench_limit: per-axis output limits, 6 values (N, N m), e.g.
            :attr:`~torchrl_bier.envs.RexROV2Params.max_axis_wrench`.
        dt: control step (s).
        config: :class:`PIDConfig` (bounds, filter, anti-windup).
        error_key, action_key: keys of the errors ``[N, 6]`` and of the action.
        compile: run :func:`pole_placement_pid_step` through ``torch.compile``.
        action_mode: one of :data:`ACTION_MODES`: ``"absolute"`` (the paper's poles),
            ``"residual"`` (``a`` in ``[-1, 1]^18``) or ``"residual_dof"`` (``a`` in
            ``[-1, 1]^6``): :func:`residual_poles`.
        base_poles, residual_scale: the residual modes only: the 18 time constants of
            ``a = 0`` (required) and ``kappa`` > 0 (default ``ln 3``): one number, or 6
            (per DoF) or 18 (per pole) numbers (:func:`residual_scales`).

    Raises:
        ValueError, TypeError: an invalid size, bound, ``dt``, ``config`` or mode.

    Examples:
        >>> from torchrl_bier.envs import make_uuv_env
        >>> env = make_uuv_env("train", num_envs=2, seed=0)
        >>> td = env.reset().set("action", torch.full((2, 18), 1.0))
        >>> env.step(td)["next", "applied_wrench"].shape
        torch.Size([2, 6])
    """

    def __init__(
        self,
        *,
        inertia: Sequence[float] | torch.Tensor,
        wrench_limit: Sequence[float] | torch.Tensor,
        dt: float = 0.05,
        config: PIDConfig = DEFAULT_PID_CONFIG,
        error_key: str = "errors",
        action_key: str = "action",
        compile: bool = False,
        action_mode: str = "absolute",
        base_poles: Sequence[float] | torch.Tensor | None = None,
        residual_scale: float = DEFAULT_RESIDUAL_SCALE,
    ):
        super().__init__(
            in_keys=[], out_keys=[], in_keys_inv=[action_key], out_keys_inv=[action_key]
        )
        inertia, wrench_limit = _check_limits(inertia, wrench_limit, dt, config)
        self.action_dim = action_dim(action_mode)
        base_poles = _check_residual(action_mode, base_poles, residual_scale, config)
        scale = (
            residual_scales(residual_scale)
            if base_poles is not None
            else float(residual_scale)
        )
        self.action_mode = action_mode
        self.residual_scale = scale
        self.config = config
        self.dt = float(dt)
        self.error_key = error_key
        self.action_key = action_key
        tf = config.derivative_filter_time
        self.filter_alpha = math.exp(-self.dt / tf) if tf > 0 else 0.0
        angle_mask = torch.zeros(NUM_DOF, dtype=torch.float64)
        angle_mask[list(config.angle_dofs)] = 1.0
        self.compile = bool(compile)
        self.validate_action = True
        self._allowed_poles = _allowed_actions(action_mode, config)
        self._kernel = (
            torch.compile(pole_placement_pid_step, dynamic=False)
            if compile
            else pole_placement_pid_step
        )
        self.register_buffer("inertia", inertia)
        self.register_buffer("wrench_limit", wrench_limit)
        self.register_buffer("angle_mask", angle_mask)
        if base_poles is not None:
            self.register_buffer("base_poles", base_poles)
        if isinstance(scale, torch.Tensor):  # per-DoF / per-pole kappa
            self.register_buffer("residual_scale_poles", scale)

    # ----------------------------------------------------------------- specs
    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        error_spec = observation_spec.get(self.error_key, None)
        dtype = (
            error_spec.dtype if error_spec is not None else torch.get_default_dtype()
        )
        observation_spec.update(
            pid_state_specs(PID_STATE_KEYS, observation_spec, dtype)
        )
        return observation_spec

    def transform_input_spec(self, input_spec: Composite) -> Composite:
        absolute = self.action_mode == "absolute"
        return bounded_action_input_spec(
            input_spec,
            action_key=self.action_key,
            low=self.config.tau_min if absolute else -1.0,
            high=self.config.tau_max if absolute else 1.0,
            dim=self.action_dim,
            state_keys=PID_STATE_KEYS,
        )

    # ------------------------------------------------------------ transforms

    def _scale_like(self, like: torch.Tensor) -> float | torch.Tensor:
        """``kappa``: the number, or the per-pole buffer on ``like``'s device and dtype."""
        if isinstance(self.residual_scale, torch.Tensor):
            return buffer_like(self, "residual_scale_poles", like)
        return self.residual_scale

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        poles = tensordict.get(self.action_key, None)
        if poles is None:
            if self.missing_tolerance:
                return tensordict
            raise KeyError(f"'{self.action_key}' not found in {tensordict}")
        if poles.shape[-1] != self.action_dim:
            raise ValueError(
                f"PolePlacementPID ({self.action_mode!r}) expects {self.action_key!r} with "
                f"{self.action_dim} values in the last dimension, got shape "
                f"{tuple(poles.shape)}"
            )
        if self.validate_action:
            check_finite(poles, name=repr(self.action_key), allowed=self._allowed_poles)
        errors = tensordict.get(self.error_key)
        if self.action_mode in RESIDUAL_ACTION_DIMS:
            poles = residual_poles(
                poles.to(errors.dtype),
                buffer_like(self, "base_poles", errors),
                scale=self._scale_like(errors),
                tau_min=self.config.tau_min,
                tau_max=self.config.tau_max,
            )
        integral = tensordict.get(PID_STATE_KEYS[0])
        derivative = tensordict.get(PID_STATE_KEYS[1])
        prev_error = tensordict.get(PID_STATE_KEYS[2])
        inertia = buffer_like(self, "inertia", errors)
        limit = buffer_like(self, "wrench_limit", errors)
        angle_mask = buffer_like(self, "angle_mask", errors)
        wrench, integral, derivative, poles = self._kernel(
            poles,
            errors,
            integral,
            derivative,
            prev_error,
            inertia,
            limit,
            angle_mask,
            dt=self.dt,
            filter_alpha=self.filter_alpha,
            tau_min=self.config.tau_min,
            tau_max=self.config.tau_max,
            anti_windup=self.config.anti_windup,
        )
        tensordict.set(POLES_KEY, poles)
        tensordict.set(self.action_key, wrench)
        tensordict.set(PID_STATE_KEYS[0], integral)
        tensordict.set(PID_STATE_KEYS[1], derivative)
        tensordict.set(PID_STATE_KEYS[2], errors)
        return tensordict

    def _step(
        self, tensordict: TensorDictBase, next_tensordict: TensorDictBase
    ) -> TensorDictBase:
        for key in PID_STATE_KEYS:
            next_tensordict.set(key, tensordict.get(key))
        return next_tensordict

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        errors = tensordict_reset.get(self.error_key)
        zeros = torch.zeros_like(errors)
        fresh = dict(zip(PID_STATE_KEYS, (zeros, zeros, errors), strict=True))
        return reset_pid_state(
            tensordict, tensordict_reset, fresh, batch_dims=errors.ndim - 1
        )

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Maps poles to the wrench on a TensorDict holding the errors and the PID state."""
        return self._inv_call(tensordict)
