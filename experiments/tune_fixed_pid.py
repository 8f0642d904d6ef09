"""Tune the fixed-pole PID baseline offline on the training distribution (writes the shipped JSON).

Optimiser: scipy's differential evolution (``vectorized=True``), maximising an objective over
``--episodes`` training episodes per candidate. ``--objective``:

- ``full_horizon`` (default): the Table-1 metric, the mean normalised return
  (docs/paper.md#the-metrics) over full 500-step episodes
  (``RexROV2Env(terminate_on_success=False)``; success does not end the episode). Written to
  ``torchrl_bier/data/fixed_pid_poles.json``.
- ``training_return``: the undiscounted training return, the sum of the rewards with the success
  bonus (1000, paid instead of the tracking reward on the success step), episodes ending at
  success as in training (``terminate_on_success=True``). Written to
  ``torchrl_bier/data/fixed_pid_poles_training_return.json``.

``--smooth`` (with ``full_horizon``) tunes the smooth fixed PID: the normalised return under a
steady-state smoothness bound, as a penalty (:func:`smoothness_penalty`): a candidate's objective
is its mean normalised return minus ``lambda * sum_d max(0, r_d / b_d - 1)``, with ``r_d`` its
mean ``|dW_d|`` per step over steps ``--smooth-window`` (200..500) of its episodes and ``b_d``
the bound (``--smooth-bound-force`` 50 N for ``X, Y, Z``, ``--smooth-bound-moment`` 50 N m for
``K, M, N``), ``lambda = --smooth-penalty`` (1.0: a DoF at twice its bound costs the whole
return, so the bound acts as a constraint; a candidate within it pays nothing).
``--smooth-worst F`` (default 1) takes ``r_d`` over the worst fraction ``F`` of the
candidate's episodes instead of all of them (:func:`worst_mean`, a CVaR): the chatter is
a limit cycle that some episodes enter and most do not, so a bound on the mean of a
training distribution does not carry to a scenario where many episodes enter it (S6);
a bound on the worst 20 % holds on every sub-population of at least that share. Written to
``torchrl_bier/data/fixed_pid_poles_smooth.json`` (objective ``"smooth"``; the shipped records
are left alone). The reading: docs/design-notes.md#pid-steady-state-chatter.

Search:

- Search space: log time constants, in two stages. Stage 1 searches one time constant per DoF,
  used as a triple real pole (6 dimensions: the three poles of a DoF are interchangeable, so the
  18-dimensional space has a 3! symmetry per DoF and its diagonal is the natural first cut).
  Stage 2 (``--refine-maxiter > 0``) searches all 18 poles with a population drawn around the
  stage-1 optimum (log-normal spread ``--init-spread``, the optimum itself as one member).
  ``--init-constants`` puts the constant-pole controllers of :data:`CONSTANTS` into stage 1's
  initial population (the rest latin hypercube); ``--init-poles`` puts a known pole set into both
  stages' initial populations (stage 1: its per-DoF geometric mean as a triple pole; stage 2:
  itself), so that the search starts from the best controller known.
- Batched: the whole population is simulated in ONE batched environment of
  ``popsize * episodes`` vehicles; population member i always occupies the same slot of the batch.
- Common random numbers: every generation resets with the same seed, so slot i always sees the same
  episodes, and DE's selection (trial i against member i) compares the two on identical episodes.
- Final choice: the best ``--finalists`` distinct members are re-scored on the same
  ``--final-episodes`` fresh training episodes (seed ``--seed + 1``; the environment is re-seeded
  before each controller: common random numbers); the best on the objective is written.
- Check: the constant-pole controllers (all 18 poles = c for c in :data:`CONSTANTS`) are scored on
  those same episodes; the script prints the comparison table (both objectives, both RMSE
  readings, success rate, time to success) and records it, with ``beats_every_constant``.

Run (one core, low priority; at most about 10 CPU-minutes with the defaults: the stage budgets
are CPU seconds of this process, so the result does not depend on the machine's load)::

    OMP_NUM_THREADS=1 nice -n 10 .venv/bin/python -m experiments.tune_fixed_pid
    OMP_NUM_THREADS=1 nice -n 10 .venv/bin/python -m experiments.tune_fixed_pid \\
        --objective training_return
    # the smooth fixed PID (torchrl_bier/data/fixed_pid_poles_smooth.json):
    OMP_NUM_THREADS=1 nice -n 10 .venv/bin/python -m experiments.tune_fixed_pid --smooth \\
        --init-constants --init-poles <18 poles of the shipped record, comma-separated>
    # the comparison table of the shipped records against the constants, without tuning:
    OMP_NUM_THREADS=1 .venv/bin/python -m experiments.tune_fixed_pid --compare-only

The output JSON holds the poles and the metadata of the run (objective, optimiser, budget, seeds,
scores, the constant-pole comparison, date, command, wall time, and the poles it replaced).
"""

from __future__ import annotations

import sys

if not __package__:  # run as a file: the imports below need the package
    sys.exit(
        "run it as a module, from the repository root: python -m experiments.tune_fixed_pid"
    )

import argparse
import datetime
import json
import math
import time
from pathlib import Path

import numpy as np
import torch

from experiments.tuning import (
    BatchLog,
    around,
    finalists,
    latin_hypercube,
    tune_stage,
)
from torchrl_bier.envs import PIDConfig, fixed_pid_poles, make_uuv_env, run_episodes
from torchrl_bier.envs.control_quality import FORCE_DOFS, STEADY_STATE_WINDOW
from torchrl_bier.envs.metrics import DOF_NAMES
from torchrl_bier.envs.scenarios import SCENARIOS

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "torchrl_bier" / "data"
DEFAULT_OUT = {
    "full_horizon": DATA / "fixed_pid_poles.json",
    "training_return": DATA / "fixed_pid_poles_training_return.json",
}
OBJECTIVES = tuple(DEFAULT_OUT)
#: The smooth fixed PID's record (``--smooth``).
SMOOTH_OUT = DATA / "fixed_pid_poles_smooth.json"
#: Constant-pole controllers the tuned PID must beat (all 18 poles = c, seconds).
CONSTANTS = (0.025, 0.05, 0.1, 0.2, 0.3, 0.5, 1.0, 2.0, 3.338)


def expand(x: np.ndarray, structure: str, base: np.ndarray | None = None) -> np.ndarray:
    """Search vector(s) ``[..., d]`` -> poles ``[..., 18]`` (DoF-major).

    Without ``base``, ``x`` is log time constants (``"triple"``: one per DoF, used for its
    three poles). With ``base`` (the box search, ``--box-kappa``), ``x`` is log factors on
    the 18 base poles (``"triple"``: one factor per DoF, as the ``residual_dof`` action
    mode), so that ``x = 0`` is ``base`` and ``|x| <= kappa`` is the policy's action box
    ``tau_pid * exp(kappa * a)``, ``|a| <= 1``; the poles are clipped to the PID's bounds
    as the residual modes clip them.
    """
    if structure == "triple":
        x = np.repeat(x, 3, axis=-1)
    if base is None:
        return np.exp(x)
    return np.clip(base * np.exp(x), PIDConfig.tau_min, PIDConfig.tau_max)


def box_base(args) -> np.ndarray | None:
    """The box search's base poles (``--box-base``, default the shipped training-tuned
    PID's), or None without ``--box-kappa``."""
    if args.box_kappa is None:
        return None
    if args.box_base is not None:
        return np.array(args.box_base, dtype=np.float64)
    return np.array(fixed_pid_poles().tolist(), dtype=np.float64)


def search_bounds(args, structure: str) -> tuple:
    """The search box of a stage: ``(lo, hi)`` per dimension (log tau, or log factors
    ``+-kappa`` in the box search)."""
    if args.box_kappa is not None:
        return -args.box_kappa, args.box_kappa
    return math.log(PIDConfig.tau_min), math.log(PIDConfig.tau_max)


def objective_value(out: dict, objective: str) -> torch.Tensor:
    """Per-episode objective of :func:`run_episodes`' output."""
    return out["norm_return"] if objective == "full_horizon" else out["return"]


def smooth_bounds(force: float, moment: float) -> torch.Tensor:
    """The per-DoF bounds ``[6]`` on the steady-state mean ``|dW|`` (N, N m)."""
    if not (force > 0 and moment > 0):
        raise ValueError(f"the smoothness bounds must be > 0, got {force}, {moment}")
    return torch.tensor(
        [force if d in FORCE_DOFS else moment for d in range(6)], dtype=torch.float64
    )


def smoothness_penalty(
    rate: torch.Tensor, bounds: torch.Tensor, penalty: float
) -> torch.Tensor:
    """``penalty * sum_d max(0, rate_d / bound_d - 1)`` per row of ``rate`` ``[..., 6]``
    (the mean ``|dW|`` per step of each DoF; 0 within the bounds).

    Examples:
        >>> b = smooth_bounds(50.0, 50.0)
        >>> smoothness_penalty(torch.tensor([[40.0, 100, 0, 75, 0, 0]]), b, 1.0).tolist()
        [1.5]
    """
    return penalty * (rate.double() / bounds - 1.0).clamp_min(0.0).sum(-1)


def worst_mean(rate: torch.Tensor, fraction: float) -> torch.Tensor:
    """Per DoF, the mean of ``rate`` ``[..., E, 6]`` over its worst ``ceil(fraction * E)``
    episodes (the largest rates): ``[..., 6]``. ``fraction = 1`` is the plain mean; below 1
    it is the upper-tail mean (a CVaR), so that a bound on it also bounds the mean of
    every sub-population that holds at least ``fraction`` of the episodes.

    Examples:
        >>> r = torch.tensor([[1.0, 0, 0, 0, 0, 0], [3, 0, 0, 0, 0, 0], [8, 0, 0, 0, 0, 0]])
        >>> worst_mean(r, 1.0)[0].item(), worst_mean(r, 0.5)[0].item()
        (4.0, 5.5)
    """
    if not 0.0 < fraction <= 1.0:
        raise ValueError(f"fraction must be in (0, 1], got {fraction}")
    k = max(1, math.ceil(fraction * rate.shape[-2] - 1e-9))
    return rate.double().topk(k, dim=-2).values.mean(-2)


def member_scores(out: dict, args, members: int) -> torch.Tensor:
    """Per-episode scores of ``members`` candidates (member-major) for DE: the objective,
    minus (with ``--smooth``) each member's penalty on its steady-state ``|dW|``: the mean
    over its episodes (``--smooth-worst 1``) or over its worst ``--smooth-worst`` fraction
    of them, so that the member's mean score is its return minus that penalty."""
    score = objective_value(out, args.objective).double()
    if not args.smooth:
        return score
    rate = worst_mean(
        out["wrench_rate"].double().reshape(members, -1, 6), args.smooth_worst
    )
    bounds = smooth_bounds(args.smooth_bound_force, args.smooth_bound_moment)
    pen = smoothness_penalty(rate, bounds, args.smooth_penalty)
    return score - pen.repeat_interleave(score.shape[0] // members)


def score_controllers(
    poles: list[torch.Tensor],
    *,
    episodes: int,
    seed: int,
    scenario: str = "train",
    smooth=None,
) -> list[dict]:
    """Every controller on the same ``episodes`` training episodes (re-seeded: common
    random numbers).

    Each is run twice: over the full horizon (the Table-1 metrics, and the steady-state mean
    ``|dW|`` of each DoF) and with episodes ending at success (the training return, and the
    normalised return of that reading). ``smooth``: the ``--smooth`` arguments, to add
    ``smooth_objective`` (the normalised return minus the penalty).
    """
    full_env = make_uuv_env(
        scenario, num_envs=episodes, seed=seed, terminate_on_success=False
    )
    term_env = make_uuv_env(
        scenario, num_envs=episodes, seed=seed, terminate_on_success=True
    )
    rows = []
    for p in poles:
        full_env.set_seed(seed)
        f = run_episodes(full_env, p)
        term_env.set_seed(seed)
        t = run_episodes(term_env, p, terminate_on_success=True)
        tts = f["time_to_success"][f["success"]].double()
        rate = f["wrench_rate"].double().mean(0)
        rows.append(
            {
                "norm_return_mean": float(f["norm_return"].double().mean()),
                "norm_return_std": float(f["norm_return"].double().std(unbiased=False)),
                "rmse_mean": float(f["rmse"].double().mean()),
                "rmse_step_mean": float(f["rmse_step"].double().mean()),
                "success_rate": float(f["success"].double().mean()),
                "time_to_success_mean": float(tts.mean()) if len(tts) else math.nan,
                "training_return_mean": float(t["return"].double().mean()),
                "training_return_std": float(t["return"].double().std(unbiased=False)),
                "terminating_norm_return_mean": float(t["norm_return"].double().mean()),
                **{
                    f"wrench_rate_{d}_mean": float(r)
                    for d, r in zip(DOF_NAMES, rate, strict=True)
                },
            }
        )
        if smooth is not None:
            bounds = smooth_bounds(
                smooth.smooth_bound_force, smooth.smooth_bound_moment
            )
            worst = worst_mean(f["wrench_rate"], smooth.smooth_worst)
            rows[-1].update(
                {
                    f"wrench_rate_{d}_worst": float(r)
                    for d, r in zip(DOF_NAMES, worst, strict=True)
                }
            )
            pen = float(smoothness_penalty(worst, bounds, smooth.smooth_penalty))
            rows[-1]["smooth_objective"] = rows[-1]["norm_return_mean"] - pen
    return rows


def comparison_markdown(names: list[str], rows: list[dict]) -> str:
    """The constant-pole comparison as a markdown table."""
    lines = [
        "| controller | norm. return (full 500 steps) | RMSE (a) | RMSE (b) | success "
        "| time to success "
        "(steps) | training return (ends at success) | norm. return (ends at success) "
        "| max steady-state \\|dW\\| F (N) / M (N m) |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for name, r in zip(names, rows, strict=True):
        tts = r["time_to_success_mean"]
        rate = [r[f"wrench_rate_{d}_mean"] for d in DOF_NAMES]
        lines.append(
            f"| {name} | {r['norm_return_mean']:.4f} +- {r['norm_return_std']:.4f} | "
            f"{r['rmse_mean']:.3f} | "
            f"{r['rmse_step_mean']:.4f} | {r['success_rate']:.3f} | "
            f"{'-' if tts != tts else f'{tts:.0f}'} | "
            f"{r['training_return_mean']:.0f} +- {r['training_return_std']:.0f} | "
            f"{r['terminating_norm_return_mean']:.4f} | "
            f"{max(rate[:3]):.0f} / {max(rate[3:]):.0f} |"
        )
    return "\n".join(lines)


def constant_comparison(
    poles: dict[str, torch.Tensor],
    *,
    episodes: int,
    seed: int,
    scenario: str = "train",
    smooth=None,
) -> tuple[list[dict], str]:
    """``poles`` (named) and the constants on the same episodes; the rows (named) and
    the markdown."""
    names = list(poles) + [f"constant {c:g}" for c in CONSTANTS]
    candidates = list(poles.values()) + [torch.full((18,), c) for c in CONSTANTS]
    rows = score_controllers(
        candidates, episodes=episodes, seed=seed, scenario=scenario, smooth=smooth
    )
    table = comparison_markdown(names, rows)
    return [{"controller": n, **r} for n, r in zip(names, rows, strict=True)], table


def _objective_key(objective: str, smooth: bool = False) -> str:
    if smooth:
        return "smooth_objective"
    return "norm_return_mean" if objective == "full_horizon" else "training_return_mean"


def compare_only(args) -> None:
    """Prints the comparison table of the shipped records (and the poles they replaced)
    against the constants."""
    poles = {}
    for objective, path in DEFAULT_OUT.items():
        if path.is_file():
            rec = json.loads(path.read_text())
            poles[f"tuned ({objective})"] = torch.tensor(rec["poles"])
            if rec.get("previous") and objective == "full_horizon":
                poles["previous tuned (ends at success)"] = torch.tensor(
                    rec["previous"]["poles"]
                )
    if SMOOTH_OUT.is_file():
        poles["tuned (smooth)"] = torch.tensor(
            json.loads(SMOOTH_OUT.read_text())["poles"]
        )
    rows, table = constant_comparison(
        poles, episodes=args.final_episodes, seed=args.seed + 1
    )
    print(
        f"{args.final_episodes} training episodes, seed {args.seed + 1}, the same for "
        "every controller:"
    )
    print(table)
    for objective in OBJECTIVES:
        name = f"tuned ({objective})"
        if name in poles:
            key = _objective_key(objective)
            best_const = max(
                (r for r in rows if r["controller"].startswith("constant")),
                key=lambda r: r[key],
            )
            mine = next(r for r in rows if r["controller"] == name)
            print(
                f"{name}: {key} {mine[key]:.4f} vs best constant ({best_const['controller']}) "
                f"{best_const[key]:.4f}: "
                f"{'beats' if mine[key] > best_const[key] else 'does NOT beat'} every constant"
            )


def _previous_record(path: Path) -> dict | None:
    """The record this run replaces, kept for reference (the original one across reruns)."""
    if not path.is_file():
        return None
    rec = json.loads(path.read_text())
    if "previous" in rec:
        return rec["previous"]
    keep = ("poles", "objective", "date", "command", "score")
    return {k: rec[k] for k in keep if k in rec}


def _window(text: str) -> tuple[int, int]:
    try:
        start, stop = (int(x) for x in text.split(","))
    except ValueError as err:
        raise argparse.ArgumentTypeError(
            f"must be start,stop (two integers), got {text!r}"
        ) from err
    if not 1 <= start < stop <= 500:
        raise argparse.ArgumentTypeError(
            f"must satisfy 1 <= start < stop <= 500, got {text!r}"
        )
    return start, stop


def _add_smooth_options(parser) -> None:
    """``--smooth`` and its bounds, penalty and window."""
    parser.add_argument(
        "--smooth",
        action="store_true",
        help="tune the smooth fixed PID: the normalised return minus the penalty on the "
        "steady-state mean |dW| above the bounds (default --out: "
        "torchrl_bier/data/fixed_pid_poles_smooth.json)",
    )
    parser.add_argument(
        "--smooth-bound-force", type=float, default=50.0, help="N, per force DoF"
    )
    parser.add_argument(
        "--smooth-bound-moment", type=float, default=50.0, help="N m, per moment DoF"
    )
    parser.add_argument(
        "--smooth-penalty",
        type=float,
        default=1.0,
        help="lambda: the penalty per unit of relative excess over a bound",
    )
    parser.add_argument(
        "--smooth-worst",
        type=float,
        default=1.0,
        metavar="FRACTION",
        help="the bound holds on the mean |dW| over the worst FRACTION of a candidate's "
        "episodes, per DoF (1: over all of them; 0.2: the worst 20 %%, a CVaR that also "
        "bounds every sub-population of at least that share)",
    )
    parser.add_argument(
        "--smooth-window",
        type=_window,
        default=STEADY_STATE_WINDOW,
        help="steps start,stop (from 1, both included) of the steady state",
    )


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``python -m experiments.tune_fixed_pid``."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--objective", choices=OBJECTIVES, default="full_horizon")
    parser.add_argument(
        "--scenario",
        choices=tuple(SCENARIOS),
        default="train",
        help="the episodes tuned on (default: the training distribution; another "
        "scenario gives experiments/oracle_pid.py's per-scenario oracle; needs --out)",
    )
    parser.add_argument(
        "--episodes", type=int, default=64, help="training episodes per candidate"
    )
    parser.add_argument(
        "--popsize", type=int, default=5, help="scipy popsize multiplier"
    )
    parser.add_argument("--maxiter", type=int, default=40)
    parser.add_argument(
        "--seed", type=int, default=0, help="optimiser seed and episode seed"
    )
    parser.add_argument("--final-episodes", type=int, default=500)
    parser.add_argument("--finalists", type=int, default=5)
    parser.add_argument(
        "--time-budget", type=float, default=300.0, help="CPU seconds for stage 1"
    )
    parser.add_argument(
        "--refine-popsize", type=int, default=2, help="stage 2 popsize multiplier"
    )
    parser.add_argument(
        "--refine-maxiter",
        type=int,
        default=30,
        help="stage 2 generations (0: no stage 2)",
    )
    parser.add_argument(
        "--refine-time-budget",
        type=float,
        default=240.0,
        help="CPU seconds for stage 2",
    )
    parser.add_argument(
        "--init-spread",
        type=float,
        default=0.3,
        help="stage 2 initial spread (log tau)",
    )
    parser.add_argument(
        "--init-constants",
        action="store_true",
        help="put the constant-pole controllers into stage 1's initial population",
    )
    parser.add_argument(
        "--init-poles",
        type=lambda t: [float(x) for x in t.split(",")],
        default=None,
        help="18 comma-separated poles (s) to put into both stages' initial populations",
    )
    _add_smooth_options(parser)
    parser.add_argument(
        "--box-kappa",
        type=float,
        default=None,
        help="search inside the policy's action box: poles base * exp(r), |r| <= "
        "kappa (stage 1: one r per DoF; stage 2: 18); needs --out",
    )
    parser.add_argument(
        "--box-base",
        type=lambda t: [float(x) for x in t.split(",")],
        default=None,
        help="with --box-kappa: the box's 18 base poles (s) (default: the shipped "
        "training-tuned PID's)",
    )
    parser.add_argument(
        "--compare-only",
        action="store_true",
        help="print the shipped records against the constant-pole controllers, then exit",
    )
    parser.add_argument(
        "--out", type=Path, default=None, help="output JSON (default: by objective)"
    )
    return parser


def _stage_init(args, structure: str, members: int, init_best: np.ndarray | None):
    """A stage's initial population: stage 1 latin hypercube (with the constants and the
    known poles when asked), stage 2 around stage 1's best (the known poles second)."""
    lo, hi = search_bounds(args, structure)
    dim = 6 if structure == "triple" else 18
    known = None if args.init_poles is None else np.log(np.array(args.init_poles))
    if args.box_kappa is not None:  # the box's base itself (r = 0) is the known member
        known = np.zeros(18)
    if init_best is not None:  # around the previous stage's best, log-normal spread
        init = around(
            init_best, args.init_spread, lo, hi, members=members, seed=args.seed
        )
        if known is not None:
            init[1] = known
        return init
    if not (args.init_constants or known is not None):
        return "latinhypercube"
    init = latin_hypercube(lo, hi, dim=dim, members=members, seed=args.seed)
    if args.init_constants:
        consts = np.clip(np.log(np.array(CONSTANTS)), lo, hi)[:members]
        init[: len(consts)] = consts[:, None]
    if known is not None:  # its per-DoF geometric mean as a triple pole
        init[-1] = known.reshape(6, 3).mean(-1) if structure == "triple" else known
    return init


def _tuning_stage(args, structure, popsize, maxiter, budget_s, init_best, *, log):
    """One DE stage over the pole time constants; the result and the population's poles."""
    lo, hi = search_bounds(args, structure)
    base = box_base(args)
    terminating = args.objective == "training_return"

    def episode_scores(env, full: np.ndarray):
        action = torch.as_tensor(
            expand(full, structure, base), dtype=torch.float32
        ).repeat_interleave(args.episodes, dim=0)
        out = run_episodes(
            env,
            action,
            terminate_on_success=terminating,
            smoothness_window=args.smooth_window,
        )
        return member_scores(out, args, full.shape[0])

    result, record = tune_stage(
        lambda num_envs: make_uuv_env(
            args.scenario,
            num_envs=num_envs,
            seed=args.seed,
            terminate_on_success=terminating,
        ),
        episode_scores,
        structure=structure,
        bounds=[(lo, hi)] * (6 if structure == "triple" else 18),
        popsize=popsize,
        maxiter=maxiter,
        budget_s=budget_s,
        seed=args.seed,
        episodes=args.episodes,
        init=lambda members: _stage_init(args, structure, members, init_best),
        log=log,
    )
    return result, record, expand(result.population, structure, base)


def tune_stages(args, start: float) -> tuple[list, list[dict], list[dict]]:
    """Stage 1 (a triple pole per DoF) and stage 2 (all 18 poles): the candidates
    ``(energy, poles)`` of both populations, the stages' records and the batch history."""
    log = BatchLog(start=start)
    r1, stage1, pop1 = _tuning_stage(
        args, "triple", args.popsize, args.maxiter, args.time_budget, None, log=log
    )
    stages = [stage1]
    candidates = [(e, p) for e, p in zip(r1.population_energies, pop1, strict=True)]
    if args.refine_maxiter > 0:
        best18 = (
            np.repeat(r1.x, 3)
            if args.box_kappa is not None
            else np.log(expand(r1.x, "triple"))
        )
        r2, stage2, pop2 = _tuning_stage(
            args,
            "full",
            args.refine_popsize,
            args.refine_maxiter,
            args.refine_time_budget,
            best18,
            log=log,
        )
        stages.append(stage2)
        candidates += [
            (e, p) for e, p in zip(r2.population_energies, pop2, strict=True)
        ]
    return candidates, stages, log.records


def choose_and_compare(args, candidates, previous: dict | None) -> dict:
    """The best finalist on fresh episodes, and the check against the constants on them."""
    # re-score the best distinct members on the same fresh episodes (common random numbers)
    chosen = finalists(candidates, args.finalists)
    final_seed = args.seed + 1
    key = _objective_key(args.objective, args.smooth)
    smooth = args if args.smooth else None
    final_rows = score_controllers(
        [torch.as_tensor(f, dtype=torch.float32) for f in chosen],
        episodes=args.final_episodes,
        seed=final_seed,
        scenario=args.scenario,
        smooth=smooth,
    )
    best = int(np.argmax([r[key] for r in final_rows]))
    best_poles = [round(float(x), 6) for x in chosen[best]]

    # the check: the constant-pole controllers on the same episodes
    named = {"tuned": torch.tensor(best_poles)}
    if previous is not None:
        named["previous"] = torch.tensor(previous["poles"])
    if args.init_poles is not None:
        named["init poles"] = torch.tensor(args.init_poles)
    comparison, table = constant_comparison(
        named,
        episodes=args.final_episodes,
        seed=final_seed,
        scenario=args.scenario,
        smooth=smooth,
    )
    consts = [r for r in comparison if r["controller"].startswith("constant")]
    best_const = max(consts, key=lambda r: r[key])
    tuned_row = comparison[0]
    beats = all(tuned_row[key] > r[key] for r in consts)
    print(
        f"\n{args.final_episodes} training episodes (seed {final_seed}), the same for "
        "every controller:"
    )
    print(table)
    print(
        f"\nobjective {args.objective} ({key}): tuned {tuned_row[key]:.4f}, best constant "
        f"({best_const['controller']}) {best_const[key]:.4f}: "
        + (
            "beats every constant"
            if beats
            else "does NOT beat the best constant (try --init-constants)"
        )
    )
    return {
        "poles": best_poles,
        "final_seed": final_seed,
        "key": key,
        "final_rows": final_rows,
        "comparison": comparison,
        "tuned_row": tuned_row,
        "best_const": best_const,
        "beats": beats,
    }


OBJECTIVE_TEXT = {
    "full_horizon": "mean normalised return (mean over 500 steps of exp(-(C2 "
    "e_L2)^2), bonus excluded) over "
    "full-horizon training episodes (success does not end them), common random numbers per "
    "population slot",
    "training_return": "mean undiscounted training return (sum of the rewards, "
    "success bonus 1000 paid instead of "
    "the tracking reward on the success step) over training episodes ending at success, "
    "common random numbers per population slot",
    "smooth": "mean normalised return over full-horizon training episodes minus the "
    "smoothness penalty lambda * sum_d max(0, r_d / b_d - 1) on the candidate's mean "
    "|dW_d| per step over the steady-state window, averaged over its episodes or over its "
    "worst --smooth-worst fraction of them (docs/design-notes.md"
    "#pid-steady-state-chatter), common random numbers per population slot",
}


def _optimiser_text(args) -> str:
    return (
        "scipy.optimize.differential_evolution (vectorized, deferred "
        "updating, latinhypercube init"
        + (
            ", constant-pole controllers in stage 1's initial population"
            if args.init_constants
            else ""
        )
        + (
            ", the --init-poles pole set in both stages' initial populations"
            if args.init_poles
            else ""
        )
        + ")"
    )


def _constraint_record(args, tuned_row: dict) -> dict | None:
    """The ``--smooth`` settings and whether the chosen poles meet the bounds on the
    final episodes."""
    if not args.smooth:
        return None
    bounds = smooth_bounds(args.smooth_bound_force, args.smooth_bound_moment)
    rate = [tuned_row[f"wrench_rate_{d}_worst"] for d in DOF_NAMES]
    return {
        "meets_bound": all(r <= float(b) for r, b in zip(rate, bounds, strict=True)),
        "window_steps": list(args.smooth_window),
        "bound_force_n": args.smooth_bound_force,
        "bound_moment_nm": args.smooth_bound_moment,
        "penalty_lambda": args.smooth_penalty,
        "worst_fraction": args.smooth_worst,
        "penalty": "lambda * sum_d max(0, r_d / b_d - 1), r_d the mean |dW_d| per step "
        "over the worst worst_fraction of the episodes (1: all)",
    }


def tuning_record(args, argv, chosen, stages, history, previous, clock) -> dict:
    """The output JSON: the poles and the run's metadata."""
    start, cpu_start, de_time, de_cpu = clock
    key, tuned_row = chosen["key"], chosen["tuned_row"]
    return {
        "poles": chosen["poles"],
        "layout": "DoF-major: [u, v, w, phi, theta, psi] x 3 pole time constants (s)",
        "objective": "smooth" if args.smooth else args.objective,
        "scenario": args.scenario,
        "objective_description": OBJECTIVE_TEXT[
            "smooth" if args.smooth else args.objective
        ],
        "smoothness_constraint": _constraint_record(args, tuned_row),
        "optimiser": _optimiser_text(args),
        "init_poles": args.init_poles,
        "box": None
        if args.box_kappa is None
        else {
            "kappa": args.box_kappa,
            "base": [round(float(x), 6) for x in box_base(args)],
            "search": "poles = clip(base * exp(r), tau_min, tau_max), |r| <= kappa; "
            "stage 1 one r per DoF, stage 2 all 18",
        },
        "structure": "stage 1: one triple pole per DoF (6 dims); stage 2: all 18 "
        "poles, initialised around stage 1",
        "budget": {
            "episodes_per_candidate": args.episodes,
            "stage_cpu_budget_s": [args.time_budget, args.refine_time_budget],
            "stages": stages,
        },
        "seed": args.seed,
        "score": {
            "final_seed": chosen["final_seed"],
            "final_episodes": args.final_episodes,
            **{k: v for k, v in tuned_row.items() if k != "controller"},
            "finalists_objective": [round(r[key], 5) for r in chosen["final_rows"]],
        },
        "constant_pole_comparison": {
            "episodes": args.final_episodes,
            "seed": chosen["final_seed"],
            "objective_key": key,
            "beats_every_constant": chosen["beats"],
            "best_constant": chosen["best_const"]["controller"],
            "rows": chosen["comparison"],
        },
        "previous": previous,
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(
            timespec="seconds"
        ),
        "command": "OMP_NUM_THREADS=1 nice -n 10 .venv/bin/python -m "
        "experiments.tune_fixed_pid "
        + " ".join(recorded_argv(sys.argv[1:] if argv is None else argv)),
        "wall_time_s": {
            "de": round(de_time, 1),
            "total": round(time.time() - start, 1),
        },
        "cpu_time_s": {
            "de": round(de_cpu, 1),
            "total": round(time.process_time() - cpu_start, 1),
        },
        "torch": torch.__version__,
        "history": history,
    }


def _check_box(parser, args) -> None:
    """The box search's arguments, before any tuning."""
    if args.box_base is not None and args.box_kappa is None:
        parser.error("--box-base needs --box-kappa")
    if args.box_kappa is None:
        return
    if not (math.isfinite(args.box_kappa) and args.box_kappa > 0):
        parser.error(f"--box-kappa must be a finite number > 0, got {args.box_kappa}")
    if args.init_poles is not None or args.init_constants:
        parser.error(
            "--box-kappa searches around --box-base; --init-poles and "
            "--init-constants are not used"
        )
    if args.out is None:
        parser.error(
            "--box-kappa needs --out (the shipped JSON is the unboxed tuning's)"
        )
    base = args.box_base
    if base is not None and (
        len(base) != 18
        or not all(PIDConfig.tau_min <= x <= PIDConfig.tau_max for x in base)
    ):
        parser.error(
            f"--box-base must be 18 poles in [{PIDConfig.tau_min}, {PIDConfig.tau_max}]"
        )


def recorded_argv(argv) -> list[str]:
    """``argv`` as the record keeps it, free of this machine's paths: an absolute path
    (``--out``) inside the repository relative to it, one outside by its file name.

    Examples:
        >>> recorded_argv(["--out", str(REPO / "docs" / "x.json"), "--seed=1"])
        ['--out', 'docs/x.json', '--seed=1']
        >>> recorded_argv(["--out=/elsewhere/final.json"])
        ['--out=final.json']
    """

    def portable(value: str) -> str:
        if not value.startswith("/"):
            return value
        path = Path(value)
        return str(path.relative_to(REPO)) if path.is_relative_to(REPO) else path.name

    out = []
    for arg in argv:
        option, eq, value = arg.partition("=")
        out.append(option + eq + portable(value) if eq else portable(arg))
    return out


def main(argv=None) -> dict | None:
    parser = build_parser()
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    if args.init_poles is not None and (
        len(args.init_poles) != 18
        or not all(PIDConfig.tau_min <= x <= PIDConfig.tau_max for x in args.init_poles)
    ):
        parser.error(
            f"--init-poles must be 18 poles in [{PIDConfig.tau_min}, {PIDConfig.tau_max}]"
        )
    if args.compare_only:
        compare_only(args)
        return None
    _check_box(parser, args)
    if args.smooth and args.objective != "full_horizon":
        parser.error("--smooth tunes on the full-horizon return: drop --objective")
    if (
        args.smooth_penalty < 0
        or min(args.smooth_bound_force, args.smooth_bound_moment) <= 0
    ):
        parser.error("--smooth-penalty must be >= 0 and the --smooth-bound-* > 0")
    if not 0.0 < args.smooth_worst <= 1.0:
        parser.error(f"--smooth-worst must be in (0, 1], got {args.smooth_worst}")
    if args.scenario != "train" and args.out is None:
        parser.error(
            "--scenario other than 'train' needs --out (the shipped JSON is train's)"
        )
    default_out = SMOOTH_OUT if args.smooth else DEFAULT_OUT[args.objective]
    out_path = args.out if args.out is not None else default_out
    previous = _previous_record(out_path)
    start = time.time()
    cpu_start = time.process_time()
    candidates, stages, history = tune_stages(args, start)
    clock = (start, cpu_start, time.time() - start, time.process_time() - cpu_start)
    chosen = choose_and_compare(args, candidates, previous)
    record = tuning_record(args, argv, chosen, stages, history, previous, clock)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    out_path.write_text(json.dumps(record, indent=1) + "\n")
    print(
        json.dumps(
            {k: record[k] for k in ("poles", "score", "wall_time_s", "cpu_time_s")},
            indent=1,
        )
    )
    return record


if __name__ == "__main__":
    main()
