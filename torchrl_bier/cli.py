"""The ``torchrl-bier`` console script: ``train``, ``evaluate``, ``plot`` and ``demo``.

It parses the command line and calls :mod:`torchrl_bier.training`; nothing else lives
here. An error in the user's input (a preset, a ``key=value`` override, a resume with
another configuration, a checkpoint, policy, run or scenario that does not exist) is a
:class:`~torchrl_bier.training.config.ConfigError`: its message is printed and the exit
status is 2. Any other exception is a bug and propagates with its traceback.

Examples (shell)::

    torchrl-bier train --preset uuv-quick buffer.kind=cer seed=1
    torchrl-bier train --preset hopper --resume run_name=hopper-bier-seed0
    torchrl-bier evaluate --checkpoint runs/uuv-bier-seed0/checkpoint.pt --fixed-pid --episodes 500
    torchrl-bier evaluate --checkpoint runs/uuv-bier-seed0 --which best --simulator-pid
    torchrl-bier plot --run BIER=runs/uuv-bier-seed0 --run CER=runs/uuv-cer-seed0 --out curves.png
    torchrl-bier demo
"""

from __future__ import annotations

import argparse
import copy
import os
import sys
import time

import torch

#: The shipped policy ``torchrl-bier demo`` evaluates next to its own short run.
DEMO_SHIPPED_POLICY = "uuv-bier"


def _threads(n: int) -> None:
    torch.set_num_threads(n)


def _cmd_train(args) -> int:
    from torchrl_bier.training import Trainer, apply_overrides, get_preset

    cfg = apply_overrides(get_preset(args.preset), args.overrides)
    Trainer(cfg, resume=args.resume).train()
    return 0


def _controllers(args) -> dict:
    from torchrl_bier.training.checkpoint import (
        CheckpointError,
        load_policy,
        policy_path,
    )
    from torchrl_bier.training.config import ConfigError
    from torchrl_bier.training.evaluation import policy_controller

    controllers = {}
    for path in args.checkpoint or []:
        try:
            actor, cfg = load_policy(policy_path(path, which=args.which))
        except (FileNotFoundError, CheckpointError) as err:
            raise ConfigError(f"evaluate: {err}") from err
        if not cfg.is_uuv:
            raise ConfigError(
                f"evaluate: {path} is a {cfg.task} run; Table 1 is for the UUV task."
            )
        controllers[args.label or f"SAC+{cfg.buffer.kind.upper()}"] = policy_controller(
            actor, cfg
        )
    for name in args.policy or []:
        from torchrl_bier.training.policies import load_shipped_policy

        try:
            actor, cfg, _ = load_shipped_policy(name)
        except FileNotFoundError as err:
            raise ConfigError(f"evaluate: {err}") from err
        controllers[f"shipped {name}"] = policy_controller(actor, cfg)
    if args.fixed_pid:
        from torchrl_bier.envs.baseline import fixed_pid_poles

        objectives = (
            ("full_horizon", "training_return")
            if args.fixed_pid_objective == "both"
            else (args.fixed_pid_objective,)
        )
        for objective in objectives:
            label = (
                "PID"
                if objective == "full_horizon"
                else "PID (tuned on the training return)"
            )
            controllers[label] = fixed_pid_poles(objective=objective)
    if args.simulator_pid:
        from torchrl_bier.envs.simulator_pid import (
            SIMULATOR_PID_LABEL,
            simulator_pid_controller,
        )

        controllers[SIMULATOR_PID_LABEL] = simulator_pid_controller()
    if not controllers:
        raise ConfigError(
            "evaluate: give at least one --checkpoint, --policy, --fixed-pid or "
            "--simulator-pid."
        )
    return controllers


def _scenarios(text: str) -> list[str]:
    """The comma-separated scenario names of ``--scenarios``, each checked."""
    from torchrl_bier.envs.scenarios import SCENARIOS
    from torchrl_bier.training.config import ConfigError

    names = [name.strip() for name in text.split(",") if name.strip()]
    unknown = [name for name in names if name not in SCENARIOS]
    if unknown or not names:
        raise ConfigError(
            f"--scenarios must be a comma-separated list of {tuple(SCENARIOS)}, got {text!r}."
        )
    return names


def _cmd_evaluate(args) -> int:
    from torchrl_bier.training.evaluation import (
        evaluate_table,
        table_markdown,
        write_table,
    )

    rows = evaluate_table(
        _controllers(args),
        scenarios=_scenarios(args.scenarios),
        num_episodes=args.episodes,
        seed=args.seed,
        progress=True,
        terminate_on_success=args.terminate_on_success,
    )
    csv_path, md_path = write_table(rows, args.out)
    print(table_markdown(rows))
    print(f"written: {csv_path}, {md_path}")
    return 0


def _parse_runs(items: list[str]) -> dict[str, list[str]]:
    runs: dict[str, list[str]] = {}
    for item in items:
        label, _, dirs = item.partition("=")
        if not dirs:
            label, dirs = os.path.basename(item.rstrip("/")), item
        runs.setdefault(label, []).extend(d for d in dirs.split(",") if d)
    return runs


def _cmd_plot(args) -> int:
    from torchrl_bier.training.config import ConfigError
    from torchrl_bier.training.plots import plot_runs

    ref = {}
    for item in args.reference or []:
        label, _, value = item.partition("=")
        try:
            ref[label] = float(value)
        except ValueError:
            raise ConfigError(
                f"--reference expects LABEL=NUMBER, got {item!r}."
            ) from None
    if args.window < 1:
        raise ConfigError(f"--window must be an integer >= 1, got {args.window}.")
    try:
        path = plot_runs(
            _parse_runs(args.run),
            args.out,
            metric=args.metric,
            window=args.window,
            eval_metric=args.eval_metric or None,
            reference=ref,
        )
    except (
        FileNotFoundError
    ) as err:  # a run folder or a logged scalar that is not there
        raise ConfigError(f"plot: {err}") from err
    print(f"plot written to {path}")
    return 0


def _cmd_demo(args) -> int:
    """The README's main job: a short real BIER training run, evaluated next to the fixed PID."""
    from torchrl_bier.envs.baseline import fixed_pid_poles
    from torchrl_bier.envs.simulator_pid import (
        SIMULATOR_PID_LABEL,
        simulator_pid_controller,
    )
    from torchrl_bier.training import Trainer, apply_overrides, get_preset
    from torchrl_bier.training.evaluation import (
        evaluate_table,
        policy_controller,
        table_markdown,
        write_table,
    )
    from torchrl_bier.training.plots import plot_runs
    from torchrl_bier.training.policies import load_shipped_policy, shipped_policies

    t0 = time.perf_counter()
    cfg = apply_overrides(
        get_preset("uuv-quick"), [f"log_dir={args.log_dir}", *args.overrides]
    )
    print(
        f"[1/3] training SAC + BIER on the UUV task ({cfg.total_frames} steps, "
        f"{cfg.num_envs} vehicles in one batched env)"
    )
    trainer = Trainer(cfg)
    untrained = copy.deepcopy(trainer.agent.actor)  # the same policy before any update
    summary = trainer.train()
    scenarios = _scenarios(args.scenarios)
    print(
        f"[2/3] evaluating the learned controller, the same policy before training, the shipped "
        f"policy of a longer study run ({DEMO_SHIPPED_POLICY}, when installed), the "
        f"fixed PID and the UUV Simulator's PID on {', '.join(scenarios)} ({args.episodes} "
        f"episodes each, the same episodes for every controller)"
    )
    controllers = {
        "SAC+BIER": policy_controller(trainer.agent.actor, cfg),
        "untrained": policy_controller(untrained, cfg),
    }
    shipped = shipped_policies()
    if (
        DEMO_SHIPPED_POLICY in shipped
    ):  # what a full study run reaches, next to the short run
        actor, shipped_cfg, _ = load_shipped_policy(DEMO_SHIPPED_POLICY)
        controllers[f"shipped {DEMO_SHIPPED_POLICY}"] = policy_controller(
            actor, shipped_cfg
        )
    controllers["PID"] = fixed_pid_poles()
    controllers[SIMULATOR_PID_LABEL] = simulator_pid_controller()
    rows = evaluate_table(
        controllers, scenarios=scenarios, num_episodes=args.episodes, seed=12345
    )
    csv_path, md_path = write_table(rows, summary["run_dir"], name="evaluation")
    print("[3/3] learning curve")
    pid_ref = next(
        r["norm_return_mean"]
        for r in rows
        if r["controller"] == "PID" and r["scenario"] == scenarios[0]
    )
    try:
        png = plot_runs(
            {"SAC+BIER": [summary["run_dir"]]},
            os.path.join(summary["run_dir"], "learning_curve.png"),
            metric="episode/norm_return",
            window=16,
            eval_metric="eval/norm_return_mean",
            reference={f"fixed PID ({scenarios[0]})": pid_ref},
        )
    except FileNotFoundError:
        png = "(none: no training episode finished)"
    print()
    print(table_markdown(rows))
    print()
    print(f"table: {md_path} (CSV: {csv_path}); learning curve: {png}")
    print(f"demo finished in {time.perf_counter() - t0:.0f} s")
    return 0


def build_parser() -> argparse.ArgumentParser:
    from torchrl_bier.envs.scenarios import TABLE_SCENARIOS
    from torchrl_bier.training.config import PRESETS

    p = argparse.ArgumentParser(prog="torchrl-bier", description=__doc__.split("\n")[0])
    p.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    sub = p.add_subparsers(dest="command", required=True)

    t = sub.add_parser(
        "train", help="train an agent from a preset (+ key=value overrides)"
    )
    t.add_argument("--preset", default="uuv-quick", choices=sorted(PRESETS))
    t.add_argument(
        "--resume", action="store_true", help="continue from the run's checkpoint"
    )
    t.add_argument(
        "overrides", nargs="*", help="key=value, e.g. buffer.kind=cer agent.lr=1e-3"
    )
    t.set_defaults(func=_cmd_train)

    e = sub.add_parser(
        "evaluate", help="Table 1: checkpoints and/or the fixed PID on scenarios"
    )
    e.add_argument(
        "--checkpoint",
        action="append",
        help="a training run folder or its checkpoint file (repeatable)",
    )
    e.add_argument(
        "--which",
        default="last",
        choices=("last", "best"),
        help="which policy of each --checkpoint run: the end of training (default, the "
        "paper's) or the best periodic evaluation (best_policy.pt)",
    )
    e.add_argument("--label", default=None, help="name of the checkpoint's controller")
    e.add_argument(
        "--policy",
        action="append",
        help="a shipped policy by name (repeatable; see torchrl_bier/data/policies)",
    )
    e.add_argument(
        "--fixed-pid", action="store_true", help="also evaluate the fixed-pole PID"
    )
    e.add_argument(
        "--fixed-pid-objective",
        default="full_horizon",
        choices=("full_horizon", "training_return", "both"),
        help="which tuned fixed PID: tuned on the full-horizon normalised return (default, "
        "labelled PID), on the training return, or both",
    )
    e.add_argument(
        "--simulator-pid",
        action="store_true",
        help="also evaluate the UUV Simulator's off-the-shelf PID (the paper's baseline)",
    )
    e.add_argument("--scenarios", default=",".join(TABLE_SCENARIOS))
    e.add_argument("--episodes", type=int, default=500)
    e.add_argument("--seed", type=int, default=0)
    e.add_argument(
        "--terminate-on-success",
        action="store_true",
        help="end episodes at success as in training (default: the full 500 steps, Table 1)",
    )
    e.add_argument("--out", default="results")
    e.set_defaults(func=_cmd_evaluate)

    pl = sub.add_parser("plot", help="learning curves (moving mean, std shaded) as PNG")
    pl.add_argument(
        "--run",
        action="append",
        required=True,
        help="LABEL=DIR[,DIR...] (seeds pooled) or a run folder",
    )
    pl.add_argument("--metric", default="episode/norm_return")
    pl.add_argument(
        "--eval-metric",
        default="eval/norm_return_mean",
        help="second panel: the periodic deterministic evaluation ('' for none)",
    )
    pl.add_argument("--window", type=int, default=100)
    pl.add_argument("--reference", action="append", help="LABEL=VALUE dashed line")
    pl.add_argument("--out", default="learning_curves.png")
    pl.set_defaults(func=_cmd_plot)

    d = sub.add_parser(
        "demo", help="the README's main job: quick UUV training + evaluation"
    )
    d.add_argument("--log-dir", default="runs/demo")
    d.add_argument("--scenarios", default="baseline,s3")
    d.add_argument("--episodes", type=int, default=100)
    d.add_argument(
        "overrides", nargs="*", help="key=value overrides of the uuv-quick preset"
    )
    d.set_defaults(func=_cmd_demo)
    return p


def main(argv: list[str] | None = None) -> int:
    """Runs the command; returns 0, or 2 after printing a :class:`ConfigError` (bad input).

    Any other exception propagates with its traceback: it is a bug, not a user error.
    """
    from torchrl_bier.training.config import ConfigError

    parser = build_parser()
    args = parser.parse_args(argv)
    _threads(args.threads)
    try:
        return args.func(args)
    except ConfigError as err:
        print(f"torchrl-bier: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
