"""Headroom: how much better than the tuned fixed PID can a simple adaptive pole schedule be?

Each schedule holds two pole sets, ``A`` (the transient) and ``B`` (the settled phase), and a
switch parameter; it is a batched callable controller (``td -> td`` writing ``"action"``) for
:func:`~torchrl_bier.envs.run_episodes`:

- ``time_switched``: ``A`` while ``step_count < T``, ``B`` from step ``T`` on (``T`` an integer in
  [1, 300] steps, searched linearly);
- ``error_switched``: ``A`` while ``e_L2 > threshold``, ``B`` when ``e_L2 <= threshold``
  (threshold searched in log space in [0.01, 1]);
- ``smooth``: ``log tau = log tau_B + (log tau_A - log tau_B) s(e_L2)``, ``s = e / (e + e0)``
  (``e0`` searched in log space in [0.01, 1]); computed as ``tau_B (tau_A / tau_B)^s`` so that
  ``A == B`` gives ``B`` exactly.

Each is tuned with the scheme and budget of ``experiments/tune_fixed_pid.py`` (whose ``expand``
it imports): scipy's differential evolution (vectorized, deferred updating, no polish, same
popsize multipliers, generations and CPU-second budgets per stage), the objective the mean
normalised return over full-horizon (500-step) ``train`` episodes, ``--episodes`` per candidate,
the whole population in ONE batched env (population member i always in the same slot), common
random numbers (every generation re-seeded with ``--seed``). Stage 1: one triple pole per DoF and
per set (6 + 6 log time constants + the switch parameter = 13 dims), latin hypercube with the
fixed PID (its per-DoF geometric mean as a triple pole) for both sets as one member. Stage 2: all
18 + 18 poles + the switch (37 dims), drawn around the stage-1 optimum (log-normal spread
``--init-spread``; the switch parameter with the same spread relative to its range), the optimum
itself as one member and the fixed PID's exact poles for both sets as another (so stage 2 cannot
end below the PID on its slot's tuning episodes: DE's selection is elitist per slot).

Final choice and scoring: the best ``--finalists`` distinct members of both stages are re-scored
on ``--final-episodes`` fresh ``train`` episodes (seed ``--seed + 1``, the env re-seeded before
each controller: common random numbers), the best is kept; it and the fixed PID
(:func:`~torchrl_bier.envs.fixed_pid_poles`) are scored on those same episodes: mean normalised
return with a 95% BCa bootstrap CI over episodes (``scipy.stats.bootstrap``), the paired
difference to the PID (per-episode differences, same CI), success rate, both RMSE readings. Then
every controller on the scenarios s1..s6 (``evaluate_controller(..., num_episodes=500,
seed=2023)``, the same episodes for every controller), also paired against the PID.

Run (one core, low priority; about 8 CPU-minutes per schedule plus ~1 min of evaluation)::

    OMP_NUM_THREADS=1 nice -n 10 .venv/bin/python -m experiments.headroom
    OMP_NUM_THREADS=1 nice -n 10 .venv/bin/python -m experiments.headroom \\
        --schedules time_switched,smooth
    OMP_NUM_THREADS=1 .venv/bin/python -m experiments.headroom --quick   # smoke test, seconds

Writes ``<out-dir>/headroom.json`` (every number, the poles found, budget, CPU time, date,
command, machine) and ``<out-dir>/headroom.md`` (the table), atomically.
"""

from __future__ import annotations

import sys

if not __package__:  # run as a file: the imports below need the package
    sys.exit(
        "run it as a module, from the repository root: python -m experiments.headroom"
    )

import argparse
import datetime
import json
import math
import os
import platform
import subprocess
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDictBase

from experiments.tune_fixed_pid import expand
from experiments.tuning import (
    BatchLog,
    around,
    bootstrap_ci,
    finalists,
    latin_hypercube,
    tune_stage,
)
from torchrl_bier.envs import (
    PIDConfig,
    fixed_pid_poles,
    make_uuv_env,
    run_episodes,
)
from torchrl_bier.envs.metrics import evaluate_controller

REPO = Path(__file__).resolve().parents[1]
DEFAULT_OUT_DIR = REPO / "docs" / "results" / "headroom"
SCHEDULES = ("time_switched", "error_switched", "smooth")
SCENARIOS = ("s1", "s2", "s3", "s4", "s5", "s6")
DOFS = ("u", "v", "w", "phi", "theta", "psi")
#: Range of the time switch T (steps) and of the e_L2 threshold / e0 (searched in log space).
T_RANGE = (1.0, 300.0)
E_RANGE = (0.01, 1.0)
LOG_TAU = (math.log(PIDConfig.tau_min), math.log(PIDConfig.tau_max))
#: The settings --quick changes (tiny budgets for a smoke test), and their full values.
FULL = {
    "episodes": 64,
    "popsize": 5,
    "maxiter": 40,
    "time_budget": 300.0,
    "refine_popsize": 2,
    "refine_maxiter": 30,
    "refine_time_budget": 240.0,
    "final_episodes": 500,
    "finalists": 5,
    "scenario_episodes": 500,
    "max_steps": None,
    "out_dir": DEFAULT_OUT_DIR,
}
QUICK = {
    "episodes": 4,
    "popsize": 1,
    "maxiter": 2,
    "time_budget": 30.0,
    "refine_popsize": 1,
    "refine_maxiter": 1,
    "refine_time_budget": 30.0,
    "final_episodes": 8,
    "finalists": 2,
    "scenario_episodes": 8,
    "max_steps": 20,
    "out_dir": Path(tempfile.gettempdir()) / "headroom-quick",
}


# -----------------------------------------------------------------------------------
# the controllers
class ScheduleController:
    """A batched adaptive pole schedule: ``td -> td`` writing ``"action"`` ``[N, 18]`` (poles, s).

    Args:
        schedule: one of :data:`SCHEDULES`.
        poles_a, poles_b: the two pole sets, ``[18]`` (the same for every env) or ``[M, 18]``.
        param: the switch parameter, a number or ``[M]``: ``T`` (steps, ``time_switched``), the
            threshold (``error_switched``) or ``e0`` (``smooth``).
        repeat: each of the M rows serves ``repeat`` consecutive envs (``N = M * repeat``).

    ``weight_a`` accumulates, per call, the mean over envs of the weight of set A (1: A, 0: B; in
    between for ``smooth``); ``mean_weight_a()`` is its mean over the calls so far.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> a, b = torch.full((18,), 0.1), torch.full((18,), 1.0)
        >>> c = ScheduleController("time_switched", a, b, 3)
        >>> td = TensorDict({"step_count": torch.tensor([[2], [3]]), "e_l2": torch.ones(2, 1)}, [2])
        >>> c(td)["action"][:, 0].tolist()
        [0.10000000149011612, 1.0]
    """

    def __init__(
        self,
        schedule: str,
        poles_a,
        poles_b,
        param,
        *,
        repeat: int = 1,
        dtype: torch.dtype = torch.float32,
    ) -> None:
        if schedule not in SCHEDULES:
            raise ValueError(f"schedule must be one of {SCHEDULES}, got {schedule!r}")
        a = torch.as_tensor(poles_a, dtype=dtype)
        b = torch.as_tensor(poles_b, dtype=dtype)
        p = torch.as_tensor(param, dtype=torch.float64)
        for name, x in (("poles_a", a), ("poles_b", b)):
            if x.shape[-1] != 18 or x.ndim > 2:
                raise ValueError(
                    f"{name} must have shape [18] or [M, 18], got {tuple(x.shape)}"
                )
            if not bool(((x >= PIDConfig.tau_min) & (x <= PIDConfig.tau_max)).all()):
                raise ValueError(
                    f"{name} must lie in [{PIDConfig.tau_min}, {PIDConfig.tau_max}]"
                )
        if not bool((p > 0).all()):
            raise ValueError(f"param must be > 0, got {p.tolist()}")
        # [M, 1] or [1]: broadcasts against [N, 1]
        p = p.reshape(-1, 1) if p.ndim == 1 else p.reshape(1)
        if repeat > 1:
            a = a.repeat_interleave(repeat, 0) if a.ndim == 2 else a
            b = b.repeat_interleave(repeat, 0) if b.ndim == 2 else b
            p = p.repeat_interleave(repeat, 0) if p.ndim == 2 else p
        self.schedule = schedule
        self.a, self.b = a, b
        # T as an integer step count; threshold / e0 in the poles' dtype ([M*repeat, 1] or [1])
        self.param = p.round().long() if schedule == "time_switched" else p.to(dtype)
        self.log_ratio = (
            a / b
        ).log()  # 0 where A == B: tau_B * exp(0) == tau_B exactly
        self.weight_a: list[float] = []

    def __call__(self, td: TensorDictBase) -> TensorDictBase:
        if self.schedule == "time_switched":
            use_a = td.get("step_count") < self.param  # [N, 1]
            action, weight = torch.where(use_a, self.a, self.b), use_a
        elif self.schedule == "error_switched":
            use_a = td.get("e_l2").to(self.a.dtype) > self.param
            action, weight = torch.where(use_a, self.a, self.b), use_a
        else:
            e = td.get("e_l2").to(self.a.dtype)
            s = e / (e + self.param)
            action = (self.b * torch.exp(s * self.log_ratio)).clamp(
                PIDConfig.tau_min, PIDConfig.tau_max
            )
            weight = s
        self.weight_a.append(float(weight.double().mean()))
        td.set("action", action.expand(td.batch_size + (18,)).contiguous())
        return td

    def mean_weight_a(self) -> float:
        return float(np.mean(self.weight_a)) if self.weight_a else math.nan


# ------------------------------------------------------------------------------------
# the search space
def param_bounds(schedule: str) -> tuple[float, float]:
    """Bounds of the switch dimension of the search vector (T linear; threshold / e0 as logs)."""
    return (
        T_RANGE
        if schedule == "time_switched"
        else (math.log(E_RANGE[0]), math.log(E_RANGE[1]))
    )


def decode_param(schedule: str, x):
    """Switch dimension(s) of the search vector -> the controller's parameter (T: int steps)."""
    x = np.asarray(x, dtype=float)
    if schedule == "time_switched":
        return np.clip(np.round(x), *T_RANGE)
    return np.clip(np.exp(x), *E_RANGE)


def decode(
    schedule: str, x: np.ndarray, structure: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Search vector(s) ``[..., 2k + 1]`` (k = 6 triple, 18 full) -> (poles A, poles B
    ``[..., 18]``, param)."""
    k = 6 if structure == "triple" else 18
    a, b = (
        np.clip(
            expand(x[..., i * k : (i + 1) * k], structure),
            PIDConfig.tau_min,
            PIDConfig.tau_max,
        )
        for i in (0, 1)
    )
    return a, b, decode_param(schedule, x[..., 2 * k])


def to_full(schedule: str, x: np.ndarray, structure: str) -> np.ndarray:
    """A search vector of either stage as a full one (log poles A 18, log poles B 18,
    switch) ``[..., 37]``."""
    if structure == "full":
        return np.asarray(x, dtype=float)
    a, b, _ = decode(schedule, x, structure)
    return np.concatenate([np.log(a), np.log(b), x[..., -1:]], axis=-1)


def controller_from(schedule: str, x_full: np.ndarray) -> ScheduleController:
    """The controller of one full search vector."""
    a, b, p = decode(schedule, np.asarray(x_full, dtype=float), "full")
    return ScheduleController(schedule, a, b, float(p))


def parameters_record(schedule: str, x_full: np.ndarray) -> dict:
    a, b, p = decode(schedule, np.asarray(x_full, dtype=float), "full")
    name = {
        "time_switched": "switch_step_T",
        "error_switched": "threshold_e_l2",
        "smooth": "e0",
    }[schedule]
    return {
        "poles_a": [round(float(v), 6) for v in a],
        "poles_b": [round(float(v), 6) for v in b],
        name: int(p) if schedule == "time_switched" else round(float(p), 6),
    }


# ---------------------------------------------------------------------------------------
# the scoring
def mean_ci(x: np.ndarray, *, seed: int = 0) -> dict:
    """Mean of ``x`` with a 95% BCa bootstrap CI (scipy.stats.bootstrap; degenerate
    data: the mean)."""
    x = np.asarray(x, dtype=float)
    m = float(x.mean())
    if len(x) < 2 or np.ptp(x) == 0:
        return {"mean": m, "ci95": [m, m]}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        lo, hi = bootstrap_ci(x, n_resamples=9999, seed=seed)
    # BCa can fail on nearly degenerate data
    if not (math.isfinite(lo) and math.isfinite(hi)):
        lo, hi = bootstrap_ci(x, n_resamples=9999, seed=seed, method="percentile")
    return {"mean": m, "ci95": [lo, hi]}


def summarise(out: dict, pid_out: dict | None) -> dict:
    """The metrics of one controller's per-episode outputs (and the paired difference to
    the PID)."""
    nr = out["norm_return"].double().numpy()
    tts = out["time_to_success"][out["success"]].double()
    row = {
        "norm_return": mean_ci(nr),
        "norm_return_std": float(nr.std()),
        "success_rate": float(out["success"].double().mean()),
        "rmse_mean": float(out["rmse"].double().mean()),
        "rmse_step_mean": float(out["rmse_step"].double().mean()),
        "time_to_success_mean": float(tts.mean()) if len(tts) else math.nan,
        "episodes": len(nr),
    }
    if pid_out is not None:
        diff = nr - pid_out["norm_return"].double().numpy()
        row["minus_pid"] = {
            **mean_ci(diff),
            "fraction_of_episodes_better": float((diff > 0).mean()),
        }
    return row


def run_on_train(
    controllers: list, *, episodes: int, seed: int, max_steps: int | None
) -> list[dict]:
    """Per-episode outputs of every controller on the same ``episodes`` train episodes
    (re-seeded)."""
    env = make_uuv_env(
        "train",
        num_envs=episodes,
        seed=seed,
        terminate_on_success=False,
        **_horizon(max_steps),
    )
    outs = []
    for c in controllers:
        env.set_seed(seed)
        outs.append(run_episodes(env, c))
    env.close()
    return outs


def _horizon(max_steps: int | None) -> dict:
    return {} if max_steps is None else {"max_episode_steps": max_steps}


# -------------------------------------------------------------------------------------- the tuning
def _stage_init(schedule, structure, args, log_pid, init_best, *, bounds, members):
    """Stage 1: latin hypercube, the PID (per-DoF geometric mean, triple) for both sets as
    the last member; stage 2: around stage 1's best (first member exactly it), the exact PID
    for both sets second."""
    p_lo, p_hi = param_bounds(schedule)
    k = 6 if structure == "triple" else 18
    dim = 2 * k + 1
    lo = np.array([b[0] for b in bounds])
    hi = np.array([b[1] for b in bounds])
    if init_best is None:
        init = latin_hypercube(lo, hi, dim=dim, members=members, seed=args.seed)
        known = log_pid.reshape(6, 3).mean(-1) if structure == "triple" else log_pid
        init[-1] = np.concatenate([known, known, [0.5 * (p_lo + p_hi)]])
        return init
    spread = args.init_spread * np.concatenate(
        [np.ones(2 * k), [(p_hi - p_lo) / (LOG_TAU[1] - LOG_TAU[0])]]
    )
    init = around(init_best, spread, lo, hi, members=members, seed=args.seed)
    init[1] = np.concatenate([log_pid, log_pid, init_best[-1:]])
    return init


def _tuning_stage(
    schedule, args, log_pid, structure, popsize, maxiter, budget_s, init_best, *, log
):
    """One DE stage of ``schedule``'s two pole sets and switch; scipy's result and the
    stage's record."""
    k = 6 if structure == "triple" else 18
    bounds = [LOG_TAU] * (2 * k) + [param_bounds(schedule)]

    def episode_scores(env, full: np.ndarray):
        a, b, p = decode(schedule, full, structure)
        controller = ScheduleController(schedule, a, b, p, repeat=args.episodes)
        return run_episodes(env, controller)["norm_return"]

    return tune_stage(
        lambda num_envs: make_uuv_env(
            "train",
            num_envs=num_envs,
            seed=args.seed,
            terminate_on_success=False,
            **_horizon(args.max_steps),
        ),
        episode_scores,
        structure=structure,
        bounds=bounds,
        popsize=popsize,
        maxiter=maxiter,
        budget_s=budget_s,
        seed=args.seed,
        episodes=args.episodes,
        init=lambda members: _stage_init(
            schedule,
            structure,
            args,
            log_pid,
            init_best,
            bounds=bounds,
            members=members,
        ),
        log=log,
    )


def _distinct_key(schedule: str):
    """Two members are the same controller when their poles and decoded switch agree."""
    return lambda x: np.concatenate([x[:-1], decode_param(schedule, x[-1:])])


def tune(schedule: str, args, pid: np.ndarray) -> dict:
    """DE over the schedule's two stages; the finalists re-scored; the record of the best."""
    t_start, cpu_start = time.time(), time.process_time()
    log = BatchLog(schedule, start=t_start)
    log_pid = np.log(pid)

    r1, stage1 = _tuning_stage(
        schedule,
        args,
        log_pid,
        "triple",
        args.popsize,
        args.maxiter,
        args.time_budget,
        None,
        log=log,
    )
    stages = [stage1]
    candidates = [
        (e, to_full(schedule, x, "triple"))
        for e, x in zip(r1.population_energies, r1.population, strict=True)
    ]
    if args.refine_maxiter > 0:
        r2, stage2 = _tuning_stage(
            schedule,
            args,
            log_pid,
            "full",
            args.refine_popsize,
            args.refine_maxiter,
            args.refine_time_budget,
            to_full(schedule, r1.x, "triple"),
            log=log,
        )
        stages.append(stage2)
        candidates += [
            (e, x) for e, x in zip(r2.population_energies, r2.population, strict=True)
        ]
    de_cpu = time.process_time() - cpu_start
    de_wall = time.time() - t_start

    # the best distinct members, re-scored on the fresh final episodes (common random numbers)
    chosen = finalists(candidates, args.finalists, key=_distinct_key(schedule))
    outs = run_on_train(
        [controller_from(schedule, f) for f in chosen],
        episodes=args.final_episodes,
        seed=args.seed + 1,
        max_steps=args.max_steps,
    )
    final_scores = [float(o["norm_return"].double().mean()) for o in outs]
    best = int(np.argmax(final_scores))
    return {
        "x": chosen[best],
        "tuning": {
            "stages": stages,
            "finalists_norm_return": [round(s, 5) for s in final_scores],
            "chosen_finalist": best,
            "de_cpu_time_s": round(de_cpu, 1),
            "de_wall_time_s": round(de_wall, 1),
            "cpu_time_s": round(time.process_time() - cpu_start, 1),
            "history": log.records,
        },
    }


# ------------------------------------------------------------------------------------------- output
def _fmt_ci(d: dict, digits: int = 4, signed: bool = False) -> str:
    f = f"{{:{'+' if signed else ''}.{digits}f}}"
    return f"{f.format(d['mean'])} [{f.format(d['ci95'][0])}, {f.format(d['ci95'][1])}]"


def _geo(poles) -> str:
    p = np.asarray(poles, dtype=float).reshape(6, 3)
    return " ".join(f"{v:.2f}" for v in np.exp(np.log(p).mean(-1)))


def parameters_text(name: str, params: dict) -> str:
    if name == "fixed_pid":
        return f"poles (per-DoF geo. mean, s): {_geo(params['poles'])}"
    switch = {
        "switch_step_T": "T = {} steps",
        "threshold_e_l2": "threshold = {:.3g}",
        "e0": "e0 = {:.3g}",
    }
    ((key, val),) = [(k, v) for k, v in params.items() if k in switch]
    return f"{switch[key].format(val)}; A: {_geo(params['poles_a'])}; B: {_geo(params['poles_b'])}"


def markdown(record: dict) -> str:
    ctrls = record["controllers"]
    scen = record["settings"]["scenarios"]
    head = (
        "| controller | parameters | train norm. return [95% CI] | minus PID [95% CI] | success | "
        "RMSE (a) | RMSE (b) |" + "".join(f" {s} |" for s in scen)
    )
    lines = [
        "# Headroom of adaptive pole schedules over the tuned fixed PID",
        "",
        f"Train: {record['settings']['final_episodes']} fresh `train` episodes (seed "
        f"{record['settings']['final_seed']}, full horizon, the same for every "
        "controller). Scenarios: "
        f"`evaluate_controller(..., num_episodes={record['settings']['scenario_episodes']}, "
        f"seed={record['settings']['scenario_seed']})`, the same for every controller. "
        "CIs: 95% BCa "
        "bootstrap over episodes (scipy.stats.bootstrap); minus PID: paired "
        "per-episode differences. "
        "Parameters: per-DoF geometric means [u v w phi theta psi] of each pole set "
        "(s); all 18 poles "
        "per set in `headroom.json`.",
        "",
        head,
        "|---|---|---:|---:|---:|---:|---:|" + "---:|" * len(scen),
    ]
    for name, c in ctrls.items():
        tr = c["train"]
        diff = _fmt_ci(tr["minus_pid"], signed=True) if "minus_pid" in tr else "-"
        cells = "".join(
            f" {c['scenarios'][s]['norm_return']['mean']:.4f} |" for s in scen
        )
        lines.append(
            f"| {name} | {parameters_text(name, c['parameters'])} | {_fmt_ci(tr['norm_return'])} | "
            f"{diff} | {tr['success_rate']:.3f} | {tr['rmse_mean']:.4f} | "
            f"{tr['rmse_step_mean']:.4f} |" + cells
        )
    if scen and len(ctrls) > 1:
        lines += [
            "",
            "Per scenario, minus PID (paired, 95% CI):",
            "",
            "| controller |" + "".join(f" {s} |" for s in scen),
            "|---|" + "---:|" * len(scen),
        ]
        for name, c in ctrls.items():
            if name == "fixed_pid":
                continue
            lines.append(
                f"| {name} |"
                + "".join(
                    f" {_fmt_ci(c['scenarios'][s]['minus_pid'], signed=True)} |"
                    for s in scen
                )
            )
    tuning = []
    for n, c in ctrls.items():
        if "tuning" in c:
            st = c["tuning"]["stages"]
            gens = " + ".join(
                f"{s['generations_run']} gen x {s['population']} ({s['cpu_time_s']} cpu-s)"
                for s in st
            )
            tuning.append(
                f"{n}: {gens}, best on the tuning episodes "
                f"{max(s['best_objective'] for s in st):.4f}"
            )
    lines += [
        "",
        "Tuning (DE generations x population, stage 1 + stage 2): " + "; ".join(tuning),
        "",
        f"Command: `{record['command']}`; {record['date']}; {record['machine']}; "
        f"total {record['cpu_time_s']} cpu-s, {record['wall_time_s']} s wall.",
        "",
    ]
    return "\n".join(lines)


def write_atomic(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def machine() -> str:
    try:
        out = subprocess.run(
            ["lscpu"], capture_output=True, text=True, timeout=10
        ).stdout
        for line in out.splitlines():
            if line.startswith("Model name:"):
                return line.split(":", 1)[1].strip()
    except (OSError, subprocess.SubprocessError):
        pass
    return platform.processor() or platform.machine()


def _schedules(text: str) -> list[str]:
    names = [s.strip() for s in text.split(",") if s.strip()]
    bad = [s for s in names if s not in SCHEDULES]
    if bad or not names:
        raise argparse.ArgumentTypeError(
            f"schedules must be a comma-separated subset of {SCHEDULES}, got {text!r}"
        )
    return list(dict.fromkeys(names))


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``python -m experiments.headroom``."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--schedules",
        type=_schedules,
        default=list(SCHEDULES),
        help=f"comma-separated subset of {','.join(SCHEDULES)}",
    )
    parser.add_argument(
        "--episodes",
        type=int,
        default=None,
        help="training episodes per candidate (64)",
    )
    parser.add_argument(
        "--popsize", type=int, default=None, help="stage 1 scipy popsize multiplier (5)"
    )
    parser.add_argument(
        "--maxiter", type=int, default=None, help="stage 1 generations (40)"
    )
    parser.add_argument(
        "--time-budget", type=float, default=None, help="CPU seconds for stage 1 (300)"
    )
    parser.add_argument(
        "--refine-popsize",
        type=int,
        default=None,
        help="stage 2 popsize multiplier (2)",
    )
    parser.add_argument(
        "--refine-maxiter",
        type=int,
        default=None,
        help="stage 2 generations (30; 0: none)",
    )
    parser.add_argument(
        "--refine-time-budget",
        type=float,
        default=None,
        help="CPU seconds for stage 2 (240)",
    )
    parser.add_argument(
        "--init-spread",
        type=float,
        default=0.3,
        help="stage 2 initial spread (log tau)",
    )
    parser.add_argument(
        "--seed", type=int, default=0, help="optimiser seed and episode seed"
    )
    parser.add_argument(
        "--final-episodes", type=int, default=None, help="fresh train episodes (500)"
    )
    parser.add_argument(
        "--finalists", type=int, default=None, help="members re-scored (5)"
    )
    parser.add_argument(
        "--scenario-episodes",
        type=int,
        default=None,
        help="episodes per scenario (500)",
    )
    parser.add_argument("--scenario-seed", type=int, default=2023)
    parser.add_argument(
        "--no-scenarios", action="store_true", help="skip the s1..s6 evaluation"
    )
    parser.add_argument(
        "--max-steps",
        type=int,
        default=None,
        help="episode horizon (testing only; 500)",
    )
    parser.add_argument(
        "--out-dir", type=Path, default=None, help=f"output folder ({DEFAULT_OUT_DIR})"
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help="tiny budgets, 20-step episodes: a smoke test",
    )
    return parser


def final_scoring(args, results: dict, pid_t: torch.Tensor, pid: np.ndarray):
    """The PID and every chosen schedule on the same fresh train episodes: the names and
    each controller's record (parameters, train metrics, tuning)."""
    # final scoring: the PID and every chosen schedule on the same fresh train episodes
    print("=== final scoring", flush=True)
    final_seed = args.seed + 1
    names = ["fixed_pid"] + list(results)
    ctrls = [pid_t] + [controller_from(s, results[s]["x"]) for s in results]
    outs = run_on_train(
        ctrls, episodes=args.final_episodes, seed=final_seed, max_steps=args.max_steps
    )
    controllers: dict[str, dict] = {}
    for name, c, out in zip(names, ctrls, outs, strict=True):
        rec = {
            "parameters": (
                {"poles": [round(float(v), 6) for v in pid]}
                if name == "fixed_pid"
                else parameters_record(name, results[name]["x"])
            ),
            "train": summarise(out, None if name == "fixed_pid" else outs[0]),
        }
        if name != "fixed_pid":
            # over steps and episodes
            rec["train"]["mean_weight_of_set_a"] = c.mean_weight_a()
            rec["tuning"] = results[name]["tuning"]
        controllers[name] = rec
    return names, controllers


def scenario_scoring(args, scenarios, names, results, pid_t, controllers) -> dict:
    """Every controller on s1..s6, the same episodes for every one (into ``controllers``);
    the CPU seconds per scenario."""
    # the scenarios, the same episodes for every controller
    scen_cpu = {}
    for s in scenarios:
        t0 = time.process_time()
        evals = [
            evaluate_controller(
                controller_from(n, results[n]["x"]) if n != "fixed_pid" else pid_t,
                scenario=s,
                num_episodes=args.scenario_episodes,
                seed=args.scenario_seed,
                **_horizon(args.max_steps),
            )
            for n in names
        ]
        for name, ev in zip(names, evals, strict=True):
            controllers[name].setdefault("scenarios", {})[s] = summarise(
                ev, None if name == "fixed_pid" else evals[0]
            )
        scen_cpu[s] = round(time.process_time() - t0, 1)
        print(
            f"scenario {s}: "
            + ", ".join(
                f"{n} {ev['norm_return_mean']:.4f}"
                for n, ev in zip(names, evals, strict=True)
            )
            + f" ({scen_cpu[s]} cpu-s)",
            flush=True,
        )
    for rec in controllers.values():
        rec.setdefault("scenarios", {})

    return scen_cpu


def headroom_record(args, argv, *, scenarios, controllers, scen_cpu, start, cpu_start):
    """``headroom.json``: every number, the budget, CPU time, date, command, machine."""
    final_seed = args.seed + 1
    return {
        "description": "headroom of adaptive pole schedules (two pole sets + a "
        "switch) over the tuned fixed PID "
        "on the training distribution; each tuned with tune_fixed_pid.py's DE scheme and budget",
        "schedules": {
            "time_switched": "set A while step_count < T, set B from step T on; T "
            "integer in [1, 300], searched linearly",
            "error_switched": "set A while e_L2 > threshold, set B when e_L2 <= "
            "threshold; threshold in [0.01, 1], "
            "searched in log space",
            "smooth": "log tau = log tau_B + (log tau_A - log tau_B) * e/(e + e0), e "
            "= e_L2; e0 in [0.01, 1], "
            "searched in log space",
        },
        "layout": "poles DoF-major: [u, v, w, phi, theta, psi] x 3 pole time constants (s)",
        "objective": "mean normalised return (mean over the steps of exp(-(C2 "
        "e_L2)^2), bonus excluded) over "
        "full-horizon train episodes (success does not end them)",
        "optimiser": "scipy.optimize.differential_evolution (vectorized, deferred "
        "updating, no polish, tol 1e-4); "
        "stage 1: triple pole per DoF per set + switch (13 dims), latin hypercube "
        "with the fixed PID "
        "(per-DoF geometric mean) for both sets as one member; stage 2: 18 + 18 poles + switch (37 "
        "dims) around stage 1's best (log-normal spread), stage 1's best and the "
        "exact fixed PID for "
        "both sets as members; common random numbers (every generation re-seeded)",
        "budget": {
            "episodes_per_candidate": args.episodes,
            "popsize_multipliers": [args.popsize, args.refine_popsize],
            "maxiter": [args.maxiter, args.refine_maxiter],
            "stage_cpu_budget_s": [args.time_budget, args.refine_time_budget],
            "finalists": args.finalists,
            "init_spread": args.init_spread,
            "same_as": "experiments/tune_fixed_pid.py defaults "
            "(torchrl_bier/data/fixed_pid_poles.json)",
        },
        "settings": {
            "seed": args.seed,
            "final_seed": final_seed,
            "final_episodes": args.final_episodes,
            "scenarios": scenarios,
            "scenario_episodes": args.scenario_episodes,
            "scenario_seed": args.scenario_seed,
            "max_steps": args.max_steps or 500,
            "quick": args.quick,
            "bootstrap": "scipy.stats.bootstrap, BCa, 9999 resamples, 95%, over episodes",
        },
        "controllers": controllers,
        "scenario_cpu_time_s": scen_cpu,
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(
            timespec="seconds"
        ),
        "command": (
            "OMP_NUM_THREADS=1 nice -n 10 .venv/bin/python -m experiments.headroom "
            + " ".join(sys.argv[1:] if argv is None else argv)
        ).rstrip(),
        "machine": machine(),
        "torch": torch.__version__,
        "cpu_time_s": round(time.process_time() - cpu_start, 1),
        "wall_time_s": round(time.time() - start, 1),
    }


def _print_summary(record: dict, out_dir: Path) -> None:
    controllers = record["controllers"]
    pid_nr = controllers["fixed_pid"]["train"]["norm_return"]["mean"]
    print(
        f"summary: fixed PID {pid_nr:.4f}; "
        + "; ".join(
            f"{n} {c['train']['norm_return']['mean']:.4f} "
            f"({_fmt_ci(c['train']['minus_pid'], signed=True)} vs PID)"
            for n, c in controllers.items()
            if n != "fixed_pid"
        )
        + f"; {record['cpu_time_s']} cpu-s, {record['wall_time_s']} s wall -> "
        f"{out_dir / 'headroom.json'}"
    )


def main(argv=None) -> dict:
    parser = build_parser()
    args = parser.parse_args(argv)
    for key in FULL:
        if getattr(args, key) is None:
            setattr(args, key, (QUICK if args.quick else FULL)[key])
    torch.set_num_threads(1)
    start, cpu_start = time.time(), time.process_time()
    pid_t = fixed_pid_poles()
    pid = pid_t.double().numpy()
    scenarios = [] if args.no_scenarios else list(SCENARIOS)

    results: dict[str, dict] = {}
    for schedule in args.schedules:
        print(f"=== tuning {schedule}", flush=True)
        results[schedule] = tune(schedule, args, pid)

    names, controllers = final_scoring(args, results, pid_t, pid)
    scen_cpu = scenario_scoring(args, scenarios, names, results, pid_t, controllers)
    record = headroom_record(
        args,
        argv,
        scenarios=scenarios,
        controllers=controllers,
        scen_cpu=scen_cpu,
        start=start,
        cpu_start=cpu_start,
    )
    out_dir = Path(args.out_dir)
    write_atomic(out_dir / "headroom.json", json.dumps(record, indent=1) + "\n")
    write_atomic(out_dir / "headroom.md", markdown(record))
    _print_summary(record, out_dir)
    return record


if __name__ == "__main__":
    main()
