"""The ``torchrl-bier`` console script: ``train``, ``evaluate``, ``plot curves``, ``plot
episode`` and ``demo``.

It parses the command line and calls :mod:`torchrl_bier.training` (the controllers by
:func:`~torchrl_bier.training.controllers.named_controllers`, the demo by
:func:`~torchrl_bier.training.demo.run_demo`); nothing else lives here. An error in the
user's input (a preset, a ``key=value`` override, a resume with another configuration, a
checkpoint, policy, run or scenario that does not exist) is a
:class:`~torchrl_bier.training.config.ConfigError`: its message is printed and the exit
status is 2. A command-line argument is checked where it is parsed: a bad value (an
episode count of 0, a scenario or shipped policy that does not exist, a path that is not
there) ends with one line naming the argument and what it accepts, exit status 2. Any
other exception is a bug and propagates with its traceback.

Examples (shell)::

    torchrl-bier train --preset uuv-quick buffer.kind=cer seed=1
    torchrl-bier train --preset hopper --resume run_name=hopper-bier-seed0
    torchrl-bier evaluate --checkpoint runs/uuv-bier-seed0/checkpoint.pt --fixed-pid --episodes 500
    torchrl-bier evaluate --checkpoint runs/uuv-bier-seed0 --which best --simulator-pid
    torchrl-bier plot curves --run BIER=runs/uuv-bier-seed0 --run CER=runs/uuv-cer-seed0
    torchrl-bier plot episode --policy uuv-bier --fixed-pid --scenario s3 --out episode.png
    torchrl-bier demo
"""

from __future__ import annotations

import argparse
import sys

import torch

from torchrl_bier import cli_arguments as arg

#: What ``torchrl-bier --help`` says first (plain text: argparse prints it as it is).
DESCRIPTION = (
    "BIER and CER replay for TorchRL on the RexROV2 UUV task: train an agent, evaluate "
    "controllers (Table 1), plot learning curves or one episode, or run the demo."
)


def _cmd_train(args) -> int:
    from torchrl_bier.training import Trainer, apply_overrides, get_preset

    cfg = apply_overrides(get_preset(args.preset), args.overrides)
    Trainer(cfg, resume=args.resume).train()
    return 0


def _controllers(args, *, command: str, objectives=("full_horizon",)) -> dict:
    """The controllers the ``--checkpoint``, ``--which``, ``--label``, ``--policy``,
    ``--fixed-pid``, ``--train-current-pid``, ``--smooth-pid`` and ``--simulator-pid``
    options name."""
    from torchrl_bier.training.controllers import named_controllers

    return named_controllers(
        checkpoints=args.checkpoint or (),
        which=args.which,
        label=args.label,
        policies=args.policy or (),
        fixed_pid_objectives=objectives if args.fixed_pid else (),
        smooth_pid=args.smooth_pid,
        simulator_pid=args.simulator_pid,
        command=command,
        train_current_pid=args.train_current_pid,
    )


def _cmd_evaluate(args) -> int:
    from torchrl_bier.training.evaluation import (
        evaluate_table,
        table_terminal,
        write_table,
    )

    objectives = (
        ("full_horizon", "training_return")
        if args.fixed_pid_objective == "both"
        else (args.fixed_pid_objective,)
    )
    rows = evaluate_table(
        _controllers(args, command="evaluate", objectives=objectives),
        scenarios=args.scenarios,
        num_episodes=args.episodes,
        seed=args.seed,
        progress=True,
        terminate_on_success=args.terminate_on_success,
    )
    csv_path, md_path = write_table(rows, args.out)
    print(table_terminal(rows))
    print(f"full table (both RMSE readings): {md_path}; CSV: {csv_path}")
    return 0


def _cmd_plot_curves(args) -> int:
    from torchrl_bier.training.config import ConfigError
    from torchrl_bier.training.plots import plot_runs

    runs: dict[str, list[str]] = {}
    for label, folders in args.run:  # parsed by _run_spec; one label pools its seeds
        runs.setdefault(label, []).extend(folders)
    try:
        path = plot_runs(
            runs,
            args.out,
            metric=args.metric,
            window=args.window,
            eval_metric=args.eval_metric or None,
            reference=dict(args.reference or []),
        )
    except FileNotFoundError as err:  # a run folder or logged scalar not there
        raise ConfigError(f"plot curves: {err}") from err
    print(f"plot written to {path}")
    return 0


def _cmd_plot_episode(args) -> int:
    from torchrl_bier.training.config import ConfigError
    from torchrl_bier.training.evaluation import episode_traces
    from torchrl_bier.training.plots import plot_episode

    if args.index >= args.episodes:
        raise ConfigError(
            f"--index must be an integer in [0, {args.episodes - 1}] (below --episodes "
            f"{args.episodes}), got {args.index}."
        )
    controllers = _controllers(args, command="plot episode")
    traces = episode_traces(
        controllers,
        scenario=args.scenario,
        seed=args.seed,
        num_episodes=args.episodes,
        index=args.index,
    )
    path = plot_episode(
        traces,
        args.out,
        title=f"scenario {args.scenario}: episode {args.index} of evaluate --seed "
        f"{args.seed} --episodes {args.episodes}",
    )
    print(f"plot written to {path}")
    return 0


def _cmd_demo(args) -> int:
    from torchrl_bier.training.demo import run_demo

    run_demo(
        log_dir=args.log_dir,
        scenarios=args.scenarios,
        episodes=args.episodes,
        overrides=args.overrides,
    )
    return 0


def _add_controller_options(parser) -> None:
    """The options that name controllers (``evaluate``, ``plot episode``)."""
    parser.add_argument(
        "--checkpoint",
        action="append",
        type=arg.existing_path,
        help="a training run folder or its checkpoint file (repeatable)",
    )
    parser.add_argument(
        "--which",
        default="last",
        choices=("last", "best"),
        help="which policy of each --checkpoint run: the end of training (default, "
        "the paper's) or the best periodic evaluation (best_policy.pt)",
    )
    parser.add_argument(
        "--label",
        type=arg.label,
        default=None,
        help="the checkpoints' name (default SAC+<buffer kind>)",
    )
    parser.add_argument(
        "--policy",
        action="append",
        type=arg.shipped_policy,
        help="a shipped policy by name, e.g. uuv-bier (repeatable; see "
        "torchrl_bier/data/policies)",
    )
    parser.add_argument(
        "--fixed-pid", action="store_true", help="the tuned fixed-pole PID"
    )
    parser.add_argument(
        "--smooth-pid",
        action="store_true",
        help="the smooth fixed PID (tuned under the steady-state |dW| bound; needs "
        "torchrl_bier/data/fixed_pid_poles_smooth.json)",
    )
    parser.add_argument(
        "--train-current-pid",
        action="store_true",
        help="the fixed PID tuned on train-current (the stronger fixed PID under strong "
        "currents; with --fixed-pid, the better of the two per scenario is the envelope)",
    )
    parser.add_argument(
        "--simulator-pid",
        action="store_true",
        help="the UUV Simulator's off-the-shelf PID (the paper's baseline)",
    )


def _add_train(sub) -> None:
    from torchrl_bier.training.config import PRESETS

    t = sub.add_parser(
        "train", help="train an agent from a preset (+ key=value overrides)"
    )
    t.add_argument("--preset", default="uuv-quick", choices=sorted(PRESETS))
    t.add_argument(
        "--resume", action="store_true", help="continue from the run's checkpoint"
    )
    t.add_argument(
        "overrides",
        nargs="*",
        type=arg.override,
        help="key=value, e.g. buffer.kind=cer agent.lr=1e-3",
    )
    t.set_defaults(func=_cmd_train)


def _add_evaluate(sub) -> None:
    from torchrl_bier.envs.scenarios import TABLE_SCENARIOS

    e = sub.add_parser(
        "evaluate", help="Table 1: checkpoints and/or the fixed PID on scenarios"
    )
    _add_controller_options(e)
    e.add_argument(
        "--fixed-pid-objective",
        default="full_horizon",
        choices=("full_horizon", "training_return", "both"),
        help="which tuned fixed PID: tuned on the full-horizon normalised return (default, "
        "labelled PID), on the training return, or both",
    )
    e.add_argument("--scenarios", type=arg.scenarios, default=",".join(TABLE_SCENARIOS))
    e.add_argument("--episodes", type=arg.int_type(1), default=500)
    e.add_argument("--seed", type=arg.int_type(0), default=0)
    e.add_argument(
        "--terminate-on-success",
        action="store_true",
        help="end episodes at success as in training (default: the full 500 steps, Table 1)",
    )
    e.add_argument(
        "--out", type=arg.folder, default="results", help="folder of the .md and .csv"
    )
    e.set_defaults(func=_cmd_evaluate)


def _add_plot(sub) -> None:
    plot = sub.add_parser("plot", help="learning curves or one episode, as PNG")
    kinds = plot.add_subparsers(
        dest="plot_command", metavar="{curves,episode}", required=True
    )
    _add_plot_curves(kinds)
    _add_plot_episode(kinds)


def _add_plot_curves(kinds) -> None:
    c = kinds.add_parser(
        "curves", help="learning curves (moving mean, std shaded) of training runs"
    )
    c.add_argument(
        "--run",
        action="append",
        type=arg.run_spec,
        required=True,
        help="LABEL=DIR[,DIR...] (seeds pooled) or a run folder (repeatable)",
    )
    c.add_argument("--metric", type=arg.metric, default="episode/norm_return")
    c.add_argument(
        "--eval-metric",
        type=arg.optional_metric,
        default="eval/norm_return_mean",
        help="second panel: the periodic deterministic evaluation ('' for none)",
    )
    c.add_argument("--window", type=arg.int_type(1), default=100)
    c.add_argument(
        "--reference",
        action="append",
        type=arg.reference,
        help="LABEL=VALUE dashed line",
    )
    c.add_argument(
        "--out", type=arg.png, default="learning_curves.png", help="PNG to write"
    )
    c.set_defaults(func=_cmd_plot_curves)


def _add_plot_episode(kinds) -> None:
    e = kinds.add_parser(
        "episode",
        help="one evaluation episode of each controller on the same initial state and "
        "current: errors, poles, thrust",
    )
    _add_controller_options(e)
    e.add_argument("--scenario", type=arg.scenario, default="baseline")
    e.add_argument(
        "--seed",
        type=arg.int_type(0),
        default=0,
        help="as evaluate's --seed (default 0)",
    )
    e.add_argument(
        "--episodes",
        type=arg.int_type(1),
        default=1,
        help="K of the evaluation the episode belongs to (as evaluate's --episodes; "
        "default 1)",
    )
    e.add_argument(
        "--index",
        type=arg.int_type(0),
        default=0,
        help="which of the K episodes, in [0, K - 1] (default 0)",
    )
    e.add_argument("--out", type=arg.png, default="episode.png", help="PNG to write")
    e.set_defaults(func=_cmd_plot_episode)


def _add_demo(sub) -> None:
    d = sub.add_parser(
        "demo", help="the README's main job: quick UUV training + evaluation"
    )
    d.add_argument("--log-dir", type=arg.folder, default="runs/demo")
    d.add_argument("--scenarios", type=arg.scenarios, default="baseline,s3")
    d.add_argument("--episodes", type=arg.int_type(1), default=100)
    d.add_argument(
        "overrides",
        nargs="*",
        type=arg.override,
        help="key=value overrides of the uuv-quick preset",
    )
    d.set_defaults(func=_cmd_demo)


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``torchrl-bier``: every argument is checked where it is
    parsed (see the module docstring)."""
    p = arg.ArgumentParser(prog="torchrl-bier", description=DESCRIPTION)
    p.add_argument(
        "--threads", type=arg.int_type(1), default=1, help="torch threads (default 1)"
    )
    sub = p.add_subparsers(dest="command", required=True)
    for add in (_add_train, _add_evaluate, _add_plot, _add_demo):
        add(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    """Runs the command; returns 0, or 2 after printing a bad argument's or a
    :class:`ConfigError`'s one-line message (bad input).

    Any other exception propagates with its traceback: it is a bug, not a user error.
    """
    from torchrl_bier.training.config import ConfigError

    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as stop:  # a bad argument (2, message printed) or --help (0)
        return stop.code if isinstance(stop.code, int) else 2
    torch.set_num_threads(args.threads)
    try:
        return args.func(args)
    except ConfigError as err:
        print(f"torchrl-bier: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
