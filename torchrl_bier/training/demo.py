"""The README's main job (``torchrl-bier demo``): a short real BIER training run on the UUV
task, evaluated next to the same policy untrained, a shipped policy, the tuned fixed PID
and the UUV Simulator's PID.

:func:`run_demo` trains from the ``uuv-quick`` preset, evaluates every controller on the
same :data:`DEMO_EVAL_SEED` episodes, and writes into the run folder the evaluation table
(``evaluation.md``/``.csv``), the learning curve against the fixed PID
(``learning_curve.png``) and one episode of the learned controller and the PID
(``episode.png``).

Examples:
    >>> from torchrl_bier.training.config import get_preset
    >>> cfg = get_preset(DEMO_PRESET)  # the demo's run, before its overrides
    >>> cfg.total_frames, cfg.num_envs
    (32000, 16)

    From the shell (a few minutes on one core)::

        torchrl-bier demo
        torchrl-bier demo --episodes 10 total_frames=2000
"""

from __future__ import annotations

import copy
import os
import time
from collections.abc import Iterable, Sequence
from typing import Any

#: The shipped policy the demo evaluates next to its own short run.
DEMO_SHIPPED_POLICY = "uuv-bier"
#: The shipped policy held to the steady-state smoothness bound, shown too when installed.
DEMO_SMOOTH_POLICY = "uuv-bier-smooth"
#: The demo's evaluation seed: every controller faces the same episodes of it.
DEMO_EVAL_SEED = 12345
#: The preset the demo trains from.
DEMO_PRESET = "uuv-quick"


def run_demo(
    *,
    log_dir: str = "runs/demo",
    scenarios: Sequence[str] = ("baseline", "s3"),
    episodes: int = 100,
    overrides: Iterable[str] = (),
) -> dict[str, Any]:
    """Trains, evaluates and plots, printing each step and the compact table.

    Args:
        log_dir: the run is written to ``log_dir/<run name>``.
        scenarios: the evaluation's scenarios; the episode plot shows the last one.
        episodes: evaluation episodes per scenario and controller.
        overrides: ``key=value`` overrides of the :data:`DEMO_PRESET` preset.

    Returns:
        ``rows`` (the evaluation table's rows), ``summary`` (the trainer's), and the paths
        ``table`` (Markdown), ``csv``, ``learning_curve`` and ``episode``.
    """
    from torchrl_bier.training.config import apply_overrides, get_preset
    from torchrl_bier.training.evaluation import evaluate_table, write_table

    t0 = time.perf_counter()
    cfg = apply_overrides(get_preset(DEMO_PRESET), [f"log_dir={log_dir}", *overrides])
    trainer, untrained, summary = _train(cfg)
    print(
        f"[2/3] evaluating the learned controller, the same policy before training, the shipped "
        f"policies of longer study runs ({DEMO_SHIPPED_POLICY}, {DEMO_SMOOTH_POLICY}, when "
        f"installed), the fixed PIDs and the UUV Simulator's PID on {', '.join(scenarios)} "
        f"({episodes} episodes each, the same episodes for every controller)"
    )
    controllers = _demo_controllers(trainer, untrained, cfg)
    rows = evaluate_table(
        controllers, scenarios=scenarios, num_episodes=episodes, seed=DEMO_EVAL_SEED
    )
    csv_path, md_path = write_table(rows, summary["run_dir"], name="evaluation")
    png, episode_png = _demo_figures(cfg, summary, controllers, scenarios[-1], episodes)
    _print_results(rows, md_path, csv_path, png, episode_png)
    print(f"demo finished in {time.perf_counter() - t0:.0f} s")
    return {
        "rows": rows,
        "summary": summary,
        "table": md_path,
        "csv": csv_path,
        "learning_curve": png,
        "episode": episode_png,
    }


def _train(cfg):
    """Step 1: the short run; returns its trainer, its policy before any update and its
    summary."""
    from torchrl_bier.training.trainer import Trainer

    print(
        f"[1/3] training SAC + BIER on the UUV task ({cfg.total_frames} steps, "
        f"{cfg.num_envs} vehicles in one batched env)"
    )
    trainer = Trainer(cfg)
    # the same policy before any update
    untrained = copy.deepcopy(trainer.agent.actor)
    return trainer, untrained, trainer.train()


def _print_results(rows, md_path, csv_path, png, episode_png) -> None:
    """The compact table and where the full one and the figures are."""
    from torchrl_bier.training.evaluation import table_terminal

    print()
    print(table_terminal(rows))
    print()
    print(
        f"full table: {md_path} (CSV: {csv_path}); learning curve: {png}; one episode: "
        f"{episode_png}"
    )


def _demo_controllers(trainer, untrained, cfg) -> dict:
    """The demo's controllers: the short run's policy after and before training, the shipped
    policies of longer study runs (``uuv-bier`` and ``uuv-bier-smooth``, when installed), the
    tuned fixed PID, the one tuned on ``train-current``, the smooth one (when tuned), the
    simulator's PID."""
    from torchrl_bier.envs.baseline import (
        SMOOTH_PID_OBJECTIVE,
        fixed_pid_poles,
        has_fixed_pid,
    )
    from torchrl_bier.envs.simulator_pid import (
        SIMULATOR_PID_LABEL,
        simulator_pid_controller,
    )
    from torchrl_bier.training.controllers import (
        SMOOTH_PID_LABEL,
        TRAIN_CURRENT_PID_LABEL,
    )
    from torchrl_bier.training.evaluation import policy_controller
    from torchrl_bier.training.policies import load_shipped_policy, shipped_policies

    controllers = {
        "SAC+BIER": policy_controller(trainer.agent.actor, cfg),
        "untrained": policy_controller(untrained, cfg),
    }
    for name in (DEMO_SHIPPED_POLICY, DEMO_SMOOTH_POLICY):
        if name in shipped_policies():
            actor, shipped_cfg, _ = load_shipped_policy(name)
            controllers[f"shipped {name}"] = policy_controller(actor, shipped_cfg)
    controllers["PID"] = fixed_pid_poles()
    controllers[TRAIN_CURRENT_PID_LABEL] = fixed_pid_poles(objective="train_current")
    if has_fixed_pid(SMOOTH_PID_OBJECTIVE):  # once tuned (tune_fixed_pid.py --smooth)
        controllers[SMOOTH_PID_LABEL] = fixed_pid_poles(objective=SMOOTH_PID_OBJECTIVE)
    controllers[SIMULATOR_PID_LABEL] = simulator_pid_controller()
    return controllers


def _demo_figures(cfg, summary, controllers, scenario: str, episodes: int):
    """The learning curve (like with like: the training episodes against the PID on training
    episodes, the periodic evaluation against the PID on its episodes) and one ``scenario``
    episode of the learned controller and the PID; returns both paths."""
    from torchrl_bier.training.evaluation import episode_traces, fixed_pid_references
    from torchrl_bier.training.plots import plot_episode, plot_runs

    print(
        f"[3/3] learning curve, and one {scenario} episode of the learned controller "
        "and the fixed PID"
    )
    pid_ref = fixed_pid_references(cfg, num_episodes=episodes)
    ends = (
        "ending at success"
        if cfg.uuv_task.success_mode != "continue"
        else "full horizon"
    )
    try:
        png = plot_runs(
            {"SAC+BIER": [summary["run_dir"]]},
            os.path.join(summary["run_dir"], "learning_curve.png"),
            metric="episode/norm_return",
            window=16,
            eval_metric="eval/norm_return_mean",
            reference={"fixed PID, same kind of episodes": pid_ref["training"]},
            eval_reference={"fixed PID, same episodes": pid_ref["evaluation"]},
            title=f"training episodes ({cfg.scenario}, {ends}): norm. return, "
            "moving window 16",
        )
    except FileNotFoundError:
        png = "(none: no training episode finished)"
    traces = episode_traces(
        {"SAC+BIER": controllers["SAC+BIER"], "PID": controllers["PID"]},
        scenario=scenario,
        seed=DEMO_EVAL_SEED,
        num_episodes=episodes,
        index=0,
    )
    episode_png = plot_episode(
        traces,
        os.path.join(summary["run_dir"], "episode.png"),
        title=f"scenario {scenario}: episode 0 of the evaluation above",
    )
    return png, episode_png
