"""The paper's velocity-tracking task: its constants in one place and its pure functions.

Chaffre et al. (2023), section V: set point ``x_ref = [v_x, 0, 0, 0, 0, 0]`` on ``[u, v,
w, phi, theta, psi]``; reward ``C1 exp(-(C2 e_L2)^2)``; ``success_steps`` consecutive
steps with every ``|e_i| <= chi`` pay ``success_bonus``; episodes are truncated after
``max_episode_steps`` control steps of ``control_dt`` seconds; an optional cost on the
delivered wrench's step-to-step change (:func:`wrench_rate_cost`, ours, off by default).
What success does to the
episode (:data:`SUCCESS_MODES`), and why three readings: :guide:`docs/design-notes.md#envs-task`.
:func:`episode_rewards` is the naive per-step reference.
"""

from __future__ import annotations

import dataclasses

import torch

from torchrl_bier.envs.geometry import wrap_angle

__all__ = [
    "SUCCESS_MODES",
    "SUCCESS_REWARDS",
    "UUVTaskConfig",
    "episode_rewards",
    "perfect_tracking_value",
    "success_outcome",
    "tracking_errors",
    "tracking_reward",
    "reward_from_error",
    "update_in_threshold_steps",
    "wrench_rate_cost",
]

#: Allowed values of :attr:`UUVTaskConfig.success_reward`.
SUCCESS_REWARDS = ("replace", "add")
#: Allowed values of :attr:`UUVTaskConfig.success_mode` (see the module docstring).
SUCCESS_MODES = ("terminate", "continue", "terminal_value")


@dataclasses.dataclass(frozen=True)
class UUVTaskConfig:
    """Constants of the UUV tracking task (section V of the paper).

    Keyword Args:
        reward_scale: C1 (40).
        error_scale: C2 (10).
        success_bonus: reward of the success step (1000).
        success_reward: ``"replace"`` (default, the paper): the success step pays
            ``success_bonus`` alone; ``"add"``: ``C1 exp(-(C2 e_L2)^2) +
            success_bonus``.
        success_mode: one of :data:`SUCCESS_MODES`: ``"terminate"`` (default: the bonus,
            then the episode ends), ``"continue"`` (full horizon, the bonus at most once
            per episode) or ``"terminal_value"`` (the episode ends, paying the bonus
            plus the value of the steps left, :func:`perfect_tracking_value`).
        terminal_discount: ``"terminal_value"`` only: ``gamma`` in (0, 1] of that value
            (1, default: ``C1 x n``; ``< 1``: ``C1 sum_{k=1..n} gamma^k``).
        success_threshold: chi, bound on every ``|e_i|`` (0.05; absolute, in m/s and
            rad).
        success_steps: consecutive in-threshold steps for success (100).
        max_episode_steps: truncation horizon (500 steps = 25 s).
        control_dt: control step (0.05 s).
        initial_depth: start depth, NED z (40 m).
        wrench_rate_penalty: ``c >= 0`` (0, default: off; ours): each step's reward
            loses ``c x mean_d max(0, |W_t,d - W_t-1,d| / b - 1)``, the delivered
            wrench's change beyond ``b`` per step (:func:`wrench_rate_cost`), so that a
            learner feels the chatter the steady-state smoothness bound forbids.
        wrench_rate_bound: ``b > 0``, N per force DoF and N m per moment DoF (50, the
            smoothness bound).

    Examples:
        >>> from torchrl_bier.envs import UUVTaskConfig
        >>> cfg = UUVTaskConfig()
        >>> cfg.reward_scale, cfg.error_scale, cfg.max_episode_steps
        (40.0, 10.0, 500)
        >>> cfg.success_reward, cfg.success_mode
        ('replace', 'terminate')
    """

    reward_scale: float = 40.0
    error_scale: float = 10.0
    success_bonus: float = 1000.0
    success_reward: str = "replace"
    success_mode: str = "terminate"
    terminal_discount: float = 1.0
    success_threshold: float = 0.05
    success_steps: int = 100
    max_episode_steps: int = 500
    control_dt: float = 0.05
    initial_depth: float = 40.0
    wrench_rate_penalty: float = 0.0
    wrench_rate_bound: float = 50.0

    def __post_init__(self) -> None:
        checks = {
            "reward_scale": (self.reward_scale > 0, "> 0"),
            "error_scale": (self.error_scale > 0, "> 0"),
            "success_bonus": (self.success_bonus >= 0, ">= 0"),
            "success_reward": (
                self.success_reward in SUCCESS_REWARDS,
                f"one of {SUCCESS_REWARDS}",
            ),
            "success_mode": (
                self.success_mode in SUCCESS_MODES,
                f"one of {SUCCESS_MODES}",
            ),
            "terminal_discount": (
                0.0 < self.terminal_discount <= 1.0,
                "in (0, 1]",
            ),
            "success_threshold": (self.success_threshold > 0, "> 0"),
            "success_steps": (
                int(self.success_steps) == self.success_steps
                and self.success_steps >= 1,
                "an integer >= 1",
            ),
            "max_episode_steps": (
                int(self.max_episode_steps) == self.max_episode_steps
                and self.max_episode_steps >= 1,
                "an integer >= 1",
            ),
            "control_dt": (self.control_dt > 0, "> 0"),
            "wrench_rate_penalty": (self.wrench_rate_penalty >= 0, ">= 0"),
            "wrench_rate_bound": (self.wrench_rate_bound > 0, "> 0"),
        }
        for name, (ok, allowed) in checks.items():
            if not ok:
                raise ValueError(
                    f"UUVTaskConfig.{name}={getattr(self, name)!r} is invalid: expected {allowed}."
                )


def wrench_rate_cost(
    applied: torch.Tensor,
    previous: torch.Tensor,
    step_count: torch.Tensor,
    config: UUVTaskConfig,
) -> torch.Tensor:
    """The reward's cost on the wrench's change: ``c x mean_d max(0, |W - W_prev|_d / b - 1)``
    ``[..., 1]`` (``c = wrench_rate_penalty``, ``b = wrench_rate_bound``); 0 on an
    episode's first step (``step_count == 0`` before it: no previous wrench) and when
    ``c = 0``.

    Args:
        applied: ``[..., 6]`` the wrench delivered over this step.
        previous: ``[..., 6]`` the one of the step before.
        step_count: ``[..., 1]`` steps taken before this one.
        config: the task's constants.

    Examples:
        >>> cfg = UUVTaskConfig(wrench_rate_penalty=6.0)
        >>> w0, w1 = torch.zeros(2, 6), torch.tensor([[150.0, 0, 0, 0, 0, 0]] * 2)
        >>> wrench_rate_cost(w1, w0, torch.tensor([[3], [0]]), cfg).tolist()
        [[2.0], [0.0]]
    """
    if config.wrench_rate_penalty == 0:
        return torch.zeros_like(applied[..., :1])
    excess = ((applied - previous).abs() / config.wrench_rate_bound - 1.0).clamp_min(
        0.0
    )
    cost = config.wrench_rate_penalty * excess.mean(-1, keepdim=True)
    return torch.where(step_count > 0, cost, torch.zeros_like(cost))


def tracking_errors(
    eta: torch.Tensor, nu: torch.Tensor, setpoint: torch.Tensor
) -> torch.Tensor:
    """``e = [u - v_x, v, w, phi, theta, psi]`` with angles wrapped to (-pi, pi] -> [..., 6].

    Args:
        eta: [..., 6] (NED position, Euler angles).
        nu: [..., 6].
        setpoint: [..., 1].

    Examples:
        >>> tracking_errors(torch.zeros(6), torch.tensor([0.5, 0, 0, 0, 0, 0]), torch.tensor([0.3]))
        tensor([0.2000, 0.0000, 0.0000, 0.0000, 0.0000, 0.0000])
    """
    return torch.cat(
        [nu[..., :1] - setpoint, nu[..., 1:3], wrap_angle(eta[..., 3:6])], -1
    )


def update_in_threshold_steps(
    errors: torch.Tensor, in_threshold_steps: torch.Tensor, threshold: float
) -> torch.Tensor:
    """Consecutive in-threshold counter: ``+1`` if every ``|e_i| <= threshold`` else ``0``.

    Examples:
        >>> update_in_threshold_steps(torch.tensor([[0.01, 0.0], [0.1, 0.0]]),
        ...     torch.tensor([[3], [3]]), 0.05).tolist()
        [[4], [0]]
    """
    inside = (errors.abs() <= threshold).all(-1, keepdim=True)
    return torch.where(
        inside, in_threshold_steps + 1, torch.zeros_like(in_threshold_steps)
    )


def tracking_reward(
    e_l2: torch.Tensor,
    paid: torch.Tensor,
    config: UUVTaskConfig,
    *,
    steps_left: torch.Tensor | None = None,
) -> torch.Tensor:
    """The reward of a step: ``success_bonus`` where ``paid``, ``C1 exp(-(C2 e_L2)^2)`` elsewhere.

    ``success_reward="add"``: a paying step gets both. ``steps_left``
    (``"terminal_value"``): the bonus grows by :func:`perfect_tracking_value` of it
    (:func:`reward_from_error`).

    Examples:
        >>> e, success = torch.tensor([0.0, 0.1]), torch.tensor([False, True])
        >>> [round(x, 3) for x in tracking_reward(e, success, UUVTaskConfig()).tolist()]
        [40.0, 1000.0]
        >>> add = UUVTaskConfig(success_reward="add")
        >>> [round(x, 3) for x in tracking_reward(e, success, add).tolist()]
        [40.0, 1014.715]
    """
    return reward_from_error(
        e_l2,
        paid,
        reward_scale=config.reward_scale,
        error_scale=config.error_scale,
        success_bonus=config.success_bonus,
        add_success_bonus=config.success_reward == "add",
        steps_left=steps_left,
        terminal_discount=config.terminal_discount,
    )


def perfect_tracking_value(
    steps_left: torch.Tensor, *, reward_scale: float, discount: float = 1.0
) -> torch.Tensor:
    """``reward_scale x sum_{k=1..n} discount^k`` for ``n = steps_left``: what perfect tracking
    (``e = 0`` at every step) would still pay after the current step (closed form).

    Examples:
        >>> perfect_tracking_value(torch.tensor([0, 10]), reward_scale=40.0)
        tensor([  0., 400.])
        >>> v = perfect_tracking_value(torch.tensor([1, 2]), reward_scale=40.0, discount=0.5)
        >>> v.tolist()  # 40 x 0.5, 40 x (0.5 + 0.25)
        [20.0, 30.0]
    """
    n = steps_left
    if not n.is_floating_point():
        n = n.to(torch.get_default_dtype())
    if discount == 1.0:
        return reward_scale * n
    return reward_scale * discount * (1.0 - discount**n) / (1.0 - discount)


def reward_from_error(
    e_l2: torch.Tensor,
    paid: torch.Tensor,
    *,
    reward_scale: float,
    error_scale: float,
    success_bonus: float,
    add_success_bonus: bool = False,
    steps_left: torch.Tensor | None = None,
    terminal_discount: float = 1.0,
) -> torch.Tensor:
    """:func:`tracking_reward` with the constants given as numbers (what compiled kernels take).

    ``paid`` marks the steps that pay the bonus; ``add_success_bonus`` is
    ``success_reward="add"``; ``steps_left``: the bonus grows by
    :func:`perfect_tracking_value` (``terminal_discount``).

    Examples:
        >>> kw = dict(reward_scale=40.0, error_scale=10.0, success_bonus=1000.0)
        >>> reward_from_error(torch.tensor([0.0, 0.0]), torch.tensor([True, False]), **kw)
        tensor([1000.,   40.])
        >>> reward_from_error(torch.tensor([0.0]), torch.tensor([True]),
        ...     steps_left=torch.tensor([10]), **kw)
        tensor([1400.])
    """
    r = reward_scale * torch.exp(-((error_scale * e_l2) ** 2))
    bonus = torch.full_like(r, success_bonus)
    if steps_left is not None:
        bonus = bonus + perfect_tracking_value(
            steps_left.to(r.dtype),
            reward_scale=reward_scale,
            discount=terminal_discount,
        )
    if add_success_bonus:
        return r + bonus * paid.to(r.dtype)
    return torch.where(paid, bonus, r)


def success_outcome(
    in_threshold_steps: torch.Tensor,
    step_count: torch.Tensor,
    bonus_paid: torch.Tensor,
    *,
    success_steps: int,
    max_episode_steps: int,
    success_mode: str,
):
    """What success does at a step: ``(success, paid, terminated, truncated, bonus_paid)`` (bool).

    ``in_threshold_steps``, ``step_count``: the counters after the step; ``bonus_paid``:
    whether the episode paid its bonus before (``"continue"`` pays it once per episode);
    the returned one includes this step. Raises ``ValueError`` for an unknown mode.

    Examples:
        >>> t = torch.tensor
        >>> kw = dict(success_steps=100, max_episode_steps=500)
        >>> [x.item() for x in success_outcome(t(100), t(140), t(False),
        ...     success_mode="continue", **kw)]
        [True, True, False, False, True]
        >>> [x.item() for x in success_outcome(t(100), t(140), t(False),
        ...     success_mode="terminal_value", **kw)]
        [True, True, True, False, True]
    """
    success = in_threshold_steps >= success_steps
    at_horizon = step_count >= max_episode_steps
    if success_mode == "continue":
        paid = (in_threshold_steps == success_steps) & ~bonus_paid
        terminated, truncated = torch.zeros_like(success), at_horizon
    elif success_mode in ("terminate", "terminal_value"):
        paid, terminated, truncated = success, success, at_horizon & ~success
    else:
        raise ValueError(
            f"success_mode must be one of {SUCCESS_MODES}, got {success_mode!r}"
        )
    return success, paid, terminated, truncated, bonus_paid | paid


def episode_rewards(
    errors: torch.Tensor, config: UUVTaskConfig
) -> tuple[torch.Tensor, torch.Tensor]:
    """The rewards an episode pays under ``config``'s rule, step by step (the naive reference).

    Args:
        errors: ``[..., T, 6]`` errors after steps ``1 .. T`` (``T <=
            max_episode_steps``).
        config: the task (reward constants, ``success_mode``, ``success_reward``).

    Returns:
        ``(rewards [..., T], length [...])``: the rewards as paid, 0 after the episode
        has ended (at a terminating success or at the horizon); its steps within ``T``
        (int64).

    Raises:
        ValueError: ``T > max_episode_steps``.

    Examples:
        >>> cfg = UUVTaskConfig(success_steps=2, max_episode_steps=4)
        >>> still = torch.zeros(4, 6)
        >>> episode_rewards(still, cfg)[0].tolist()  # success at step 2 ends the episode
        [40.0, 1000.0, 0.0, 0.0]
        >>> [episode_rewards(still, dataclasses.replace(cfg, success_mode=m))[0].tolist()
        ...  for m in ("continue", "terminal_value")]
        [[40.0, 1000.0, 40.0, 40.0], [40.0, 1080.0, 0.0, 0.0]]
    """
    *batch, horizon, _ = errors.shape
    if horizon > config.max_episode_steps:
        raise ValueError(
            f"errors holds {horizon} steps, more than max_episode_steps={config.max_episode_steps}"
        )
    e_l2 = torch.linalg.vector_norm(errors, dim=-1)
    rewards = torch.zeros(*batch, horizon, dtype=errors.dtype)
    thr = torch.zeros(batch, dtype=torch.int64)
    paid_before = torch.zeros(batch, dtype=torch.bool)
    alive = torch.ones(batch, dtype=torch.bool)
    length = torch.zeros(batch, dtype=torch.int64)
    for t in range(horizon):
        r, thr, paid_before, ended = _reference_step(
            errors[..., t, :], e_l2[..., t], t + 1, thr, paid_before, config
        )
        rewards[..., t] = torch.where(alive, r, torch.zeros_like(r))
        length = length + alive.long()
        alive = alive & ~ended
    return rewards, length


def _reference_step(errors, e_l2, step, thr, paid_before, config: UUVTaskConfig):
    """One step of :func:`episode_rewards`: ``(reward, thr, bonus_paid, ended)``."""
    inside = (errors.abs() <= config.success_threshold).all(-1)
    thr = torch.where(inside, thr + 1, torch.zeros_like(thr))
    _, paid, terminated, truncated, paid_now = success_outcome(
        thr,
        torch.full_like(thr, step),
        paid_before,
        success_steps=config.success_steps,
        max_episode_steps=config.max_episode_steps,
        success_mode=config.success_mode,
    )
    steps_left = torch.full_like(thr, config.max_episode_steps - step)
    terminal_value = config.success_mode == "terminal_value"
    r = tracking_reward(
        e_l2, paid, config, steps_left=steps_left if terminal_value else None
    )
    return r, thr, paid_now, terminated | truncated
