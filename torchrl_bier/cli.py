"""The ``torchrl-bier`` console script: ``train``, ``evaluate``, ``plot`` and ``demo``.

It parses the command line and calls :mod:`torchrl_bier.training`; nothing else lives
here. An error in the user's input (a preset, a ``key=value`` override, a resume with
another configuration, a checkpoint, policy, run or scenario that does not exist) is a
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
    torchrl-bier plot --run BIER=runs/uuv-bier-seed0 --run CER=runs/uuv-cer-seed0 --out curves.png
    torchrl-bier plot --episode --policy uuv-bier --fixed-pid --scenario s3 --out episode.png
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


def _controllers(args, *, command: str, objectives=("full_horizon",)) -> dict:
    """The controllers ``evaluate`` and ``plot --episode`` name on the command line, in the
    order of their kinds: ``--checkpoint`` runs, ``--policy`` names, the tuned fixed PID(s)
    of ``objectives`` (with ``--fixed-pid``), the UUV Simulator's PID."""
    from torchrl_bier.training.config import ConfigError

    controllers = _learned_controllers(args, command=command)
    if args.fixed_pid:
        from torchrl_bier.envs.baseline import fixed_pid_poles

        for objective in objectives:
            label = (
                "PID"
                if objective == "full_horizon"
                else "PID (tuned on the training return)"
            )
            controllers[label] = fixed_pid_poles(objective=objective)
    if getattr(args, "smooth_pid", False):
        controllers[SMOOTH_PID_LABEL] = _smooth_pid(command)
    if args.simulator_pid:
        from torchrl_bier.envs.simulator_pid import (
            SIMULATOR_PID_LABEL,
            simulator_pid_controller,
        )

        controllers[SIMULATOR_PID_LABEL] = simulator_pid_controller()
    if not controllers:
        raise ConfigError(
            f"{command}: give at least one --checkpoint, --policy, --fixed-pid, "
            "--smooth-pid or --simulator-pid."
        )
    return controllers


#: The table label of the smooth fixed PID (``--smooth-pid``).
SMOOTH_PID_LABEL = "smooth PID"


def _smooth_pid(command: str):
    """The smooth fixed PID's poles; a ``ConfigError`` naming the tuning command when its
    record (torchrl_bier/data/fixed_pid_poles_smooth.json) is not there."""
    from torchrl_bier.envs.baseline import fixed_pid_poles
    from torchrl_bier.training.config import ConfigError

    try:
        return fixed_pid_poles(objective="smooth")
    except FileNotFoundError as err:
        raise ConfigError(f"{command}: --smooth-pid: {err}") from err


def _learned_controllers(args, *, command: str) -> dict:
    """The ``--checkpoint`` runs' and the ``--policy`` names' controllers."""
    from torchrl_bier.training.checkpoint import (
        CheckpointError,
        load_policy,
        policy_path,
    )
    from torchrl_bier.training.config import ConfigError
    from torchrl_bier.training.evaluation import policy_controller
    from torchrl_bier.training.policies import load_shipped_policy

    controllers = {}
    for path in args.checkpoint or []:
        try:
            actor, cfg = load_policy(policy_path(path, which=args.which))
        except (FileNotFoundError, CheckpointError) as err:
            raise ConfigError(f"{command}: {err}") from err
        if not cfg.is_uuv:
            raise ConfigError(
                f"{command}: {path} is a {cfg.task} run; only UUV runs have controllers."
            )
        controllers[args.label or f"SAC+{cfg.buffer.kind.upper()}"] = policy_controller(
            actor, cfg
        )
    for name in args.policy or []:
        try:
            actor, cfg, _ = load_shipped_policy(name)
        except FileNotFoundError as err:
            raise ConfigError(f"{command}: {err}") from err
        controllers[f"shipped {name}"] = policy_controller(actor, cfg)
    return controllers


def _scenarios(text: str) -> list[str]:
    """The comma-separated scenario names of ``--scenarios``, each checked (argparse
    type)."""
    from torchrl_bier.envs.scenarios import SCENARIOS

    names = [name.strip() for name in text.split(",") if name.strip()]
    unknown = [name for name in names if name not in SCENARIOS]
    if unknown or not names:
        raise argparse.ArgumentTypeError(
            f"must be a comma-separated list of {tuple(SCENARIOS)}, got {text!r}"
        )
    return names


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


def _parse_runs(items: list[str]) -> dict[str, list[str]]:
    runs: dict[str, list[str]] = {}
    for item in items:
        label, _, dirs = item.partition("=")
        if not dirs:
            label, dirs = os.path.basename(item.rstrip("/")), item
        runs.setdefault(label, []).extend(d for d in dirs.split(",") if d)
    return runs


def _cmd_plot_episode(args) -> int:
    from torchrl_bier.training.config import ConfigError
    from torchrl_bier.training.evaluation import episode_traces
    from torchrl_bier.training.plots import plot_episode

    if args.index >= args.episodes:
        raise ConfigError(
            f"--index must be an integer in [0, {args.episodes - 1}] (below --episodes "
            f"{args.episodes}), got {args.index}."
        )
    controllers = _controllers(args, command="plot --episode")
    traces = episode_traces(
        controllers,
        scenario=args.scenario,
        seed=args.seed,
        num_episodes=args.episodes,
        index=args.index,
    )
    path = plot_episode(
        traces,
        args.out or "episode.png",
        title=f"scenario {args.scenario}: episode {args.index} of evaluate --seed "
        f"{args.seed} --episodes {args.episodes}",
    )
    print(f"plot written to {path}")
    return 0


#: ``plot``'s options of one mode only: learning curves (``--run``) or ``--episode``.
_CURVE_OPTIONS = ("run", "metric", "eval_metric", "window", "reference")
_EPISODE_OPTIONS = (
    "checkpoint",
    "which",
    "label",
    "policy",
    "fixed_pid",
    "simulator_pid",
    "scenario",
    "seed",
    "episodes",
    "index",
)


def _cmd_plot(args) -> int:
    from torchrl_bier.training.config import ConfigError
    from torchrl_bier.training.plots import plot_runs

    mode, other = (
        ("--episode", _CURVE_OPTIONS) if args.episode else ("--run", _EPISODE_OPTIONS)
    )
    defaults = _defaults("plot")
    given = [name for name in other if getattr(args, name) != defaults[name]]
    if given:
        options = ", ".join("--" + name.replace("_", "-") for name in given)
        raise ConfigError(f"plot: {options} cannot go with {mode}.")
    if args.episode:
        return _cmd_plot_episode(args)
    if not args.run:
        raise ConfigError(
            "plot: give --run (learning curves) or --episode (one evaluation episode)."
        )
    try:
        path = plot_runs(
            _parse_runs(args.run),
            args.out or "learning_curves.png",
            metric=args.metric,
            window=args.window,
            eval_metric=args.eval_metric or None,
            reference=dict(args.reference or []),
        )
    except FileNotFoundError as err:  # a run folder or logged scalar not there
        raise ConfigError(f"plot: {err}") from err
    print(f"plot written to {path}")
    return 0


def _demo_controllers(trainer, untrained, cfg) -> dict:
    """The demo's controllers: the short run's policy after and before training, the shipped
    policy of a longer study run (when installed), the tuned fixed PID, the smooth one (when
    tuned), the simulator's PID."""
    from torchrl_bier.envs.baseline import fixed_pid_poles, has_fixed_pid
    from torchrl_bier.envs.simulator_pid import (
        SIMULATOR_PID_LABEL,
        simulator_pid_controller,
    )
    from torchrl_bier.training.evaluation import policy_controller
    from torchrl_bier.training.policies import load_shipped_policy, shipped_policies

    controllers = {
        "SAC+BIER": policy_controller(trainer.agent.actor, cfg),
        "untrained": policy_controller(untrained, cfg),
    }
    if DEMO_SHIPPED_POLICY in shipped_policies():
        actor, shipped_cfg, _ = load_shipped_policy(DEMO_SHIPPED_POLICY)
        controllers[f"shipped {DEMO_SHIPPED_POLICY}"] = policy_controller(
            actor, shipped_cfg
        )
    controllers["PID"] = fixed_pid_poles()
    if has_fixed_pid("smooth"):  # once tuned (experiments/tune_fixed_pid.py --smooth)
        controllers[SMOOTH_PID_LABEL] = fixed_pid_poles(objective="smooth")
    controllers[SIMULATOR_PID_LABEL] = simulator_pid_controller()
    return controllers


def _demo_figures(cfg, summary, controllers, scenario: str, episodes: int):
    """The learning curve (like with like: the training episodes against the PID on training
    episodes, the periodic evaluation against the PID on its episodes) and one ``scenario``
    episode of the learned controller and the PID; returns both paths."""
    from torchrl_bier.training.evaluation import episode_traces, fixed_pid_references
    from torchrl_bier.training.plots import plot_episode, plot_runs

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
        seed=12345,
        num_episodes=episodes,
        index=0,
    )
    episode_png = plot_episode(
        traces,
        os.path.join(summary["run_dir"], "episode.png"),
        title=f"scenario {scenario}: episode 0 of the evaluation above",
    )
    return png, episode_png


def _cmd_demo(args) -> int:
    """The README's main job: a short real BIER training run, evaluated next to the fixed PID."""
    from torchrl_bier.training import Trainer, apply_overrides, get_preset
    from torchrl_bier.training.evaluation import (
        evaluate_table,
        table_terminal,
        write_table,
    )

    t0 = time.perf_counter()
    cfg = apply_overrides(
        get_preset("uuv-quick"), [f"log_dir={args.log_dir}", *args.overrides]
    )
    print(
        f"[1/3] training SAC + BIER on the UUV task ({cfg.total_frames} steps, "
        f"{cfg.num_envs} vehicles in one batched env)"
    )
    trainer = Trainer(cfg)
    # the same policy before any update
    untrained = copy.deepcopy(trainer.agent.actor)
    summary = trainer.train()
    scenarios = args.scenarios
    print(
        f"[2/3] evaluating the learned controller, the same policy before training, the shipped "
        f"policy of a longer study run ({DEMO_SHIPPED_POLICY}, when installed), the "
        f"fixed PID and the UUV Simulator's PID on {', '.join(scenarios)} ({args.episodes} "
        f"episodes each, the same episodes for every controller)"
    )
    controllers = _demo_controllers(trainer, untrained, cfg)
    rows = evaluate_table(
        controllers, scenarios=scenarios, num_episodes=args.episodes, seed=12345
    )
    csv_path, md_path = write_table(rows, summary["run_dir"], name="evaluation")
    print(
        f"[3/3] learning curve, and one {scenarios[-1]} episode of the learned controller "
        "and the fixed PID"
    )
    png, episode_png = _demo_figures(
        cfg, summary, controllers, scenarios[-1], args.episodes
    )
    print()
    print(table_terminal(rows))
    print()
    print(
        f"full table: {md_path} (CSV: {csv_path}); learning curve: {png}; one episode: "
        f"{episode_png}"
    )
    print(f"demo finished in {time.perf_counter() - t0:.0f} s")
    return 0


class _ArgumentParser(argparse.ArgumentParser):
    """argparse's parser whose error is one line (``prog: error: argument --x: ...``),
    exit status 2; its sub-commands' parsers are of this class too."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _int_type(minimum: int, maximum: int | None = None):
    """An argparse type: an integer in ``[minimum, maximum]``."""

    def integer(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = None
        if (
            value is None
            or value < minimum
            or (maximum is not None and value > maximum)
        ):
            allowed = (
                f">= {minimum}" if maximum is None else f"in [{minimum}, {maximum}]"
            )
            raise argparse.ArgumentTypeError(
                f"must be an integer {allowed}, got {text!r}"
            )
        return value

    return integer


def _scenario(text: str) -> str:
    """An argparse type: one scenario name."""
    from torchrl_bier.envs.scenarios import SCENARIOS

    if text not in SCENARIOS:
        raise argparse.ArgumentTypeError(
            f"must be one of {tuple(SCENARIOS)}, got {text!r}"
        )
    return text


def _override(text: str) -> str:
    """An argparse type: a ``key=value`` override (the key is checked by the config)."""
    key, eq, _ = text.partition("=")
    if not eq or not key.strip() or not key.replace(".", "").replace("_", "").isalnum():
        raise argparse.ArgumentTypeError(
            f"must be KEY=VALUE (e.g. buffer.kind=cer), got {text!r}"
        )
    return text


def _existing_path(text: str) -> str:
    """An argparse type: a file or folder that exists."""
    if not text or not os.path.exists(text):
        raise argparse.ArgumentTypeError(
            f"must be an existing run folder or checkpoint file, got {text!r} (not found)"
        )
    return text


def _shipped_policy(text: str) -> str:
    """An argparse type: the name of a policy shipped with the package."""
    from torchrl_bier.training.policies import shipped_policies

    names = shipped_policies()
    if text not in names:
        raise argparse.ArgumentTypeError(
            f"must be a shipped policy, one of {tuple(names)}, got {text!r}"
        )
    return text


def _label(text: str) -> str:
    """An argparse type: a non-empty name."""
    if not text.strip():
        raise argparse.ArgumentTypeError(f"must be a non-empty name, got {text!r}")
    return text


def _metric(text: str) -> str:
    """An argparse type: a logged scalar's name, e.g. ``episode/norm_return``."""
    parts = text.split("/")
    if not all(p and p.replace("_", "").replace("-", "").isalnum() for p in parts):
        raise argparse.ArgumentTypeError(
            f"must be a logged scalar's name such as episode/norm_return, got {text!r}"
        )
    return text


def _optional_metric(text: str) -> str:
    """An argparse type: ``''`` (none) or a logged scalar's name."""
    return text if text == "" else _metric(text)


def _run_spec(text: str) -> str:
    """An argparse type: ``LABEL=DIR[,DIR...]`` or a run folder, every folder existing."""
    label, eq, dirs = text.partition("=")
    folders = [d for d in (dirs if eq else text).split(",") if d]
    missing = [d for d in folders if not os.path.isdir(d)]
    if (eq and not label) or not folders or missing:
        raise argparse.ArgumentTypeError(
            f"must be LABEL=DIR[,DIR...] or a run folder, every folder existing, got "
            f"{text!r}" + (f" ({', '.join(missing)} not found)" if missing else "")
        )
    return text


def _reference(text: str) -> tuple[str, float]:
    """An argparse type: ``LABEL=NUMBER`` (a finite number)."""
    label, _, value = text.partition("=")
    try:
        number = float(value)
    except ValueError:
        number = float("nan")
    if not label or number != number or number in (float("inf"), float("-inf")):
        raise argparse.ArgumentTypeError(f"must be LABEL=NUMBER, got {text!r}")
    return label, number


def _folder(text: str) -> str:
    """An argparse type: a folder to write into (created if missing)."""
    if not text or (os.path.exists(text) and not os.path.isdir(text)):
        raise argparse.ArgumentTypeError(
            f"must be a folder to write into, got {text!r}"
            + (" (an existing file)" if text else "")
        )
    return text


def _png(text: str) -> str:
    """An argparse type: the path of a PNG file to write."""
    if not text.lower().endswith(".png") or os.path.isdir(text):
        raise argparse.ArgumentTypeError(
            f"must be the path of a .png file to write, got {text!r}"
        )
    return text


def _defaults(command: str) -> dict:
    """``{dest: default}`` of a sub-command's options."""
    sub = next(
        a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction)
    )
    return {a.dest: a.default for a in sub.choices[command]._actions}


def _add_controller_options(parser, *, mode: str = "") -> None:
    """The options that name controllers (``evaluate``, ``plot --episode``): ``--checkpoint``,
    ``--which``, ``--label``, ``--policy``, ``--fixed-pid``, ``--simulator-pid``; ``mode``
    prefixes their help (``"--episode: "``)."""
    parser.add_argument(
        "--checkpoint",
        action="append",
        type=_existing_path,
        help=f"{mode}a training run folder or its checkpoint file (repeatable)",
    )
    parser.add_argument(
        "--which",
        default="last",
        choices=("last", "best"),
        help=f"{mode}which policy of each --checkpoint run: the end of training (default, "
        "the paper's) or the best periodic evaluation (best_policy.pt)",
    )
    parser.add_argument(
        "--label", type=_label, default=None, help=f"{mode}the checkpoint's name"
    )
    parser.add_argument(
        "--policy",
        action="append",
        type=_shipped_policy,
        help=f"{mode}a shipped policy by name, e.g. uuv-bier (repeatable; see "
        "torchrl_bier/data/policies)",
    )
    parser.add_argument(
        "--fixed-pid", action="store_true", help=f"{mode}the tuned fixed-pole PID"
    )
    parser.add_argument(
        "--smooth-pid",
        action="store_true",
        help=f"{mode}the smooth fixed PID (tuned under the steady-state |dW| bound; "
        "needs torchrl_bier/data/fixed_pid_poles_smooth.json)",
    )
    parser.add_argument(
        "--simulator-pid",
        action="store_true",
        help=f"{mode}the UUV Simulator's off-the-shelf PID (the paper's baseline)",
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
        type=_override,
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
    e.add_argument("--scenarios", type=_scenarios, default=",".join(TABLE_SCENARIOS))
    e.add_argument("--episodes", type=_int_type(1), default=500)
    e.add_argument("--seed", type=_int_type(0), default=0)
    e.add_argument(
        "--terminate-on-success",
        action="store_true",
        help="end episodes at success as in training (default: the full 500 steps, Table 1)",
    )
    e.add_argument(
        "--out", type=_folder, default="results", help="folder of the .md and .csv"
    )
    e.set_defaults(func=_cmd_evaluate)


def _add_plot(sub) -> None:
    pl = sub.add_parser(
        "plot",
        help="learning curves (moving mean, std shaded), or one evaluation episode "
        "(--episode), as PNG",
    )
    pl.add_argument(
        "--run",
        action="append",
        type=_run_spec,
        help="learning curves: LABEL=DIR[,DIR...] (seeds pooled) or a run folder",
    )
    pl.add_argument("--metric", type=_metric, default="episode/norm_return")
    pl.add_argument(
        "--eval-metric",
        type=_optional_metric,
        default="eval/norm_return_mean",
        help="second panel: the periodic deterministic evaluation ('' for none)",
    )
    pl.add_argument("--window", type=_int_type(1), default=100)
    pl.add_argument(
        "--reference", action="append", type=_reference, help="LABEL=VALUE dashed line"
    )
    _add_plot_episode_options(pl)
    pl.add_argument(
        "--out",
        type=_png,
        default=None,
        help="PNG to write (default learning_curves.png, or episode.png with --episode)",
    )
    pl.set_defaults(func=_cmd_plot)


def _add_plot_episode_options(pl) -> None:
    """``plot --episode`` and the options that only it reads."""
    pl.add_argument(
        "--episode",
        action="store_true",
        help="draw one evaluation episode of each controller on the same initial state "
        "and current: errors, poles, thrust (instead of learning curves)",
    )
    _add_controller_options(pl, mode="--episode: ")
    pl.add_argument(
        "--scenario", type=_scenario, default="baseline", help="--episode: scenario"
    )
    pl.add_argument(
        "--seed",
        type=_int_type(0),
        default=0,
        help="--episode: evaluation seed (as evaluate's --seed)",
    )
    pl.add_argument(
        "--episodes",
        type=_int_type(1),
        default=1,
        help="--episode: K of the evaluation the episode belongs to (as evaluate's "
        "--episodes; default 1)",
    )
    pl.add_argument(
        "--index",
        type=_int_type(0),
        default=0,
        help="--episode: which of the K episodes, in [0, K - 1] (default 0)",
    )


def _add_demo(sub) -> None:
    d = sub.add_parser(
        "demo", help="the README's main job: quick UUV training + evaluation"
    )
    d.add_argument("--log-dir", type=_folder, default="runs/demo")
    d.add_argument("--scenarios", type=_scenarios, default="baseline,s3")
    d.add_argument("--episodes", type=_int_type(1), default=100)
    d.add_argument(
        "overrides",
        nargs="*",
        type=_override,
        help="key=value overrides of the uuv-quick preset",
    )
    d.set_defaults(func=_cmd_demo)


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``torchrl-bier``: every argument is checked where it is
    parsed (see the module docstring)."""
    p = _ArgumentParser(prog="torchrl-bier", description=__doc__.split("\n")[0])
    p.add_argument(
        "--threads", type=_int_type(1), default=1, help="torch threads (default 1)"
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
    _threads(args.threads)
    try:
        return args.func(args)
    except ConfigError as err:
        print(f"torchrl-bier: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
