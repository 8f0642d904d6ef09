"""Deterministic evaluation of trained policies and of the fixed-PID baseline (Table 1).

The UUV metrics are those of :func:`torchrl_bier.envs.metrics.evaluate_controller`:
mean RMSE per episode under readings (a) ``sqrt(mean_t e_L2^2)`` and (b)
``mean_t e_L2 / sqrt(6)``, normalised return +- std, success rate and mean time to
success (steps of 0.05 s) over K episodes, all episodes of a scenario batched in one
env. Episodes run their full 500 steps by default (the Table-1 metric);
``terminate_on_success=True`` ends them at success and labels the rows so (readings:
docs/design-notes.md#envs-metrics).

Examples:
    >>> from torchrl_bier.envs.baseline import fixed_pid_poles
    >>> rows = evaluate_table({"PID": fixed_pid_poles()}, scenarios=("s1",), num_episodes=4)
    >>> rows[0]["controller"], rows[0]["scenario"], rows[0]["horizon"]
    ('PID', 's1', 'full')
    >>> print(table_markdown(rows).splitlines()[0])  # doctest: +ELLIPSIS
    | scenario | PID RMSE (a) | PID RMSE (b) | PID norm. return | PID success | ...
"""

from __future__ import annotations

import csv
import os
from collections.abc import Callable, Iterable, Mapping
from typing import Any

import torch
from tensordict import TensorDictBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from torchrl_bier.envs.scenarios import TABLE_SCENARIOS
from torchrl_bier.training.config import TrainConfig
from torchrl_bier.training.tasks import uuv_env_kwargs

#: The scalar metrics of a UUV evaluation (:func:`evaluate_policy`'s keys, the table's
#: columns).
UUV_METRICS = (
    "rmse_mean",
    "rmse_std",
    "rmse_step_mean",
    "rmse_step_std",
    "norm_return_mean",
    "norm_return_std",
    "success_rate",
    "time_to_success_mean",
)

#: ``"horizon"`` of a row: the Table-1 metric, or the terminating reading.
HORIZON_LABELS = {False: "full", True: "ends at success"}


def deterministic(actor: Callable[[TensorDictBase], TensorDictBase]):
    """Wraps a TorchRL actor so that it acts with its deterministic (mode) action."""

    def act(td: TensorDictBase) -> TensorDictBase:
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            return actor(td)

    return act


def evaluate_policy(
    actor,
    config: TrainConfig,
    *,
    num_episodes: int,
    seed: int,
    scenario: str = "baseline",
) -> dict[str, float]:
    """Scores ``actor`` deterministically on the run's task; returns scalar metrics.

    Args:
        actor: a TorchRL actor of the run (acts with its mode, see :func:`deterministic`).
        config: the run's configuration (task and observation/action mapping).
        num_episodes, seed: episodes and evaluation seed.
        scenario: UUV scenario; ignored for MuJoCo.

    Returns:
        UUV: the keys of :data:`UUV_METRICS` (the Table-1 metric of
        :func:`evaluate_table`, full 500-step episodes with the paper's task constants
        whatever ``config.uuv_task`` says; ``time_to_success_mean`` in steps, NaN without
        a success). Other tasks: ``return_mean``, ``return_std``.
    """
    if config.is_uuv:
        from torchrl_bier.envs.metrics import evaluate_controller

        res = evaluate_controller(
            deterministic(actor),
            scenario=scenario,
            num_episodes=num_episodes,
            seed=seed,
            device=config.device,
            **uuv_env_kwargs(config),
        )
        return {k: float(res[k]) for k in UUV_METRICS}
    return _evaluate_gym(actor, config, num_episodes=num_episodes, seed=seed)


def _evaluate_gym(
    actor, config: TrainConfig, *, num_episodes: int, seed: int
) -> dict[str, float]:
    from torchrl_bier.training.tasks import make_task_env

    env = make_task_env(config, num_envs=1, seed=seed)
    returns = []
    policy = deterministic(actor)
    for _ in range(num_episodes):
        with torch.no_grad():
            roll = env.rollout(
                max_steps=100_000, policy=policy, break_when_any_done=True
            )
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
    terminate_on_success: bool = False,
) -> list[dict[str, Any]]:
    """Evaluates each controller (18 fixed poles or a callable policy) on each scenario.

    Every controller gets the same ``seed``, so all face the same episodes (common random
    numbers).

    Args:
        controllers: ``{label: controller}``; a value may be a ``(controller, env_kwargs)``
            pair whose ``env_kwargs`` (e.g. ``{"normalize_observation": True}``) are
            forwarded to the evaluation env (see :func:`policy_controller`).
        scenarios, num_episodes, seed, device: what is evaluated, K, seed and device.
        progress: show a tqdm bar over the (controller, scenario) pairs.
        terminate_on_success: ``False``: full 500-step episodes (Table 1); ``True``: end
            at success (rows get ``horizon="ends at success"``).

    Returns:
        One dict per (controller, scenario): ``controller, scenario, horizon, episodes,
        rmse_mean, rmse_std`` (reading (a)), ``rmse_step_mean, rmse_step_std`` (reading
        (b)), ``norm_return_mean, norm_return_std, success_rate, time_to_success_mean``
        (steps; NaN if no episode succeeds).
    """
    from torchrl_bier.envs.metrics import evaluate_controller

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
        res = evaluate_controller(
            controller,
            scenario=sc,
            num_episodes=num_episodes,
            seed=seed,
            device=device,
            terminate_on_success=terminate_on_success,
            **env_kwargs,
        )
        rows.append(
            {
                "controller": name,
                "scenario": sc,
                "horizon": HORIZON_LABELS[bool(res["terminate_on_success"])],
                "episodes": int(res["num_episodes"]),
                **{k: float(res[k]) for k in UUV_METRICS},
            }
        )
    return rows


def _label(row: dict[str, Any]) -> str:
    horizon = row.get("horizon", HORIZON_LABELS[False])
    return (
        row["controller"]
        if horizon == HORIZON_LABELS[False]
        else f"{row['controller']} [{horizon}]"
    )


def table_markdown(rows: list[dict[str, Any]]) -> str:
    """``rows`` as the paper's Table 1 in Markdown: one row per scenario.

    Per controller: RMSE (a) and (b), normalised return +- std, success rate and mean time
    to success (steps; ``-`` without a successful episode). A controller evaluated with
    episodes ending at success is labelled ``"<name> [ends at success]"``.
    """
    names = list(dict.fromkeys(_label(r) for r in rows))
    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    cell = {(_label(r), r["scenario"]): r for r in rows}
    columns = (
        "RMSE (a)",
        "RMSE (b)",
        "norm. return",
        "success",
        "time to success (steps)",
    )
    head = (
        "| scenario | " + " | ".join(f"{n} {c}" for n in names for c in columns) + " |"
    )
    sep = "|---|" + "---:|" * (len(columns) * len(names))
    lines = [head, sep]
    for sc in scenarios:
        cells = []
        for n in names:
            r = cell.get((n, sc))
            if r is None:
                cells += [""] * len(columns)
            else:
                tts = r["time_to_success_mean"]
                cells += [
                    f"{r['rmse_mean']:.3f}",
                    f"{r['rmse_step_mean']:.3f}",
                    f"{r['norm_return_mean']:.3f} +- {r['norm_return_std']:.3f}",
                    f"{r['success_rate']:.3f}",
                    "-" if tts != tts else f"{tts:.0f}",
                ]
        lines.append(f"| {sc} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write_table(
    rows: list[dict[str, Any]], out_dir: str, name: str = "table1"
) -> tuple[str, str]:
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
    return deterministic(actor), uuv_env_kwargs(config)
