"""The paper's observation ``o_t`` (42) and state ``s_t = [o_t; o_{t-1}; o_{t-1} - o_t]`` (126).

``o_t`` (paper eq. 20), in the order of :data:`OBSERVATION_LAYOUT`: ``a_{t-1}`` (the 18
poles applied at the previous step, s), Euler angles (rad, wrapped), linear and angular
body velocity, the wrench delivered over the last step (N, N m), the 6 errors, ``e_L2``,
``d_rate = (e_L2(t) - e_L2(t-1)) / dt`` (1/s; 0 at a reset) and ``delta_chi``
(consecutive in-threshold steps / ``success_steps``, in [0, 1]). Raw values by default
(``normalize``: :guide:`docs/design-notes.md#envs-observation`). Two options widen the state
(off by default, :func:`extended_state_size`): ``frames > 2`` appends the earlier
``o_{t-2}, ..., o_{t-frames+1}``, ``integral_scale`` appends the PID's integral state
``z_t`` per DoF times the scale (:guide:`docs/design-notes.md#envs-observation-options`).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from torchrl.data import Composite, Unbounded
from torchrl.envs.transforms import Transform

from torchrl_bier.checks import check_int
from torchrl_bier.envs.pid import (
    NUM_POLES,
    PID_STATE_KEYS,
    POLES_KEY,
    PIDConfig,
    _as_float64,
    buffer_like,
)

__all__ = [
    "OBSERVATION_LAYOUT",
    "OBSERVATION_SIZE",
    "STATE_SIZE",
    "UUVObservation",
    "extended_state_size",
    "observation_vector",
    "state_vector",
    "uuv_state_step",
]

#: Slices of ``o_t`` by name.
OBSERVATION_LAYOUT: dict[str, slice] = {
    "prev_action": slice(0, 18),
    "euler": slice(18, 21),
    "linear_velocity": slice(21, 24),
    "angular_velocity": slice(24, 27),
    "applied_wrench": slice(27, 33),
    "errors": slice(33, 39),
    "e_l2": slice(39, 40),
    "d_rate": slice(40, 41),
    "delta_chi": slice(41, 42),
}
OBSERVATION_SIZE = 42
STATE_SIZE = 3 * OBSERVATION_SIZE


def observation_vector(
    *,
    prev_action: torch.Tensor,
    eta: torch.Tensor,
    nu: torch.Tensor,
    applied_wrench: torch.Tensor,
    errors: torch.Tensor,
    e_l2: torch.Tensor,
    prev_e_l2: torch.Tensor,
    in_threshold_steps: torch.Tensor,
    dt: float,
    success_steps: int,
) -> torch.Tensor:
    """Assemble ``o_t`` ``[..., 42]`` (pure; layout in :data:`OBSERVATION_LAYOUT`).

    Args:
        prev_action: ``[..., 18]`` poles of the previous step (possibly normalised by
            the caller).
        applied_wrench: ``[..., 6]`` delivered wrench (possibly normalised by the caller).
        eta: ``[..., 6]`` NED position and Euler angles.
        nu: ``[..., 6]`` body velocities ``u, v, w, p, q, r``.
        errors: ``[..., 6]``.
        e_l2: ``[..., 1]``.
        prev_e_l2: ``[..., 1]`` the previous step's ``e_L2`` (``e_l2`` at a reset).
        in_threshold_steps: ``[..., 1]`` consecutive in-threshold steps.
        dt: control step (s), for ``d_rate``.
        success_steps: steps that make ``delta_chi = 1``.

    Examples:
        >>> z = torch.zeros(6)
        >>> o = observation_vector(prev_action=torch.ones(18), eta=z, nu=z, applied_wrench=z,
        ...     errors=z, e_l2=torch.ones(1), prev_e_l2=torch.full((1,), 0.5),
        ...     in_threshold_steps=torch.full((1,), 50.0), dt=0.05, success_steps=100)
        >>> o.shape, float(o[40]), float(o[41])
        (torch.Size([42]), 10.0, 0.5)
    """
    dtype = errors.dtype
    d_rate = (e_l2 - prev_e_l2) / dt
    delta_chi = (in_threshold_steps.to(dtype) / success_steps).clamp(0.0, 1.0)
    parts = [prev_action, eta[..., 3:6], nu, applied_wrench, errors, e_l2, d_rate]
    return torch.cat([*parts, delta_chi], dim=-1)


def state_vector(o_t: torch.Tensor, o_prev: torch.Tensor) -> torch.Tensor:
    """``s_t = [o_t; o_{t-1}; o_{t-1} - o_t]`` ``[..., 126]`` (pure).

    Examples:
        >>> state_vector(torch.ones(2), torch.zeros(2)).tolist()
        [1.0, 1.0, 0.0, 0.0, -1.0, -1.0]
    """
    return torch.cat([o_t, o_prev, o_prev - o_t], dim=-1)


def uuv_state_step(
    prev_state: torch.Tensor,
    poles: torch.Tensor,
    eta: torch.Tensor,
    nu: torch.Tensor,
    applied_wrench: torch.Tensor,
    errors: torch.Tensor,
    e_l2: torch.Tensor,
    in_threshold_steps: torch.Tensor,
    *,
    dt: float,
    success_steps: int,
) -> torch.Tensor:
    """``s_{t+1}`` from ``s_t`` (``o_t``: its first 42 entries) and the step's outputs (pure;
    the kernel of :class:`UUVObservation`).

    Examples:
        >>> z = torch.zeros(6)
        >>> s = uuv_state_step(torch.zeros(126), torch.ones(18), z, z, z, z,
        ...     torch.full((1,), 0.1), torch.zeros(1), dt=0.05, success_steps=100)
        >>> s.shape, round(float(s[40]), 4)
        (torch.Size([126]), 2.0)
    """
    o_prev = prev_state[..., :OBSERVATION_SIZE]
    o_t = observation_vector(
        prev_action=poles,
        eta=eta,
        nu=nu,
        applied_wrench=applied_wrench,
        errors=errors,
        e_l2=e_l2,
        prev_e_l2=o_prev[..., 39:40],
        in_threshold_steps=in_threshold_steps,
        dt=dt,
        success_steps=success_steps,
    )
    return state_vector(o_t, o_prev)


def extended_state_size(frames: int = 2, integral: bool = False) -> int:
    """The width of :class:`UUVObservation`'s state: 126, plus 42 per frame beyond two,
    plus 6 with the integral state.

    Examples:
        >>> extended_state_size(), extended_state_size(20), extended_state_size(2, True)
        (126, 882, 132)
    """
    check_int("frames", frames, minimum=2)
    return STATE_SIZE + OBSERVATION_SIZE * (frames - 2) + (6 if integral else 0)


def _history(prev_state: torch.Tensor, frames: int) -> torch.Tensor:
    """``[o_{t-1}, ..., o_{t-frames+2}]`` of ``prev_state`` (``s_t``): the earlier frames
    of ``s_{t+1}``."""
    o_prev = prev_state[..., OBSERVATION_SIZE : 2 * OBSERVATION_SIZE]
    older = prev_state[..., STATE_SIZE : STATE_SIZE + OBSERVATION_SIZE * (frames - 3)]
    return torch.cat([o_prev, older], dim=-1)


def _check_default_action(default_action, pole_low: float, pole_high: float):
    """The pole bounds and ``default_action`` (float64 [18]; mid-range if None), checked."""
    if not 0 < pole_low < pole_high:
        raise ValueError(
            f"pole bounds must satisfy 0 < pole_low < pole_high, got {pole_low}, {pole_high}"
        )
    if default_action is None:
        default_action = torch.full((NUM_POLES,), 0.5 * (pole_low + pole_high))
    default_action = _as_float64(default_action).flatten()
    if default_action.numel() != NUM_POLES or not bool(
        ((default_action >= pole_low) & (default_action <= pole_high)).all()
    ):
        raise ValueError(
            f"default_action must be 18 values in [{pole_low}, {pole_high}], "
            f"got {default_action.tolist()}"
        )
    return default_action


def _wrench_scale(normalize: bool, wrench_limit) -> torch.Tensor:
    """The divisor of the wrench entries (float64 [6]): ``wrench_limit`` or ones."""
    if not normalize:
        return torch.ones(6, dtype=torch.float64)
    if wrench_limit is None:
        raise ValueError(
            "wrench_limit (6 positive values) is required when normalize=True"
        )
    wrench_scale = _as_float64(wrench_limit).flatten()
    if wrench_scale.numel() != 6 or not bool((wrench_scale > 0).all()):
        raise ValueError(
            f"wrench_limit must be 6 positive values, got {wrench_scale.tolist()}"
        )
    return wrench_scale


class UUVObservation(Transform):
    """TorchRL transform writing the paper's state ``s_t`` (126) under ``"observation"``.

    Reads the base env's ``"eta"``, ``"nu"``, ``"applied_wrench"``, ``"errors"``,
    ``"e_l2"``, ``"in_threshold_steps"``, the applied poles (``poles_key``) and
    ``o_{t-1}`` (the previous ``"observation"``); the base env's keys pass through.

    Args:
        dt: control step (s), > 0.
        success_steps: steps that make ``delta_chi = 1``.
        pole_low, pole_high: pole bounds (s), ``0 < low < high``.
        default_action: ``a_{t-1}`` at a reset, 18 values in the bounds (None:
            mid-range).
        normalize: map poles to [-1, 1] and divide the wrench by ``wrench_limit`` (6
            positive values, then required); off by default (the paper's raw values).
        poles_key, out_key: where the applied poles are read and ``s_t`` written.
        compile: run the step kernel (:func:`uuv_state_step`) through ``torch.compile``.
        frames: observation frames in the state, ``>= 2`` (2: the paper's ``o_t``,
            ``o_{t-1}``); each one more appends an earlier ``o`` (repeats of ``o_0``
            after a reset).
        integral_scale: None (the paper's), or 6 positive values: append the PID's
            integral state ``"pid_integral"`` times them (``k_i / wrench_limit`` of the
            base poles in :func:`~torchrl_bier.envs.make_uuv_env`).

    Examples:
        >>> from torchrl_bier.envs import make_uuv_env
        >>> env = make_uuv_env("train", num_envs=3, seed=0)
        >>> env.reset()["observation"].shape
        torch.Size([3, 126])
    """

    def __init__(
        self,
        *,
        dt: float = 0.05,
        success_steps: int = 100,
        pole_low: float = PIDConfig.tau_min,
        pole_high: float = PIDConfig.tau_max,
        default_action: Sequence[float] | torch.Tensor | None = None,
        normalize: bool = False,
        wrench_limit: Sequence[float] | torch.Tensor | None = None,
        poles_key: str = POLES_KEY,
        out_key: str = "observation",
        compile: bool = False,
        frames: int = 2,
        integral_scale: Sequence[float] | torch.Tensor | None = None,
    ):
        super().__init__(in_keys=[], out_keys=[out_key])
        self.state_size = extended_state_size(frames, integral_scale is not None)
        self.frames = frames
        if not dt > 0:
            raise ValueError(f"dt must be > 0, got {dt}")
        check_int("success_steps", success_steps, minimum=1)
        default_action = _check_default_action(default_action, pole_low, pole_high)
        wrench_scale = _wrench_scale(normalize, wrench_limit)
        self.dt = float(dt)
        self.success_steps = success_steps
        self.pole_low = float(pole_low)
        self.pole_high = float(pole_high)
        self.normalize = bool(normalize)
        self.poles_key = poles_key
        self.out_key = out_key
        self.compile = bool(compile)
        self._kernel = (
            torch.compile(uuv_state_step, dynamic=False) if compile else uuv_state_step
        )
        self.register_buffer("default_action", default_action)
        self.register_buffer("inv_wrench_scale", wrench_scale.reciprocal())
        self.integral = integral_scale is not None
        if self.integral:
            integral_scale = _as_float64(integral_scale).flatten()
            if integral_scale.numel() != 6 or not bool((integral_scale > 0).all()):
                raise ValueError(
                    "integral_scale must be None or 6 positive values, got "
                    f"{integral_scale.tolist()}"
                )
            self.register_buffer("integral_scale", integral_scale)

    # ----------------------------------------------------------------- specs
    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        error_spec = observation_spec.get("errors", None)
        dtype = (
            error_spec.dtype if error_spec is not None else torch.get_default_dtype()
        )
        observation_spec[self.out_key] = Unbounded(
            shape=(*observation_spec.shape, self.state_size),
            dtype=dtype,
            device=observation_spec.device,
        )
        return observation_spec

    # ------------------------------------------------------------ transforms
    def _scale_poles(self, poles: torch.Tensor) -> torch.Tensor:
        if not self.normalize:
            return poles
        half = 0.5 * (self.pole_high - self.pole_low)
        return (poles - (self.pole_low + half)) / half

    def _o_t(
        self, data: TensorDictBase, poles: torch.Tensor, prev_e_l2: torch.Tensor | None
    ):
        errors = data.get("errors")
        e_l2 = data.get("e_l2")
        wrench = data.get("applied_wrench")
        if self.normalize:
            wrench = wrench * buffer_like(self, "inv_wrench_scale", wrench)
        return observation_vector(
            prev_action=self._scale_poles(poles.to(errors.dtype)),
            eta=data.get("eta"),
            nu=data.get("nu"),
            applied_wrench=wrench,
            errors=errors,
            e_l2=e_l2,
            prev_e_l2=e_l2 if prev_e_l2 is None else prev_e_l2,
            in_threshold_steps=data.get("in_threshold_steps"),
            dt=self.dt,
            success_steps=self.success_steps,
        )

    def _extras(
        self, data: TensorDictBase, state: torch.Tensor, prev: torch.Tensor | None
    ) -> torch.Tensor:
        """``state`` (the paper's ``s``) with the earlier frames (from ``prev``, the
        previous state; repeats of ``o`` when None) and the scaled integral appended."""
        parts = [state]
        if self.frames > 2:
            if prev is None:
                o_t = state[..., :OBSERVATION_SIZE]
                parts.append(o_t.repeat(*(1,) * (o_t.ndim - 1), self.frames - 2))
            else:
                parts.append(_history(prev, self.frames))
        if self.integral:
            integral = data.get(PID_STATE_KEYS[0])
            scale = buffer_like(self, "integral_scale", state)
            parts.append(integral.to(state.dtype) * scale)
        return torch.cat(parts, dim=-1) if len(parts) > 1 else state

    def _fresh_state(self, data: TensorDictBase, poles: torch.Tensor) -> torch.Tensor:
        o_t = self._o_t(data, poles, None)
        return self._extras(data, state_vector(o_t, o_t), None)

    def _step(
        self, tensordict: TensorDictBase, next_tensordict: TensorDictBase
    ) -> TensorDictBase:
        poles = tensordict.get(self.poles_key, None)
        if poles is None:
            poles = tensordict.get("action")
        prev_state = tensordict.get(self.out_key, None)
        if prev_state is None:
            next_tensordict.set(self.out_key, self._fresh_state(next_tensordict, poles))
            return next_tensordict
        errors = next_tensordict.get("errors")
        wrench = next_tensordict.get("applied_wrench")
        if self.normalize:
            wrench = wrench * buffer_like(self, "inv_wrench_scale", wrench)
        state = self._kernel(
            prev_state,
            self._scale_poles(poles.to(errors.dtype)),
            next_tensordict.get("eta"),
            next_tensordict.get("nu"),
            wrench,
            errors,
            next_tensordict.get("e_l2"),
            next_tensordict.get("in_threshold_steps"),
            dt=self.dt,
            success_steps=self.success_steps,
        )
        if self.frames > 2 or self.integral:
            state = self._extras(next_tensordict, state, prev_state)
        next_tensordict.set(self.out_key, state)
        return next_tensordict

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        errors = tensordict_reset.get("errors")
        default = buffer_like(self, "default_action", errors)
        poles = default.expand(*errors.shape[:-1], NUM_POLES)
        tensordict_reset.set(self.out_key, self._fresh_state(tensordict_reset, poles))
        return tensordict_reset

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Writes ``s_t`` for a tensordict holding the base env's keys (``o_{t-1} = o_t``)."""
        return self._reset(tensordict, tensordict)
