"""Deterministic evaluation of trained policies and of the fixed-PID baseline (Table 1).

The UUV metrics are those of :func:`torchrl_bier.envs.metrics.evaluate_controller`:
mean RMSE per episode under readings (a) ``sqrt(mean_t e_L2^2)`` and (b)
``mean_t e_L2 / sqrt(6)``, normalised return +- std, success rate and mean time to
success (steps of 0.05 s) over K episodes, all episodes of a scenario batched in one
env, and the control effort and smoothness of the delivered wrench
(:data:`~torchrl_bier.envs.metrics.CONTROL_QUALITY_METRICS`,
:guide:`docs/design-notes.md#metrics-control-quality`). Episodes run their full 500 steps by
default (the Table-1 metric);
``terminate_on_success=True`` ends them at success and labels the rows so (readings:
:guide:`docs/design-notes.md#envs-metrics`).

Examples:
    >>> from torchrl_bier.envs.baseline import fixed_pid_poles
    >>> rows = evaluate_table({"PID": fixed_pid_poles()}, scenarios=("s1",), num_episodes=4)
    >>> rows[0]["controller"], rows[0]["scenario"], rows[0]["horizon"]
    ('PID', 's1', 'full')
    >>> print(table_markdown(rows).splitlines()[0])  # doctest: +ELLIPSIS
    | scenario | PID RMSE (a) | PID RMSE (b) | PID norm. return | PID success | ...
    >>> print(table_terminal(rows).splitlines()[0])
    scenario  controller  norm. return    RMSE (b)  success  time to success

:func:`table_terminal` is the compact view a terminal shows (one line per scenario and
controller, at most 100 columns); :func:`table_markdown` is the full Table 1 that
:func:`write_table` writes next to the CSV.
"""

from __future__ import annotations

import csv
import os
from collections.abc import Callable, Iterable, Mapping
from typing import Any

import torch
from tensordict import TensorDictBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from torchrl_bier.checks import check_int
from torchrl_bier.envs.control_quality import STEADY_STATE_WINDOW
from torchrl_bier.envs.metrics import CONTROL_QUALITY_METRICS
from torchrl_bier.envs.scenarios import TABLE_SCENARIOS, get_scenario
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
        a success) and of :data:`~torchrl_bier.envs.metrics.CONTROL_QUALITY_METRICS`.
        Other tasks: ``return_mean``, ``return_std``.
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
        return {k: float(res[k]) for k in (*UUV_METRICS, *CONTROL_QUALITY_METRICS)}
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

    Every controller gets the same ``seed``: all face the same episodes.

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
        (steps; NaN if no episode succeeds) and the control quality,
        :data:`~torchrl_bier.envs.metrics.CONTROL_QUALITY_METRICS`.
    """
    pairs = [(name, sc) for name in controllers for sc in scenarios]
    iterator = pairs
    if progress:
        from tqdm.auto import tqdm

        iterator = tqdm(pairs, desc="evaluate", unit="scenario")
    options = dict(
        num_episodes=num_episodes,
        seed=seed,
        device=device,
        terminate_on_success=terminate_on_success,
    )
    return [_table_row(name, controllers[name], sc, options) for name, sc in iterator]


def _table_row(name: str, controller, scenario: str, options: dict) -> dict[str, Any]:
    """One controller's row on one scenario (see :func:`evaluate_table`)."""
    from torchrl_bier.envs.metrics import evaluate_controller

    env_kwargs = {}
    if isinstance(controller, tuple):
        controller, env_kwargs = controller
    res = evaluate_controller(controller, scenario=scenario, **options, **env_kwargs)
    return {
        "controller": name,
        "scenario": scenario,
        "horizon": HORIZON_LABELS[bool(res["terminate_on_success"])],
        "episodes": int(res["num_episodes"]),
        **{k: float(res[k]) for k in (*UUV_METRICS, *CONTROL_QUALITY_METRICS)},
    }


def _label(row: dict[str, Any]) -> str:
    horizon = row.get("horizon", HORIZON_LABELS[False])
    return (
        row["controller"]
        if horizon == HORIZON_LABELS[False]
        else f"{row['controller']} [{horizon}]"
    )


#: The optional control-quality columns of the tables: ``(key, markdown heading,
#: terminal heading, format)``; a table shows them when every row has the keys (rows of
#: older runs do not).
QUALITY_COLUMNS = (
    ("effort_force_mean", "effort F (N)", "effort F (N)", "{:.0f}"),
    ("effort_moment_mean", "effort M (N m)", "effort M (N m)", "{:.0f}"),
    ("thruster_power_mean", "thruster power", "power", "{:.3f}"),
    ("wrench_rate_force_max", r"max \|dW\| F (N)", "|dW| F (N)", "{:.0f}"),
    ("wrench_rate_moment_max", r"max \|dW\| M (N m)", "|dW| M (N m)", "{:.0f}"),
    ("frequency_score_mean", "freq. score", "freq.", "{:.2f}"),
)


def has_quality(rows: list[dict[str, Any]]) -> bool:
    """Whether every row has the control-quality columns (:data:`QUALITY_COLUMNS`)."""
    return bool(rows) and all(k in r for r in rows for k, *_ in QUALITY_COLUMNS)


def quality_cells(row: dict[str, Any]) -> list[str]:
    """A row's control-quality cells in :data:`QUALITY_COLUMNS`' order (``-`` for NaN).

    Examples:
        >>> quality_cells({"effort_force_mean": 212.4, "effort_moment_mean": 150.0,
        ...     "thruster_power_mean": 0.3271, "wrench_rate_force_max": 231.3,
        ...     "wrench_rate_moment_max": float("nan"), "frequency_score_mean": 0.544})
        ['212', '150', '0.327', '231', '-', '0.54']
    """
    out = []
    for key, _, _, fmt in QUALITY_COLUMNS:
        value = float(row[key])
        out.append("-" if value != value else fmt.format(value))
    return out


def table_markdown(rows: list[dict[str, Any]]) -> str:
    """``rows`` as the paper's Table 1 in Markdown: one row per scenario.

    Per controller: RMSE (a) and (b), normalised return +- std, success rate and mean time
    to success (steps; ``-`` without a successful episode), then, when every row has
    them, the control quality (:data:`QUALITY_COLUMNS`: mean ``|W|`` over the force and
    the moment DoFs, the thruster-power proxy, the largest steady-state mean ``|dW|`` per
    step of a force and of a moment DoF, the frequency score). A controller evaluated
    with episodes ending at success is labelled ``"<name> [ends at success]"``.
    """
    names = list(dict.fromkeys(_label(r) for r in rows))
    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    cell = {(_label(r), r["scenario"]): r for r in rows}
    quality = has_quality(rows)
    columns = (
        "RMSE (a)",
        "RMSE (b)",
        "norm. return",
        "success",
        "time to success (steps)",
    ) + (tuple(c[1] for c in QUALITY_COLUMNS) if quality else ())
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
                ] + (quality_cells(r) if quality else [])
        lines.append(f"| {sc} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


#: The widest line :func:`table_terminal` prints (a terminal's default 80 columns, plus
#: room for long controller labels).
TERMINAL_WIDTH = 100


def _shorten(text: str, width: int) -> str:
    """``text`` cut to ``width`` with ``...``, a trailing ``" [horizon]"`` kept whole."""
    if len(text) <= width:
        return text
    name, bracket, rest = text.rpartition(" [")
    suffix = bracket + rest if bracket and len(bracket + rest) + 4 <= width else ""
    head = name if suffix else text
    return head[: max(width - len(suffix) - 3, 1)] + "..." + suffix


_TERMINAL_HEAD = (
    "scenario",
    "controller",
    "norm. return",
    "RMSE (b)",
    "success",
    "time to success",
)


def _terminal_cells(r: dict[str, Any]) -> tuple[str, ...]:
    """One row's cells in :data:`_TERMINAL_HEAD`'s order."""
    tts = r["time_to_success_mean"]
    return (
        r["scenario"],
        _label(r),
        f"{r['norm_return_mean']:.3f} +- {r['norm_return_std']:.3f}",
        f"{r['rmse_step_mean']:.3f}",
        f"{r['success_rate']:.3f}",
        "-" if tts != tts else f"{tts:.0f} steps",
    )


def _terminal_widths(head, body, width: int, gap: int) -> list[int]:
    """Column widths within ``width``: the free-text columns cut, the controller's
    first."""
    widths = [max([len(h)] + [len(b[i]) for b in body]) for i, h in enumerate(head)]
    spare = width - (sum(widths) + gap * (len(widths) - 1))
    if spare < 0:
        for i in (1, 0):
            cut = min(-spare, widths[i] - len(head[i]))
            widths[i] -= cut
            spare += cut
    return widths


def table_terminal(rows: list[dict[str, Any]], *, width: int = TERMINAL_WIDTH) -> str:
    """``rows`` as a compact aligned table for a terminal: one line per (scenario,
    controller), grouped by scenario.

    Columns: scenario, controller, normalised return +- std, RMSE (b), success rate and
    mean time to success (steps of 0.05 s; ``-`` without a success). Labels too long for
    ``width`` are cut with ``...``; :func:`table_markdown` is the full table. When every
    row has the control-quality columns (:data:`QUALITY_COLUMNS`), a second block of the
    same lines follows: mean ``|W|`` over the force DoFs (N) and the moment DoFs (N m),
    the thruster-power proxy, the largest steady-state mean ``|dW|`` per step of a force
    DoF (N) and of a moment DoF (N m), and the frequency score.

    Args:
        rows: :func:`evaluate_table`'s rows.
        width: the widest line allowed (>= 60).

    Examples:
        >>> rows = [{"controller": "PID", "scenario": "s1", "rmse_step_mean": 0.1,
        ...     "norm_return_mean": 0.8, "norm_return_std": 0.05, "success_rate": 1.0,
        ...     "time_to_success_mean": 212.4}]
        >>> print(table_terminal(rows))
        scenario  controller  norm. return    RMSE (b)  success  time to success
        s1        PID         0.800 +- 0.050     0.100    1.000        212 steps
    """
    check_int("width", width, minimum=60)
    order = {sc: i for i, sc in enumerate(dict.fromkeys(r["scenario"] for r in rows))}
    # scenario-major, stable
    rows = sorted(rows, key=lambda r: order[r["scenario"]])
    body = [_terminal_cells(r) for r in rows]
    right = (False, False, False, True, True, True)
    text = _aligned(_TERMINAL_HEAD, body, right, width)
    if not has_quality(rows):
        return text
    head = ("scenario", "controller", *(c[2] for c in QUALITY_COLUMNS))
    body = [(r["scenario"], _label(r), *quality_cells(r)) for r in rows]
    right = (False, False) + (True,) * len(QUALITY_COLUMNS)
    start, stop = STEADY_STATE_WINDOW
    title = f"control quality (|dW|: steady state, steps {start}..{stop}):"
    return "\n".join([text, "", title, _aligned(head, body, right, width)])


def _aligned(head, body, right, width: int) -> str:
    """``head`` and ``body`` as aligned lines within ``width``."""
    gap = 2
    widths = _terminal_widths(head, body, width, gap)

    def line(cells) -> str:
        out = [
            _shorten(c, w).rjust(w) if r else _shorten(c, w).ljust(w)
            for c, w, r in zip(cells, widths, right, strict=True)
        ]
        return (" " * gap).join(out).rstrip()

    return "\n".join([line(head), *(line(b) for b in body)])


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


def _applied_poles(env, observation: torch.Tensor) -> torch.Tensor | None:
    """The poles (s) the PID applied at the step just taken, from ``o_t``'s ``a_{t-1}``
    (None for an env without pole placement)."""
    from torchrl_bier.envs.observation import OBSERVATION_LAYOUT, UUVObservation

    obs_t = next((t for t in env.transform if isinstance(t, UUVObservation)), None)
    if obs_t is None:  # not a pole-placement env (e.g. the simulator's gains PID)
        return None
    poles = observation[..., OBSERVATION_LAYOUT["prev_action"]].double()
    if obs_t.normalize:  # invert UUVObservation's affine map to [-1, 1]
        half = 0.5 * (obs_t.pole_high - obs_t.pole_low)
        poles = poles * half + (obs_t.pole_low + half)
    return poles


def episode_traces(
    controllers: Mapping[str, Any],
    *,
    scenario: str = "baseline",
    seed: int = 0,
    num_episodes: int = 1,
    index: int = 0,
    max_steps: int | None = None,
) -> dict[str, dict[str, Any]]:
    """Step-by-step record of one evaluation episode for each controller.

    Episode ``index`` of ``num_episodes`` is the one :func:`evaluate_table` scores, the
    same for every controller (full horizon).

    Args:
        controllers: as :func:`evaluate_table`'s (18 fixed poles, a callable policy, or a
            ``(controller, env_kwargs)`` pair; ``env_kwargs`` may name an ``env_factory``).
        scenario: ``"train"``, ``"baseline"`` or ``"s1"`` .. ``"s6"``.
        seed, num_episodes: the evaluation seed and K of the batch the episode belongs to.
        index: which episode of the batch, in ``[0, num_episodes)``.
        max_steps: record the first ``max_steps`` steps only (default: the whole horizon).

    Returns:
        ``{label: trace}``, numpy arrays over the steps ``t = 1..T``: ``errors`` ``[T, 6]``,
        ``poles`` ``[T, 18]`` (s, as applied; None without pole placement), ``wrench``
        ``[T, 6]`` (delivered), ``e_l2`` and ``success`` ``[T]``; and ``dt`` (s),
        ``success_threshold``, ``time_to_success`` (from 1, -1 if never), ``norm_return``.

    Examples:
        >>> from torchrl_bier.envs.baseline import fixed_pid_poles
        >>> tr = episode_traces({"PID": fixed_pid_poles()}, scenario="s1", max_steps=20)
        >>> tr["PID"]["errors"].shape, tr["PID"]["poles"].shape, tr["PID"]["wrench"].shape
        ((20, 6), (20, 18), (20, 6))
    """
    check_int("num_episodes", num_episodes, minimum=1)
    check_int("index", index, minimum=0, maximum=num_episodes - 1)
    if max_steps is not None:
        check_int("max_steps", max_steps, minimum=1)
    name = get_scenario(scenario).name
    traces = {}
    for label, controller in controllers.items():
        env, policy = _trace_env(controller, scenario, name, seed, num_episodes)
        horizon = int(env.base_env.max_episode_steps)
        steps = horizon if max_steps is None else min(max_steps, horizon)
        stack = _record_episode(env, policy, index, steps)
        traces[label] = _trace_arrays(stack, env)
        env.close()
    return traces


def _trace_env(controller, scenario: str, name: str, seed: int, num_episodes: int):
    """The evaluation env of one :func:`episode_traces` controller and its policy."""
    from torchrl_bier.envs.factory import make_uuv_env
    from torchrl_bier.envs.metrics import _pole_policy, scenario_seed

    env_kwargs = {}
    if isinstance(controller, tuple):
        controller, env_kwargs = controller
    env_kwargs = dict(env_kwargs)
    env_factory = env_kwargs.pop("env_factory", None) or make_uuv_env
    env = env_factory(
        scenario,
        num_envs=num_episodes,
        seed=scenario_seed(seed, name),
        terminate_on_success=False,
        **env_kwargs,
    )
    policy = (
        _pole_policy(controller, env)
        if isinstance(controller, torch.Tensor)
        else controller
    )
    return env, policy


def _record_episode(env, policy, index: int, steps: int) -> dict[str, torch.Tensor]:
    """Episode ``index``'s entries over ``steps`` steps, stacked (float64)."""
    keys = ("errors", "e_l2", "applied_wrench", "success")
    rec: dict[str, list] = {k: [] for k in (*keys, "poles")}
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        td = env.reset()
        for _ in range(steps):
            td = env.step(policy(td))
            nxt = td.get("next")
            for k in keys:
                rec[k].append(nxt.get(k)[index].reshape(-1).double())
            obs = nxt.get("observation", None)
            poles = None if obs is None else _applied_poles(env, obs[index])
            if poles is not None:
                rec["poles"].append(poles)
            td = env.step_mdp(td)
    return {k: torch.stack(v).cpu() for k, v in rec.items() if v}


def _trace_arrays(stack: dict[str, torch.Tensor], env) -> dict[str, Any]:
    """The numpy trace of :func:`episode_traces` from the stacked CPU tensors."""
    from torchrl_bier.envs.metrics import normalised_return, time_to_success

    e_l2, success = stack["e_l2"].reshape(-1), stack["success"].reshape(-1).bool()
    return {
        "errors": stack["errors"].numpy(),
        "poles": stack["poles"].numpy() if "poles" in stack else None,
        "wrench": stack["applied_wrench"].numpy(),
        "e_l2": e_l2.numpy(),
        "success": success.numpy(),
        "dt": float(env.base_env.dt),
        "success_threshold": float(env.base_env.success_threshold),
        "time_to_success": int(time_to_success(success)),
        "norm_return": float(normalised_return(e_l2)),
    }


def fixed_pid_references(config: TrainConfig, *, num_episodes: int) -> dict[str, float]:
    """The fixed PID's normalised return on the two kinds of episode a UUV run logs.

    - ``"training"``: episodes like the run's training episodes (``config.scenario``,
      ``config.uuv_task``, ending at success unless ``success_mode="continue"``; the
      normalised return averaged over the steps until the end), the like of the
      trainer's ``episode/norm_return``; ``num_episodes`` of them, seed
      ``config.seed``;
    - ``"evaluation"``: the episodes of the trainer's periodic evaluation
      (``eval/norm_return_mean``: ``config.eval_episodes`` full-horizon ``"baseline"``
      episodes, seed ``config.seed + 10000``, the paper's task constants), the same
      episodes.

    Examples:
        >>> from torchrl_bier.training.config import get_preset, apply_overrides
        >>> cfg = apply_overrides(get_preset("uuv-quick"), ["eval_episodes=2"])
        >>> ref = fixed_pid_references(cfg, num_episodes=2)
        >>> sorted(ref), ref["training"] < ref["evaluation"]  # it ends at success
        (['evaluation', 'training'], True)
    """
    from torchrl_bier.envs.baseline import fixed_pid_poles
    from torchrl_bier.envs.metrics import evaluate_controller

    poles = fixed_pid_poles()
    training = evaluate_controller(
        poles,
        scenario=config.scenario,
        num_episodes=num_episodes,
        seed=config.seed,
        device=config.device,
        task=config.uuv_task,
        terminate_on_success=config.uuv_task.success_mode != "continue",
    )
    evaluation = evaluate_controller(
        poles,
        scenario="baseline",
        num_episodes=config.eval_episodes,
        seed=config.seed + 10_000,
        device=config.device,
    )
    return {
        "training": float(training["norm_return_mean"]),
        "evaluation": float(evaluation["norm_return_mean"]),
    }


def policy_controller(actor, config: TrainConfig):
    """The ``(controller, env_kwargs)`` pair of :func:`evaluate_table` for a trained actor."""
    return deterministic(actor), uuv_env_kwargs(config)
