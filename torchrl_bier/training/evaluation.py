"""Deterministic evaluation of trained policies and of the fixed-PID baseline (paper Table 1).

The UUV metrics are those of :func:`torchrl_bier.envs.evaluation.evaluate_controller`
(spec section 6): mean RMSE per step and normalised mean return +- std over K episodes, all
episodes of a scenario simulated together as one batched environment.

Examples:
    >>> from torchrl_bier.envs.baseline import fixed_pid_poles
    >>> rows = evaluate_table({"PID": fixed_pid_poles()}, scenarios=("s1",), num_episodes=4)
    >>> rows[0]["controller"], rows[0]["scenario"]
    ('PID', 's1')
"""
from __future__ import annotations

import csv
import os
from typing import Any, Callable, Iterable, Mapping

import torch
from tensordict import TensorDictBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from torchrl_bier.training.config import TrainConfig

TABLE_SCENARIOS = ("baseline", "s1", "s2", "s3", "s4", "s5", "s6")


def deterministic(actor: Callable[[TensorDictBase], TensorDictBase]):
    """Wraps a TorchRL actor so that it acts with its deterministic (mode) action."""

    def act(td: TensorDictBase) -> TensorDictBase:
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            return actor(td)

    return act


def evaluate_policy(actor, config: TrainConfig, *, num_episodes: int, seed: int,
                    scenario: str = "baseline") -> dict[str, float]:
    """Scores ``actor`` deterministically on the run's task; returns scalar metrics."""
    if config.is_uuv:
        from torchrl_bier.envs.evaluation import evaluate_controller

        res = evaluate_controller(deterministic(actor), scenario=scenario,
                                  num_episodes=num_episodes, seed=seed, device=config.device,
                                  normalize_observation=config.normalize_observation)
        return {k: float(res[k]) for k in ("rmse_mean", "rmse_std", "norm_return_mean",
                                           "norm_return_std", "success_rate")}
    return _evaluate_gym(actor, config, num_episodes=num_episodes, seed=seed)


def _evaluate_gym(actor, config: TrainConfig, *, num_episodes: int, seed: int) -> dict[str, float]:
    from torchrl_bier.training.tasks import make_task_env

    env = make_task_env(config, num_envs=1, seed=seed)
    returns = []
    policy = deterministic(actor)
    for _ in range(num_episodes):
        with torch.no_grad():
            roll = env.rollout(max_steps=100_000, policy=policy, break_when_any_done=True)
        returns.append(float(roll["next", "reward"].sum()))
    env.close()
    r = torch.tensor(returns, dtype=torch.float64)
    return {"return_mean": float(r.mean()), "return_std": float(r.std(unbiased=False))}


def evaluate_table(
    controllers: Mapping[str, Any],
    *,
    scenarios: Iterable[str] = TABLE_SCENARIOS,
    num_episodes: int = 500,
    seed: int = 0,
    device: str = "cpu",
    progress: bool = False,
) -> list[dict[str, Any]]:
    """Evaluates each controller (18 fixed poles or a callable policy) on each scenario.

    A value of ``controllers`` is a controller, or a ``(controller, env_kwargs)`` pair whose
    ``env_kwargs`` (e.g. ``{"normalize_observation": True}``, as the policy was trained) are
    forwarded to the evaluation environment. The same ``seed`` is used for every controller, so they face the same episodes (common
    random numbers). Returns one row per (controller, scenario).
    """
    from torchrl_bier.envs.evaluation import evaluate_controller

    rows = []
    pairs = [(name, sc) for name in controllers for sc in scenarios]
    iterator = pairs
    if progress:
        from tqdm.auto import tqdm

        iterator = tqdm(pairs, desc="evaluate", unit="scenario")
    for name, sc in iterator:
        controller, env_kwargs = controllers[name], {}
        if isinstance(controller, tuple):
            controller, env_kwargs = controller
        res = evaluate_controller(controller, scenario=sc, num_episodes=num_episodes,
                                  seed=seed, device=device, **env_kwargs)
        rows.append({
            "controller": name,
            "scenario": sc,
            "episodes": int(res["num_episodes"]),
            "rmse_mean": float(res["rmse_mean"]),
            "rmse_std": float(res["rmse_std"]),
            "norm_return_mean": float(res["norm_return_mean"]),
            "norm_return_std": float(res["norm_return_std"]),
            "success_rate": float(res["success_rate"]),
        })
    return rows


def table_markdown(rows: list[dict[str, Any]]) -> str:
    """The paper's Table 1 layout: one row per scenario, RMSE / normalised return per controller."""
    names = list(dict.fromkeys(r["controller"] for r in rows))
    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    cell = {(r["controller"], r["scenario"]): r for r in rows}
    head = "| scenario | " + " | ".join(f"{n} RMSE | {n} norm. return" for n in names) + " |"
    sep = "|---|" + "---|---|" * len(names)
    lines = [head, sep]
    for sc in scenarios:
        cells = []
        for n in names:
            r = cell.get((n, sc))
            if r is None:
                cells += ["", ""]
            else:
                cells += [f"{r['rmse_mean']:.3f}",
                          f"{r['norm_return_mean']:.3f} +- {r['norm_return_std']:.3f}"]
        lines.append(f"| {sc} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write_table(rows: list[dict[str, Any]], out_dir: str, name: str = "table1") -> tuple[str, str]:
    """Writes ``rows`` as ``<name>.csv`` and ``<name>.md``; returns both paths."""
    os.makedirs(out_dir, exist_ok=True)
    csv_path = os.path.join(out_dir, f"{name}.csv")
    md_path = os.path.join(out_dir, f"{name}.md")
    with open(csv_path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    with open(md_path, "w") as f:
        f.write(table_markdown(rows) + "\n")
    return csv_path, md_path


def policy_controller(actor, config: TrainConfig):
    """The ``(controller, env_kwargs)`` pair of :func:`evaluate_table` for a trained actor."""
    return deterministic(actor), {"normalize_observation": config.normalize_observation}


def load_policy(checkpoint_path: str):
    """Rebuilds the actor of a training checkpoint (for ``torchrl-bier evaluate``)."""
    from torchrl_bier.agents.sac import make_sac_agent
    from torchrl_bier.training.checkpoint import load_checkpoint
    from torchrl_bier.training.tasks import make_task_env, observation_dim

    state = load_checkpoint(checkpoint_path)
    config = TrainConfig.from_dict(state["config"])
    env = make_task_env(config, num_envs=1, seed=0)
    agent = make_sac_agent(observation_spec_or_dim=observation_dim(env),
                           action_spec=env.action_spec, config=config.agent, device=config.device)
    agent.load_state_dict(state["agent"])
    return agent.actor, config
