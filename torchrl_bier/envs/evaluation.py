"""Evaluation of a controller on a scenario: the paper's section-VII metrics, batched.

Definitions (reading of the spec, section 6), per episode, over the steps ``t = 1..T`` of that
episode (the states after each action; an episode ends at termination or truncation):

- ``rmse = sqrt(mean_t e_L2(t)^2)``;
- ``norm_return = mean_t r_t / C1 = mean_t exp(-(C2 e_L2(t))^2)`` (success bonus excluded), in [0, 1].

The scenario table reports the mean RMSE over episodes and the mean +- std of the normalised
return. :func:`evaluate_controller` runs every episode in one batched environment by default;
each environment runs exactly one episode, and the steps after its end are masked out.
"""
from __future__ import annotations

import math
import zlib
from collections.abc import Callable

import torch
from tensordict import TensorDictBase
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from torchrl_bier.envs.pid import NUM_POLES, PIDConfig
from torchrl_bier.envs.scenarios import get_scenario
from torchrl_bier.envs.task import UUVTaskConfig

__all__ = ["episode_rmse", "normalised_return", "evaluate_controller", "run_episodes"]

Controller = torch.Tensor | Callable[[TensorDictBase], TensorDictBase]


def _masked_mean(values: torch.Tensor, mask: torch.Tensor, dim: int) -> torch.Tensor:
    mask = mask.to(values.dtype)
    count = mask.sum(dim)
    if bool((count == 0).any()):
        raise ValueError("mask must select at least one step of every episode")
    return (values * mask).sum(dim) / count


def episode_rmse(e_l2: torch.Tensor, mask: torch.Tensor | None = None, *, dim: int = -1) -> torch.Tensor:
    """Episode RMSE ``sqrt(mean over the episode's steps of e_L2^2)`` (pure).

    Args:
        e_l2: per-step ``e_L2``, time along ``dim`` (e.g. ``[num_episodes, T]``; squeeze a trailing
            singleton first).
        mask: same shape, True on the steps that belong to the episode (None: all).
        dim: the time dimension.

    Examples:
        >>> import torch
        >>> e = torch.tensor([[3.0, 4.0, 100.0]])
        >>> m = torch.tensor([[True, True, False]])
        >>> round(float(episode_rmse(e, m)), 4)  # sqrt((9 + 16) / 2)
        3.5355
    """
    if mask is None:
        mask = torch.ones_like(e_l2, dtype=torch.bool)
    return _masked_mean(e_l2.square(), mask, dim).sqrt()


def normalised_return(
    e_l2: torch.Tensor,
    mask: torch.Tensor | None = None,
    *,
    c2: float = UUVTaskConfig.error_scale,
    dim: int = -1,
) -> torch.Tensor:
    """Normalised episode return ``mean_t exp(-(C2 e_L2)^2)`` = mean of ``r_t / C1``, bonus excluded.

    Args:
        e_l2: per-step ``e_L2``, time along ``dim``.
        mask: same shape, True on the episode's steps (None: all).
        c2: the reward's ``C2``.
        dim: the time dimension.

    Examples:
        >>> import torch
        >>> normalised_return(torch.zeros(2, 5)).tolist()
        [1.0, 1.0]
    """
    if mask is None:
        mask = torch.ones_like(e_l2, dtype=torch.bool)
    return _masked_mean(torch.exp(-(c2 * e_l2).square()), mask, dim)


def _pole_policy(poles: torch.Tensor, env: EnvBase) -> Callable[[TensorDictBase], TensorDictBase]:
    spec = env.full_action_spec["action"]
    poles = torch.as_tensor(poles)
    if poles.shape[-1] != NUM_POLES or poles.ndim > 2:
        raise ValueError(f"controller poles must have shape [18] or [num_envs, 18], got {tuple(poles.shape)}")
    lo, hi = PIDConfig.tau_min, PIDConfig.tau_max
    if not bool(((poles >= lo) & (poles <= hi)).all()):
        raise ValueError(f"controller poles must lie in [{lo}, {hi}], got {poles.tolist()}")
    action = poles.to(device=spec.device, dtype=spec.dtype).expand(spec.shape).contiguous()

    def policy(td: TensorDictBase) -> TensorDictBase:
        td.set("action", action)
        return td

    return policy


def run_episodes(env: EnvBase, controller: Controller, *, max_steps: int | None = None) -> dict:
    """Run one episode in every environment of a batched env (pure w.r.t. the env's RNG state).

    Args:
        env: a :func:`~torchrl_bier.envs.make_uuv_env` environment with ``batch_size=[N]``.
        controller: poles ``[18]`` or ``[N, 18]`` (fixed PID), or a callable that writes
            ``"action"`` into a TensorDict (run under ``torch.no_grad`` and deterministic
            exploration).
        max_steps: horizon (default: the base env's ``max_episode_steps``).

    Returns:
        dict of per-episode tensors ``[N]``: ``rmse``, ``norm_return``, ``success`` (bool),
        ``length`` (steps).

    Examples:
        >>> import torch
        >>> from torchrl_bier.envs import make_uuv_env
        >>> env = make_uuv_env("train", num_envs=2, seed=0)
        >>> out = run_episodes(env, torch.full((18,), 1.0), max_steps=5)
        >>> out["length"].tolist()
        [5, 5]
    """
    if max_steps is None:
        max_steps = int(env.base_env.max_episode_steps)
    if max_steps < 1:
        raise ValueError(f"max_steps must be >= 1, got {max_steps}")
    policy = _pole_policy(controller, env) if isinstance(controller, torch.Tensor) else controller
    (n,) = env.batch_size
    device = env.device
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        td = env.reset()
        dtype = td.get("e_l2").dtype
        e_hist = torch.zeros(n, max_steps, dtype=dtype, device=device)
        m_hist = torch.zeros(n, max_steps, dtype=torch.bool, device=device)
        active = torch.ones(n, dtype=torch.bool, device=device)
        success = torch.zeros(n, dtype=torch.bool, device=device)
        for t in range(max_steps):
            td = policy(td)
            td = env.step(td)
            nxt = td.get("next")
            e_hist[:, t] = nxt.get("e_l2").reshape(n)
            m_hist[:, t] = active
            success |= active & nxt.get("success").reshape(n)
            active = active & ~nxt.get("done").reshape(n)
            if not bool(active.any()):
                break
            td = env.step_mdp(td)
    return {
        "rmse": episode_rmse(e_hist, m_hist),
        "norm_return": normalised_return(e_hist, m_hist),
        "success": success,
        "length": m_hist.sum(-1),
    }


def evaluate_controller(
    controller: Controller,
    *,
    scenario: str,
    num_episodes: int = 500,
    seed: int = 0,
    device: str | torch.device = "cpu",
    num_envs: int | None = None,
    dtype: torch.dtype = torch.float32,
    **env_kwargs,
) -> dict:
    """Score a controller on a scenario: mean RMSE and normalised return +- std over K episodes.

    Args:
        controller: 18 fixed poles (tensor), or a callable TensorDict -> TensorDict writing
            ``"action"`` (e.g. a deterministic TorchRL actor reading ``"observation"``).
        scenario: ``"train"``, ``"baseline"`` or ``"s1"`` .. ``"s6"``.
        num_episodes: K.
        seed: seed of the evaluation (same seed and scenario -> same episodes). The environment's
            seed is derived from ``seed`` and the scenario's name, so that scenarios with the same
            distribution (``"baseline"`` and ``"s2"``, "new draws") get different episodes.
        device, dtype: of the environment.
        num_envs: environments run together (default: all K in one batch); the episodes are run
            in ``ceil(K / num_envs)`` consecutive batches.
        **env_kwargs: forwarded to :func:`~torchrl_bier.envs.make_uuv_env`, e.g.
            ``normalize_observation=True`` for a policy trained on normalised observations.
        **env_kwargs: forwarded to :func:`~torchrl_bier.envs.make_uuv_env` (e.g.
            ``normalize_observation=True`` for a policy trained on normalised observations).

    Returns:
        dict with floats ``rmse_mean, rmse_std, norm_return_mean, norm_return_std,
        success_rate``, ints ``num_episodes`` and ``seed``, plus per-episode tensors ``rmse``,
        ``norm_return`` (``[K]``). Standard deviations are over episodes (population, ddof 0).

    Examples:
        >>> import torch
        >>> from torchrl_bier.envs import fixed_pid_poles
        >>> out = evaluate_controller(fixed_pid_poles(), scenario="s1", num_episodes=4)
        >>> sorted(k for k in out if not isinstance(out[k], torch.Tensor))
        ['norm_return_mean', 'norm_return_std', 'num_episodes', 'rmse_mean', 'rmse_std', 'seed', 'success_rate']
    """
    from torchrl_bier.envs.factory import make_uuv_env

    if not (isinstance(num_episodes, int) and num_episodes >= 1):
        raise ValueError(f"num_episodes must be an int >= 1, got {num_episodes}")
    if num_envs is not None and not (isinstance(num_envs, int) and num_envs >= 1):
        raise ValueError(f"num_envs must be None or an int >= 1, got {num_envs}")
    batch = num_episodes if num_envs is None else min(num_envs, num_episodes)
    name = get_scenario(scenario).name
    env_seed = (int(seed) * 1_000_003 + zlib.crc32(name.encode())) % (2**63 - 1)
    env = make_uuv_env(scenario, num_envs=batch, device=device, seed=env_seed, dtype=dtype, **env_kwargs)
    chunks = []
    for _ in range(math.ceil(num_episodes / batch)):
        chunks.append(run_episodes(env, controller))
    env.close()
    rmse = torch.cat([c["rmse"] for c in chunks])[:num_episodes]
    ret = torch.cat([c["norm_return"] for c in chunks])[:num_episodes]
    success = torch.cat([c["success"] for c in chunks])[:num_episodes]
    std = (lambda x: float(x.std(unbiased=False))) if num_episodes > 1 else (lambda x: 0.0)
    return {
        "rmse_mean": float(rmse.mean()),
        "rmse_std": std(rmse),
        "norm_return_mean": float(ret.mean()),
        "norm_return_std": std(ret),
        "success_rate": float(success.float().mean()),
        "num_episodes": num_episodes,
        "seed": seed,
        "rmse": rmse,
        "norm_return": ret,
    }
