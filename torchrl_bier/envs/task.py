"""The paper's velocity-tracking task: its constants in one place and its pure functions.

Chaffre et al. (2023), section V: set point ``x_ref = [v_x, 0, 0, 0, 0, 0]`` on
``[u, v, w, phi, theta, psi]``; reward ``C1 exp(-(C2 e_L2)^2)``; when every ``|e_i| <= chi``
for ``success_steps`` consecutive steps the step pays ``success_bonus`` (instead of the tracking
reward: "otherwise the reward r(s_t) is generated"; ``success_reward="add"`` pays both) and the
episode ends; episodes are truncated after ``max_episode_steps`` control steps of ``control_dt``
seconds.
"""
from __future__ import annotations

import dataclasses
from typing import NamedTuple

import torch

from torchrl_bier.envs.geometry import wrap_angle

__all__ = ["SUCCESS_REWARDS", "TaskStepOutput", "UUVTaskConfig", "tracking_errors", "tracking_reward", "reward_from_error", "update_in_threshold_steps"]

#: Allowed values of :attr:`UUVTaskConfig.success_reward`.
SUCCESS_REWARDS = ("replace", "add")


@dataclasses.dataclass(frozen=True)
class UUVTaskConfig:
    """Constants of the UUV tracking task (section V of the paper).

    Keyword Args:
        reward_scale: C1 (40).
        error_scale: C2 (10).
        success_bonus: reward of the success step (1000).
        success_reward: what the success step pays. ``"replace"`` (default, the paper: "a reward
            r_success is granted; otherwise the reward r(s_t) is generated"): ``success_bonus``
            alone. ``"add"`` (the earlier reading of this package): the step's tracking reward
            plus ``success_bonus``, i.e. ``C1 exp(-(C2 e_L2)^2) + success_bonus``.
        success_threshold: chi, bound on every |e_i| (0.05; absolute, in m/s and rad).
        success_steps: consecutive in-threshold steps for success (100).
        max_episode_steps: truncation horizon (500 steps = 25 s).
        control_dt: control step (0.05 s).
        initial_depth: start depth, NED z (40 m).

    Examples:
        >>> cfg = UUVTaskConfig()
        >>> cfg.reward_scale, cfg.error_scale, cfg.max_episode_steps, cfg.success_reward
        (40.0, 10.0, 500, 'replace')
    """

    reward_scale: float = 40.0
    error_scale: float = 10.0
    success_bonus: float = 1000.0
    success_reward: str = "replace"
    success_threshold: float = 0.05
    success_steps: int = 100
    max_episode_steps: int = 500
    control_dt: float = 0.05
    initial_depth: float = 40.0

    def __post_init__(self) -> None:
        checks = {
            "reward_scale": (self.reward_scale > 0, "> 0"),
            "error_scale": (self.error_scale > 0, "> 0"),
            "success_bonus": (self.success_bonus >= 0, ">= 0"),
            "success_reward": (self.success_reward in SUCCESS_REWARDS, f"one of {SUCCESS_REWARDS}"),
            "success_threshold": (self.success_threshold > 0, "> 0"),
            "success_steps": (int(self.success_steps) == self.success_steps and self.success_steps >= 1,
                              "an integer >= 1"),
            "max_episode_steps": (int(self.max_episode_steps) == self.max_episode_steps
                                  and self.max_episode_steps >= 1, "an integer >= 1"),
            "control_dt": (self.control_dt > 0, "> 0"),
        }
        for name, (ok, allowed) in checks.items():
            if not ok:
                raise ValueError(f"UUVTaskConfig.{name}={getattr(self, name)!r} is invalid: expected {allowed}.")


def tracking_errors(eta: torch.Tensor, nu: torch.Tensor, setpoint: torch.Tensor) -> torch.Tensor:
    """``e = [u - v_x, v, w, phi, theta, psi]`` with angles wrapped to (-pi, pi] -> [..., 6].

    Args:
        eta: [..., 6] (NED position, Euler angles). nu: [..., 6] body velocity. setpoint: [..., 1].

    Examples:
        >>> tracking_errors(torch.zeros(6), torch.tensor([0.5, 0, 0, 0, 0, 0]), torch.tensor([0.3]))
        tensor([0.2000, 0.0000, 0.0000, 0.0000, 0.0000, 0.0000])
    """
    return torch.cat([nu[..., :1] - setpoint, nu[..., 1:3], wrap_angle(eta[..., 3:6])], -1)


def update_in_threshold_steps(errors: torch.Tensor, in_threshold_steps: torch.Tensor,
                              threshold: float) -> torch.Tensor:
    """Consecutive in-threshold counter: ``+1`` if every ``|e_i| <= threshold`` else ``0``.

    Examples:
        >>> update_in_threshold_steps(torch.tensor([[0.01, 0.0], [0.1, 0.0]]), torch.tensor([[3], [3]]), 0.05)
        tensor([[4],
                [0]])
    """
    inside = (errors.abs() <= threshold).all(-1, keepdim=True)
    return torch.where(inside, in_threshold_steps + 1, torch.zeros_like(in_threshold_steps))


def tracking_reward(e_l2: torch.Tensor, success: torch.Tensor, config: UUVTaskConfig) -> torch.Tensor:
    """The reward of a step: ``success_bonus`` on a success step, ``C1 exp(-(C2 e_L2)^2)`` otherwise.

    With ``config.success_reward == "add"`` a success step pays ``C1 exp(-(C2 e_L2)^2) + success_bonus``.

    Examples:
        >>> e, success = torch.tensor([0.0, 0.1]), torch.tensor([False, True])
        >>> [round(x, 3) for x in tracking_reward(e, success, UUVTaskConfig()).tolist()]
        [40.0, 1000.0]
        >>> [round(x, 3) for x in tracking_reward(e, success, UUVTaskConfig(success_reward="add")).tolist()]
        [40.0, 1014.715]
    """
    return reward_from_error(e_l2, success, reward_scale=config.reward_scale, error_scale=config.error_scale,
                             success_bonus=config.success_bonus,
                             add_success_bonus=config.success_reward == "add")


def reward_from_error(e_l2: torch.Tensor, success: torch.Tensor, *, reward_scale: float, error_scale: float,
                      success_bonus: float, add_success_bonus: bool = False) -> torch.Tensor:
    """:func:`tracking_reward` with the constants given as numbers (what compiled kernels take).

    ``add_success_bonus=False`` is ``success_reward="replace"`` (the success step pays
    ``success_bonus`` alone), ``True`` is ``"add"``.

    Examples:
        >>> kw = dict(reward_scale=40.0, error_scale=10.0, success_bonus=1000.0)
        >>> reward_from_error(torch.tensor([0.0, 0.0]), torch.tensor([True, False]), **kw)
        tensor([1000.,   40.])
        >>> reward_from_error(torch.tensor([0.0]), torch.tensor([True]), add_success_bonus=True, **kw)
        tensor([1040.])
    """
    r = reward_scale * torch.exp(-(error_scale * e_l2) ** 2)
    if add_success_bonus:
        return r + success_bonus * success.to(r.dtype)
    return torch.where(success, torch.full_like(r, success_bonus), r)


class TaskStepOutput(NamedTuple):
    """Everything one environment step produces (all [N, k])."""

    eta: torch.Tensor
    nu: torch.Tensor
    omega: torch.Tensor
    current_ned: torch.Tensor
    applied_wrench: torch.Tensor
    step_count: torch.Tensor
    in_threshold_steps: torch.Tensor
    errors: torch.Tensor
    e_l2: torch.Tensor
    success: torch.Tensor
    reward: torch.Tensor
    terminated: torch.Tensor
    truncated: torch.Tensor
    done: torch.Tensor
