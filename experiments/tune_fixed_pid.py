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
from torchrl_bier.envs import PIDConfig, make_uuv_env, run_episodes
from torchrl_bier.envs.scenarios import SCENARIOS

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "torchrl_bier" / "data"
DEFAULT_OUT = {
    "full_horizon": DATA / "fixed_pid_poles.json",
    "training_return": DATA / "fixed_pid_poles_training_return.json",
}
OBJECTIVES = tuple(DEFAULT_OUT)
#: Constant-pole controllers the tuned PID must beat (all 18 poles = c, seconds).
CONSTANTS = (0.025, 0.05, 0.1, 0.2, 0.3, 0.5, 1.0, 2.0, 3.338)


def expand(x: np.ndarray, structure: str) -> np.ndarray:
    """Search vector(s) of log time constants ``[..., d]`` -> poles ``[..., 18]`` (DoF-major)."""
    tau = np.exp(x)
    if structure == "triple":
        return np.repeat(tau, 3, axis=-1)
    return tau


def objective_value(out: dict, objective: str) -> torch.Tensor:
    """Per-episode objective of :func:`run_episodes`' output."""
    return out["norm_return"] if objective == "full_horizon" else out["return"]


def score_controllers(
    poles: list[torch.Tensor], *, episodes: int, seed: int, scenario: str = "train"
) -> list[dict]:
    """Every controller on the same ``episodes`` training episodes (re-seeded: common
    random numbers).

    Each is run twice: over the full horizon (the Table-1 metrics) and with episodes ending at
    success (the training return, and the normalised return of that reading).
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
            }
        )
    return rows


def comparison_markdown(names: list[str], rows: list[dict]) -> str:
    """The constant-pole comparison as a markdown table."""
    lines = [
        "| controller | norm. return (full 500 steps) | RMSE (a) | RMSE (b) | success "
        "| time to success "
        "(steps) | training return (ends at success) | norm. return (ends at success) |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for name, r in zip(names, rows, strict=True):
        tts = r["time_to_success_mean"]
        lines.append(
            f"| {name} | {r['norm_return_mean']:.4f} +- {r['norm_return_std']:.4f} | "
            f"{r['rmse_mean']:.3f} | "
            f"{r['rmse_step_mean']:.4f} | {r['success_rate']:.3f} | "
            f"{'-' if tts != tts else f'{tts:.0f}'} | "
            f"{r['training_return_mean']:.0f} +- {r['training_return_std']:.0f} | "
            f"{r['terminating_norm_return_mean']:.4f} |"
        )
    return "\n".join(lines)


def constant_comparison(
    poles: dict[str, torch.Tensor], *, episodes: int, seed: int, scenario: str = "train"
) -> tuple[list[dict], str]:
    """``poles`` (named) and the constants on the same episodes; the rows (named) and
    the markdown."""
    names = list(poles) + [f"constant {c:g}" for c in CONSTANTS]
    candidates = list(poles.values()) + [torch.full((18,), c) for c in CONSTANTS]
    rows = score_controllers(
        candidates, episodes=episodes, seed=seed, scenario=scenario
    )
    table = comparison_markdown(names, rows)
    return [{"controller": n, **r} for n, r in zip(names, rows, strict=True)], table


def _objective_key(objective: str) -> str:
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
    lo, hi = math.log(PIDConfig.tau_min), math.log(PIDConfig.tau_max)
    dim = 6 if structure == "triple" else 18
    known = None if args.init_poles is None else np.log(np.array(args.init_poles))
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
    lo, hi = math.log(PIDConfig.tau_min), math.log(PIDConfig.tau_max)
    terminating = args.objective == "training_return"

    def episode_scores(env, full: np.ndarray):
        action = torch.as_tensor(
            expand(full, structure), dtype=torch.float32
        ).repeat_interleave(args.episodes, dim=0)
        out = run_episodes(env, action, terminate_on_success=terminating)
        return objective_value(out, args.objective)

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
    return result, record, expand(result.population, structure)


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
        best18 = np.log(expand(r1.x, "triple"))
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
    key = _objective_key(args.objective)
    final_rows = score_controllers(
        [torch.as_tensor(f, dtype=torch.float32) for f in chosen],
        episodes=args.final_episodes,
        seed=final_seed,
        scenario=args.scenario,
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
        named, episodes=args.final_episodes, seed=final_seed, scenario=args.scenario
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


def tuning_record(args, argv, chosen, stages, history, previous, clock) -> dict:
    """The output JSON: the poles and the run's metadata."""
    start, cpu_start, de_time, de_cpu = clock
    key, tuned_row = chosen["key"], chosen["tuned_row"]
    return {
        "poles": chosen["poles"],
        "layout": "DoF-major: [u, v, w, phi, theta, psi] x 3 pole time constants (s)",
        "objective": args.objective,
        "scenario": args.scenario,
        "objective_description": OBJECTIVE_TEXT[args.objective],
        "optimiser": _optimiser_text(args),
        "init_poles": args.init_poles,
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
    if args.scenario != "train" and args.out is None:
        parser.error(
            "--scenario other than 'train' needs --out (the shipped JSON is train's)"
        )
    out_path = args.out if args.out is not None else DEFAULT_OUT[args.objective]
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
