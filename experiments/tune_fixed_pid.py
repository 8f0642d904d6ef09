"""Tune the fixed-pole PID baseline offline on the training distribution (writes the shipped JSON).

Optimiser: scipy's differential evolution (``vectorized=True``), maximising the mean normalised
return (spec section 6) over ``--episodes`` training episodes per candidate.

- Search space: log time constants, in two stages. Stage 1 searches one time constant per DoF,
  used as a triple real pole (6 dimensions: the three poles of a DoF are interchangeable, so the
  18-dimensional space has a 3! symmetry per DoF and its diagonal is the natural first cut).
  Stage 2 (``--refine-maxiter > 0``) searches all 18 poles with a population drawn around the
  stage-1 optimum (log-normal spread ``--init-spread``, the optimum itself as one member).
- Batched: the whole population is simulated in ONE batched environment of
  ``popsize * episodes`` vehicles; population member i always occupies the same slot of the batch.
- Common random numbers: every generation resets with the same seed, so slot i always sees the same
  episodes, and DE's selection (trial i against member i) compares the two on identical episodes.
- Final choice: the best ``--finalists`` distinct members are re-scored on ``--final-episodes``
  fresh training episodes (a different seed, the same for all finalists); the best is written.

Run (one core, low priority; at most about 10 CPU-minutes with the defaults: the stage budgets
are CPU seconds of this process, so the result does not depend on the machine's load)::

    OMP_NUM_THREADS=1 nice -n 10 .venv/bin/python experiments/tune_fixed_pid.py

The output JSON (``torchrl_bier/data/fixed_pid_poles.json``) holds the poles and the metadata of the
run (optimiser, budget, seeds, scores, date, command, wall time).
"""
from __future__ import annotations

import argparse
import datetime
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
import torch
from scipy.optimize import differential_evolution

from torchrl_bier.envs import PIDConfig, make_uuv_env, run_episodes

DEFAULT_OUT = Path(__file__).resolve().parents[1] / "torchrl_bier" / "data" / "fixed_pid_poles.json"


def expand(x: np.ndarray, structure: str) -> np.ndarray:
    """Search vector(s) of log time constants ``[..., d]`` -> poles ``[..., 18]`` (DoF-major)."""
    tau = np.exp(x)
    if structure == "triple":
        return np.repeat(tau, 3, axis=-1)
    return tau


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--episodes", type=int, default=64, help="training episodes per candidate")
    parser.add_argument("--popsize", type=int, default=5, help="scipy popsize multiplier")
    parser.add_argument("--maxiter", type=int, default=40)
    parser.add_argument("--seed", type=int, default=0, help="optimiser seed and episode seed")
    parser.add_argument("--final-episodes", type=int, default=500)
    parser.add_argument("--finalists", type=int, default=5)
    parser.add_argument("--time-budget", type=float, default=300.0, help="CPU seconds for stage 1")
    parser.add_argument("--refine-popsize", type=int, default=2, help="stage 2 popsize multiplier")
    parser.add_argument("--refine-maxiter", type=int, default=30, help="stage 2 generations (0: no stage 2)")
    parser.add_argument("--refine-time-budget", type=float, default=240.0, help="CPU seconds for stage 2")
    parser.add_argument("--init-spread", type=float, default=0.3, help="stage 2 initial spread (log tau)")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    start = time.time()
    cpu_start = time.process_time()

    lo, hi = math.log(PIDConfig.tau_min), math.log(PIDConfig.tau_max)
    history: list[dict] = []
    stages = []

    def run_stage(structure: str, popsize: int, maxiter: int, budget_s: float, init_best: np.ndarray | None):
        dim = 6 if structure == "triple" else 18
        members = popsize * dim
        env = make_uuv_env("train", num_envs=members * args.episodes, seed=args.seed)
        stage_start = time.process_time()

        def objective(xs: np.ndarray) -> np.ndarray:
            # xs: [dim, S] (scipy's vectorized layout); S <= members
            poles = expand(xs.T, structure)
            s = poles.shape[0]
            full = np.concatenate([poles, np.repeat(poles[-1:], members - s, axis=0)]) if s < members else poles
            action = torch.as_tensor(full, dtype=torch.float32).repeat_interleave(args.episodes, dim=0)
            env.set_seed(args.seed)  # common random numbers: slot i sees the same episodes every time
            out = run_episodes(env, action)
            score = out["norm_return"].reshape(members, args.episodes).mean(-1)[:s].double().numpy()
            history.append({"stage": structure, "t": round(time.time() - start, 1), "best": float(score.max()),
                            "mean": float(score.mean())})
            print(f"[{history[-1]['t']:7.1f}s] {structure} batch {len(history):3d}: best {score.max():.4f} "
                  f"mean {score.mean():.4f}", flush=True)
            return -score

        if init_best is None:
            init = "latinhypercube"
        else:  # around the previous stage's best (first member exactly it), log-normal spread
            rng = np.random.default_rng(args.seed)
            init = np.clip(init_best[None, :] + args.init_spread * rng.standard_normal((members, dim)), lo, hi)
            init[0] = init_best
        result = differential_evolution(
            objective, bounds=[(lo, hi)] * dim, popsize=popsize, maxiter=maxiter, seed=args.seed,
            vectorized=True, updating="deferred", polish=False, tol=1e-4, init=init,
            callback=lambda intermediate_result=None: time.process_time() - stage_start > budget_s,
        )
        stages.append({"structure": structure, "dimensions": dim, "popsize_multiplier": popsize,
                       "population": members, "maxiter": maxiter, "generations_run": int(result.nit),
                       "objective_calls": int(result.nfev), "best_norm_return": float(-result.fun),
                       "cpu_time_s": round(time.process_time() - stage_start, 1)})
        pop18 = expand(result.population, structure)
        return result, pop18

    r1, pop1 = run_stage("triple", args.popsize, args.maxiter, args.time_budget, None)
    candidates = [(e, p) for e, p in zip(r1.population_energies, pop1)]
    if args.refine_maxiter > 0:
        best18 = np.log(expand(r1.x, "triple"))
        r2, pop2 = run_stage("full", args.refine_popsize, args.refine_maxiter, args.refine_time_budget, best18)
        candidates += [(e, p) for e, p in zip(r2.population_energies, pop2)]
    de_time = time.time() - start

    # re-score the best distinct members on fresh common episodes
    candidates.sort(key=lambda c: c[0])
    finalists: list[np.ndarray] = []
    for _, cand in candidates:
        if all(np.abs(cand - f).max() > 1e-6 for f in finalists):
            finalists.append(cand)
        if len(finalists) == args.finalists:
            break
    final_seed = args.seed + 1
    final_env = make_uuv_env("train", num_envs=len(finalists) * args.final_episodes, seed=final_seed)
    poles = torch.as_tensor(np.stack(finalists), dtype=torch.float32)
    out = run_episodes(final_env, poles.repeat_interleave(args.final_episodes, dim=0))
    ret = out["norm_return"].reshape(len(finalists), args.final_episodes)
    rmse = out["rmse"].reshape(len(finalists), args.final_episodes)
    best = int(ret.mean(-1).argmax())
    best_poles = [round(float(x), 6) for x in poles[best]]
    record = {
        "poles": best_poles,
        "layout": "DoF-major: [u, v, w, phi, theta, psi] x 3 pole time constants (s)",
        "optimiser": "scipy.optimize.differential_evolution (vectorized, deferred updating, latinhypercube init)",
        "structure": "stage 1: one triple pole per DoF (6 dims); stage 2: all 18 poles, initialised around stage 1",
        "objective": "mean normalised return (mean_t exp(-(C2 e_L2)^2)) over training episodes, "
                     "common random numbers per population slot",
        "budget": {"episodes_per_candidate": args.episodes, "stages": stages},
        "seed": args.seed,
        "score": {
            "success_rate": float(out["success"].reshape(len(finalists), -1)[best].float().mean()),
            "final_seed": final_seed,
            "final_episodes": args.final_episodes,
            "norm_return_mean": float(ret[best].mean()),
            "norm_return_std": float(ret[best].std(unbiased=False)),
            "rmse_mean": float(rmse[best].mean()),
            "finalists_norm_return": [round(float(x), 5) for x in ret.mean(-1)],
        },
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "command": "OMP_NUM_THREADS=1 nice -n 10 .venv/bin/python experiments/tune_fixed_pid.py "
                   + " ".join(sys.argv[1:] if argv is None else argv),
        "wall_time_s": {"de": round(de_time, 1), "total": round(time.time() - start, 1)},
        "cpu_time_s": round(time.process_time() - cpu_start, 1),
        "torch": torch.__version__,
        "history": history,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(record, indent=1) + "\n")
    print(json.dumps({k: record[k] for k in ("poles", "score", "wall_time_s", "cpu_time_s")}, indent=1))
    return record


if __name__ == "__main__":
    main()
