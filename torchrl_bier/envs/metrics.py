"""Evaluation of a controller on a scenario: the paper's section-VII metrics, batched.

Per episode, over its steps ``t = 1..T`` (the states after each action): two readings of
the RMSE (:func:`episode_rmse`, :func:`mean_step_rmse`), the normalised return
(:func:`normalised_return`, in [0, 1]), success and :func:`time_to_success` (0.05 s
steps). Every episode runs the full 500-step horizon by default, all in one batched env;
the readings: :guide:`docs/design-notes.md#envs-metrics`. Beside them, the control effort and
smoothness of the delivered wrench (:mod:`~torchrl_bier.envs.control_quality`;
:guide:`docs/design-notes.md#metrics-control-quality`).
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Callable

import torch
from tensordict import TensorDictBase
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from torchrl_bier.checks import check_bool, check_int
from torchrl_bier.envs.control_quality import (
    FORCE_DOFS,
    MOMENT_DOFS,
    STEADY_STATE_WINDOW,
    frequency_score,
    thruster_power,
    wrench_effort,
    wrench_rate,
)
from torchrl_bier.envs.factory import make_uuv_env
from torchrl_bier.envs.pid import NUM_POLES
from torchrl_bier.envs.scenarios import get_scenario
from torchrl_bier.envs.task import UUVTaskConfig

__all__ = [
    "episode_rmse",
    "mean_step_rmse",
    "normalised_return",
    "time_to_success",
    "evaluate_controller",
    "run_episodes",
    "scenario_seed",
    "NUM_ERRORS",
    "CONTROL_QUALITY_METRICS",
    "control_quality_summary",
]

Controller = torch.Tensor | Callable[[TensorDictBase], TensorDictBase]

#: Number of tracking-error components (``[u - v_x, v, w, phi, theta, psi]``).
NUM_ERRORS = 6
#: The DoF names of the per-DoF control-quality keys (``wrench_rate_u_mean``, ...).
DOF_NAMES = ("u", "v", "w", "phi", "theta", "psi")
#: :func:`evaluate_controller`'s control-quality summary keys (means over the episodes):
#: effort (mean ``|W|`` over the force DoFs, N, and over the moment DoFs, N m), the
#: thruster-power proxy, the steady-state mean ``|dW|`` per step of each DoF, their
#: largest force and moment ones, and the frequency score (mean over the DoFs).
CONTROL_QUALITY_METRICS = (
    "effort_force_mean",
    "effort_moment_mean",
    "thruster_power_mean",
    *(f"wrench_rate_{d}_mean" for d in DOF_NAMES),
    "wrench_rate_force_max",
    "wrench_rate_moment_max",
    "frequency_score_mean",
)


def _masked_mean(values: torch.Tensor, mask: torch.Tensor, dim: int) -> torch.Tensor:
    mask = mask.to(values.dtype)
    count = mask.sum(dim)
    if bool((count == 0).any()):
        raise ValueError("mask must select at least one step of every episode")
    return (values * mask).sum(dim) / count


def episode_rmse(
    e_l2: torch.Tensor, mask: torch.Tensor | None = None, *, dim: int = -1
) -> torch.Tensor:
    """Episode RMSE, reading (a): ``sqrt(mean over the episode's steps of e_L2^2)`` (pure).

    Args:
        e_l2: per-step ``e_L2``, time along ``dim`` (e.g. ``[num_episodes, T]``).
        mask: same shape, True on the episode's steps (None: all).
        dim: the time dimension.

    Examples:
        >>> e = torch.tensor([[3.0, 4.0, 100.0]])
        >>> m = torch.tensor([[True, True, False]])
        >>> round(float(episode_rmse(e, m)), 4)  # sqrt((9 + 16) / 2)
        3.5355
    """
    if mask is None:
        mask = torch.ones_like(e_l2, dtype=torch.bool)
    return _masked_mean(e_l2.square(), mask, dim).sqrt()


def mean_step_rmse(
    e_l2: torch.Tensor,
    mask: torch.Tensor | None = None,
    *,
    num_components: int = NUM_ERRORS,
    dim: int = -1,
) -> torch.Tensor:
    """Episode RMSE, reading (b): ``mean_t e_L2(t) / sqrt(num_components)``, the mean over
    steps of the per-step RMSE over the error components (pure).

    Args:
        e_l2, mask, dim: as :func:`episode_rmse`.
        num_components: the number of error components behind ``e_L2`` (6).

    Examples:
        >>> e = torch.tensor([[6.0**0.5, 3 * 6.0**0.5, 100.0]])
        >>> m = torch.tensor([[True, True, False]])
        >>> round(float(mean_step_rmse(e, m)), 4)  # (1 + 3) / 2
        2.0
    """
    check_int("num_components", num_components, minimum=1)
    if mask is None:
        mask = torch.ones_like(e_l2, dtype=torch.bool)
    return _masked_mean(e_l2, mask, dim) / math.sqrt(num_components)


def normalised_return(
    e_l2: torch.Tensor,
    mask: torch.Tensor | None = None,
    *,
    c2: float = UUVTaskConfig.error_scale,
    dim: int = -1,
) -> torch.Tensor:
    """Normalised episode return ``mean_t exp(-(C2 e_L2)^2)`` = mean of ``r_t / C1``, no bonus.

    Args:
        e_l2, mask, dim: as :func:`episode_rmse`.
        c2: the reward's ``C2``.

    Examples:
        >>> normalised_return(torch.zeros(2, 5)).tolist()
        [1.0, 1.0]
    """
    if mask is None:
        mask = torch.ones_like(e_l2, dtype=torch.bool)
    return _masked_mean(torch.exp(-(c2 * e_l2).square()), mask, dim)


def time_to_success(
    success: torch.Tensor, mask: torch.Tensor | None = None, *, dim: int = -1
) -> torch.Tensor:
    """First step (counted from 1) at which ``success`` holds within the episode, ``-1``
    if never (pure).

    Args:
        success: per-step success condition (bool), time along ``dim``.
        mask, dim: as :func:`episode_rmse`.

    Examples:
        >>> s = torch.tensor([[False, False, True, True], [False] * 4, [False, False, False, True]])
        >>> m = torch.tensor([[True] * 4, [True] * 4, [True, True, True, False]])
        >>> time_to_success(s, m).tolist()
        [3, -1, -1]
    """
    if mask is not None:
        success = success & mask
    success = success.movedim(dim, -1)
    steps = torch.arange(1, success.shape[-1] + 1, device=success.device).expand(
        success.shape
    )
    first = torch.where(
        success, steps, torch.full_like(steps, success.shape[-1] + 1)
    ).amin(-1)
    return torch.where(success.any(-1), first, torch.full_like(first, -1))


def _pole_policy(
    poles: torch.Tensor, env: EnvBase
) -> Callable[[TensorDictBase], TensorDictBase]:
    spec = env.full_action_spec["action"]
    poles = torch.as_tensor(poles)
    if poles.shape[-1] != NUM_POLES or poles.ndim > 2:
        raise ValueError(
            f"controller poles must have shape [18] or [num_envs, 18], got {tuple(poles.shape)}"
        )
    # poles, or residual actions in [-1, 1]
    lo, hi = float(spec.space.low.min()), float(spec.space.high.max())
    if not bool(((poles >= lo) & (poles <= hi)).all()):
        raise ValueError(
            f"controller poles must lie in [{lo}, {hi}] (the env's action bounds), got "
            f"{poles.tolist()}"
        )
    action = (
        poles.to(device=spec.device, dtype=spec.dtype).expand(spec.shape).contiguous()
    )

    def policy(td: TensorDictBase) -> TensorDictBase:
        td.set("action", action)
        return td

    return policy


def run_episodes(
    env: EnvBase,
    controller: Controller,
    *,
    max_steps: int | None = None,
    terminate_on_success: bool = False,
    smoothness_window: tuple[int, int] = STEADY_STATE_WINDOW,
) -> dict:
    """Run one episode in every environment of a batched env (pure w.r.t. the env's RNG state).

    Args:
        env: a :func:`~torchrl_bier.envs.make_uuv_env` environment, ``batch_size=[N]``.
        controller: poles ``[18]`` or ``[N, 18]`` (fixed PID), or a callable writing
            ``"action"`` into a TensorDict (run under no_grad, deterministic
            exploration).
        max_steps: horizon (default: the base env's ``max_episode_steps``).
        terminate_on_success: ``False`` (default): episodes end only at the horizon;
            ``True``: also at their success step (:guide:`docs/design-notes.md#envs-metrics`).
        smoothness_window: steps ``(start, stop)`` (from 1, both included) of the
            steady state the smoothness is measured on (default steps 200..500).

    Returns:
        dict of ``[N]`` tensors: ``rmse``, ``rmse_step``, ``norm_return``, ``return``
        (sum of the rewards, bonus included), ``success`` (bool), ``time_to_success``
        (int64, first step from 1; -1 if never), ``length`` (steps),
        ``thruster_power``; and ``[N, 6]`` per DoF: ``effort`` (mean ``|W|`` over the
        episode), ``wrench_rate`` and ``frequency_score`` (steady state; NaN for an
        episode that does not run through the window)
        (:mod:`~torchrl_bier.envs.control_quality`).

    Raises:
        ValueError: ``max_steps < 1``, or a window not ``1 <= start < stop``.

    Examples:
        >>> env = make_uuv_env("train", num_envs=2, seed=0)
        >>> out = run_episodes(env, torch.full((18,), 1.0), max_steps=5)
        >>> out["length"].tolist(), out["time_to_success"].tolist()
        ([5, 5], [-1, -1])
    """
    if max_steps is None:
        max_steps = int(env.base_env.max_episode_steps)
    if max_steps < 1:
        raise ValueError(f"max_steps must be >= 1, got {max_steps}")
    check_bool("terminate_on_success", terminate_on_success)
    _check_window(smoothness_window)
    return _run_episodes(
        env, controller, max_steps, terminate_on_success, smoothness_window
    )


def _check_window(window) -> None:
    if len(window) != 2:
        raise ValueError(f"smoothness_window must be (start, stop), got {window!r}")
    check_int("smoothness_window start", window[0], minimum=1)
    check_int("smoothness_window stop", window[1], minimum=window[0] + 1)


def _run_episodes(
    env: EnvBase,
    controller: Controller,
    max_steps: int,
    terminate_on_success: bool,
    window: tuple[int, int] = STEADY_STATE_WINDOW,
) -> dict:
    """:func:`run_episodes` on checked arguments."""
    policy = (
        _pole_policy(controller, env)
        if isinstance(controller, torch.Tensor)
        else controller
    )
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        e_hist, r_hist, s_hist, m_hist, w_hist = _rollout(
            env, policy, max_steps, terminate_on_success
        )
    return {
        **_control_quality(env, w_hist, m_hist, window),
        "rmse": episode_rmse(e_hist, m_hist),
        "rmse_step": mean_step_rmse(e_hist, m_hist),
        "norm_return": normalised_return(e_hist, m_hist),
        "return": (r_hist * m_hist).sum(-1),
        "success": (s_hist & m_hist).any(-1),
        "time_to_success": time_to_success(s_hist, m_hist),
        "length": m_hist.sum(-1),
    }


def _rollout(env: EnvBase, policy, max_steps: int, terminate_on_success: bool):
    """One episode per env: ``[N, max_steps]`` e_L2, reward, success and episode mask."""
    (n,) = env.batch_size
    device = env.device
    horizon = int(env.base_env.max_episode_steps)
    td = env.reset()
    dtype = td.get("e_l2").dtype
    e_hist = torch.zeros(n, max_steps, dtype=dtype, device=device)
    r_hist = torch.zeros(n, max_steps, dtype=dtype, device=device)
    s_hist = torch.zeros(n, max_steps, dtype=torch.bool, device=device)
    m_hist = torch.zeros(n, max_steps, dtype=torch.bool, device=device)
    w_hist = torch.zeros(n, max_steps, 6, dtype=dtype, device=device)
    active = torch.ones(n, dtype=torch.bool, device=device)
    for t in range(max_steps):
        td = policy(td)
        td = env.step(td)
        nxt = td.get("next")
        e_hist[:, t] = nxt.get("e_l2").reshape(n)
        r_hist[:, t] = nxt.get("reward").reshape(n)
        s_hist[:, t] = nxt.get("success").reshape(n)
        m_hist[:, t] = active
        w_hist[:, t] = nxt.get("applied_wrench").reshape(n, 6)
        # the horizon ends an episode, whatever the env's own termination; success
        # too on request
        ended = nxt.get("truncated").reshape(n) | (
            nxt.get("step_count").reshape(n) >= horizon
        )
        if terminate_on_success:
            ended = ended | nxt.get("done").reshape(n) | s_hist[:, t]
        active = active & ~ended
        if not bool(active.any()):
            break
        td = env.step_mdp(td)
    return e_hist, r_hist, s_hist, m_hist, w_hist


def _control_quality(env: EnvBase, w_hist, m_hist, window) -> dict:
    """The per-episode effort and smoothness of :func:`run_episodes` (see there)."""
    params = env.base_env.params
    tam_pinv = torch.linalg.pinv(
        torch.tensor(params.thruster_allocation_matrix.copy(), dtype=torch.float64)
    )
    # the effort is a mean over the episode's own steps: the steps past its end are
    # zeroed, then the mean over all steps rescaled
    mask = m_hist[..., None].to(w_hist.dtype)
    scale = w_hist.shape[-2] / mask.sum(-2).clamp_min(1)
    effort = wrench_effort(w_hist * mask) * scale
    power = thruster_power((w_hist * mask).double(), tam_pinv, float(params.max_thrust))
    power = power * scale[..., 0].double()
    start, stop = window
    nan = torch.full_like(effort, float("nan"))
    if w_hist.shape[-2] < stop:  # no episode runs through the window
        rate, score = nan, nan
    else:
        covered = m_hist[:, start - 1 : stop].all(-1)[:, None]
        rate = torch.where(covered, wrench_rate(w_hist, window), nan)
        score = torch.where(covered, frequency_score(w_hist, window), nan)
    return {
        "effort": effort,
        "thruster_power": power.to(w_hist.dtype),
        "wrench_rate": rate,
        "frequency_score": score,
    }


def scenario_seed(seed: int, scenario: str) -> int:
    """The environment seed of :func:`evaluate_controller`'s episodes of ``scenario`` for ``seed``
    (scenarios with the same distribution, ``"baseline"`` and ``"s2"``, get different
    ones).

    Examples:
        >>> scenario_seed(0, "train") == scenario_seed(0, "train") != scenario_seed(0, "s2")
        True
    """
    return (int(seed) * 1_000_003 + zlib.crc32(str(scenario).encode())) % (2**63 - 1)


def evaluate_controller(
    controller: Controller,
    *,
    scenario: str,
    num_episodes: int = 500,
    seed: int = 0,
    device: str | torch.device = "cpu",
    num_envs: int | None = None,
    dtype: torch.dtype = torch.float32,
    terminate_on_success: bool = False,
    smoothness_window: tuple[int, int] = STEADY_STATE_WINDOW,
    env_factory: Callable[..., EnvBase] | None = None,
    **env_kwargs,
) -> dict:
    """Score a controller on a scenario over K episodes: both RMSEs, normalised return, success.

    Args:
        controller: as :func:`run_episodes` (18 poles, or a callable writing ``"action"``).
        scenario: a name of :data:`~torchrl_bier.envs.scenarios.SCENARIOS`.
        num_episodes: K >= 1.
        num_envs: run together (default: all K).
        device, dtype: of the env.
        seed: same seed and scenario -> same episodes (:func:`scenario_seed`).
        terminate_on_success: ``False`` (default, the Table-1 metric): full 500-step
            horizon; ``True``: episodes end at success, as in training.
        smoothness_window: as :func:`run_episodes`.
        env_factory: builds the env from the scenario and the keywords above (default
            :func:`~torchrl_bier.envs.make_uuv_env`).
        **env_kwargs: forwarded to it.

    Returns:
        dict: floats ``{m}_mean`` and ``{m}_std`` (over episodes, ddof 0) for ``m`` in
        ``rmse, rmse_step, norm_return, return, time_to_success`` (steps; NaN if no
        success), ``success_rate``; the :data:`CONTROL_QUALITY_METRICS` (NaN where no
        episode runs through the steady-state window); ``terminate_on_success``,
        ``num_episodes``, ``seed`` and the ``[K]`` tensors of :func:`run_episodes`.

    Examples:
        >>> from torchrl_bier.envs import fixed_pid_poles
        >>> out = evaluate_controller(fixed_pid_poles(), scenario="s1", num_episodes=4)
        >>> out["length"].tolist(), 0.0 <= out["norm_return_mean"] <= 1.0  # full horizon
        ([500, 500, 500, 500], True)
    """
    batch = _check_evaluation(num_episodes, num_envs, terminate_on_success)
    _check_window(smoothness_window)
    env = (make_uuv_env if env_factory is None else env_factory)(
        scenario,
        num_envs=batch,
        device=device,
        seed=scenario_seed(seed, get_scenario(scenario).name),
        dtype=dtype,
        terminate_on_success=terminate_on_success,
        **env_kwargs,
    )
    per_episode = _episodes(
        env, controller, num_episodes, batch, terminate_on_success, smoothness_window
    )
    return _result(per_episode, terminate_on_success, num_episodes, seed)


def _check_evaluation(num_episodes, num_envs, terminate_on_success) -> int:
    """The checked arguments' batch size: ``num_envs`` (at most K) or K."""
    check_int("num_episodes", num_episodes, minimum=1)
    if num_envs is not None:
        check_int("num_envs", num_envs, minimum=1)
    check_bool("terminate_on_success", terminate_on_success)
    return num_episodes if num_envs is None else min(num_envs, num_episodes)


def _episodes(
    env, controller, num_episodes, batch, terminate_on_success, window
) -> dict:
    """K episodes in chunks of ``batch``: the ``[K]`` tensors of :func:`run_episodes`."""
    horizon = int(env.base_env.max_episode_steps)
    chunks = [
        _run_episodes(env, controller, horizon, terminate_on_success, window)
        for _ in range(math.ceil(num_episodes / batch))
    ]
    env.close()
    return {k: torch.cat([c[k] for c in chunks])[:num_episodes] for k in chunks[0]}


def _result(per_episode: dict, terminate_on_success, num_episodes, seed) -> dict:
    """:func:`evaluate_controller`'s dict: the summary, the settings, the episodes."""
    std = (
        (lambda x: float(x.double().std(unbiased=False)))
        if num_episodes > 1
        else (lambda x: 0.0)
    )
    tts = per_episode["time_to_success"]
    tts = tts[tts >= 0].double()
    out = {}
    for key in ("rmse", "rmse_step", "norm_return", "return"):
        out[f"{key}_mean"] = float(per_episode[key].double().mean())
        out[f"{key}_std"] = std(per_episode[key])
    out["success_rate"] = float(per_episode["success"].double().mean())
    out["time_to_success_mean"] = float(tts.mean()) if len(tts) else math.nan
    out["time_to_success_std"] = (
        float(tts.std(unbiased=False)) if len(tts) else math.nan
    )
    out.update(control_quality_summary(per_episode))
    out.update(
        terminate_on_success=terminate_on_success, num_episodes=num_episodes, seed=seed
    )
    out.update(per_episode)
    return out


def control_quality_summary(per_episode: dict) -> dict[str, float]:
    """The :data:`CONTROL_QUALITY_METRICS` of :func:`run_episodes`' per-episode output:
    means over the episodes (the steady-state ones over the episodes that run through
    the window; NaN if none does).

    Examples:
        >>> k = dict(effort=torch.tensor([[1.0, 2, 3, 4, 5, 6]]),
        ...     thruster_power=torch.tensor([0.5]), frequency_score=torch.full((1, 6), 0.1),
        ...     wrench_rate=torch.tensor([[10.0, 20, 30, 1, 2, 3]]))
        >>> out = control_quality_summary(k)
        >>> out["effort_force_mean"], out["wrench_rate_force_max"], out["wrench_rate_psi_mean"]
        (2.0, 30.0, 3.0)
    """
    effort = per_episode["effort"].double().mean(0)
    rate = per_episode["wrench_rate"].double().nanmean(0)
    out = {
        "effort_force_mean": float(effort[list(FORCE_DOFS)].mean()),
        "effort_moment_mean": float(effort[list(MOMENT_DOFS)].mean()),
        "thruster_power_mean": float(per_episode["thruster_power"].double().mean()),
    }
    out.update(
        {
            f"wrench_rate_{d}_mean": float(r)
            for d, r in zip(DOF_NAMES, rate, strict=True)
        }
    )
    out["wrench_rate_force_max"] = float(rate[list(FORCE_DOFS)].max())
    out["wrench_rate_moment_max"] = float(rate[list(MOMENT_DOFS)].max())
    out["frequency_score_mean"] = float(
        per_episode["frequency_score"].double().nanmean()
    )
    return out
