"""The oracle of adaptation: a fixed PID tuned on each Table-1 scenario vs the training-tuned PID.

A learned controller that adapts to the current can at best do what a fixed PID tuned for that
very scenario does (on average over the scenario's episodes). For each scenario this tunes the
18 poles with ``tune_fixed_pid.py``'s differential-evolution scheme and budget (stage 1: one
triple pole per DoF; stage 2: all 18 poles; CPU-second budgets; 64 episodes a candidate, seed 0;
the finalists re-scored on 500 fresh episodes, seed 1), started from the shipped training-tuned
poles (``--init-poles``), on the scenario's own episodes instead of the training distribution's.
Both controllers are then scored on Table 1's episodes (500 per scenario, seed 2023: disjoint
from the tuning's seeds 0 and 1), and the per-episode paired difference gets a 95 % bootstrap CI
(``scipy.stats.bootstrap``, BCa, 10,000 resamples): the headroom a scenario-specific fixed PID
has over the training-tuned one.

Resumable: a scenario whose ``docs/results/oracle-pid/<scenario>.json`` exists is not tuned
again. Run two processes for the two cores, then the table::

    OMP_NUM_THREADS=1 nice -n 10 .venv/bin/python -m experiments.oracle_pid --scenarios s1,s2,s3 &
    OMP_NUM_THREADS=1 nice -n 10 .venv/bin/python -m experiments.oracle_pid --scenarios s4,s5,s6 &
    wait; .venv/bin/python -m experiments.oracle_pid --table-only

(about 9-10 CPU-minutes of tuning and ~20 s of scoring per scenario).
"""

from __future__ import annotations

import sys

if not __package__:  # run as a file: the imports below need the package
    sys.exit(
        "run it as a module, from the repository root: python -m experiments.oracle_pid"
    )

import argparse
import csv
import datetime
import json
from pathlib import Path

import numpy as np
import torch

from experiments import tune_fixed_pid
from experiments.runner.provenance import machine_info
from experiments.tuning import bootstrap_ci
from torchrl_bier.envs import fixed_pid_poles
from torchrl_bier.envs.metrics import evaluate_controller

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "results" / "oracle-pid"
TABLE1_SCENARIOS = ("s1", "s2", "s3", "s4", "s5", "s6")
TABLE1_EPISODES, TABLE1_SEED = 500, 2023


def tune(scenario: str) -> dict:
    """The scenario's oracle poles (tuned now, or read back from an earlier run)."""
    path = OUT / f"{scenario}.json"
    if path.is_file():
        return json.loads(path.read_text())
    init = ",".join(f"{x:.6f}" for x in fixed_pid_poles().tolist())
    return tune_fixed_pid.main(
        ["--scenario", scenario, "--init-poles", init, "--out", str(path)]
    )


def paired_ci(diff: np.ndarray) -> tuple[float, float]:
    """95 % BCa bootstrap CI of the mean of per-episode paired differences."""
    return bootstrap_ci(diff, n_resamples=10_000, seed=0)


def score(scenario: str, poles: list[float]) -> dict:
    """Training-tuned and oracle PIDs on Table 1's episodes of ``scenario``, paired."""
    kw = dict(scenario=scenario, num_episodes=TABLE1_EPISODES, seed=TABLE1_SEED)
    base = evaluate_controller(fixed_pid_poles(), **kw)
    oracle = evaluate_controller(torch.tensor(poles), **kw)
    diff = (oracle["norm_return"].double() - base["norm_return"].double()).numpy()
    low, high = paired_ci(diff)
    return {
        "scenario": scenario,
        "tuned_pid": base["norm_return_mean"],
        "oracle_pid": oracle["norm_return_mean"],
        "headroom": float(diff.mean()),
        "ci_low": low,
        "ci_high": high,
        "tuned_success": base["success_rate"],
        "oracle_success": oracle["success_rate"],
        "tuned_rmse_step": base["rmse_step_mean"],
        "oracle_rmse_step": oracle["rmse_step_mean"],
    }


def write_table(
    rows: list[dict],
    *,
    out: Path = OUT,
    title: str = "The per-scenario oracle PID against the training-tuned PID",
    names: tuple[str, str, str] = (
        "tuned PID",
        "oracle PID",
        "headroom (oracle - tuned)",
    ),
    success: str = "success tuned / oracle",
    rmse: bool = True,
    about: str = (
        "Normalised return (Table 1's metric) on Table 1's episodes ({episodes} per "
        "scenario, seed {seed}); the oracle of each scenario is tuned on that "
        "scenario's episodes (seeds 0 and 1) by `experiments/oracle_pid.py` "
        "(`tune_fixed_pid.py`'s scheme and budget, from the training-tuned poles)."
    ),
    records: str = "the tuning records (poles, budget, CPU time, command) are the JSON "
    "files beside this table",
) -> str:
    """``table.csv`` and ``table.md`` of paired rows from :func:`score` under ``out``.

    The defaults write the oracle's table; ``experiments.current_pid`` passes its own
    names and text. Returns the markdown table.
    """
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "table.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    header = (
        f"| scenario | {names[0]} | {names[1]} | {names[2]} [95 % CI] | {success} |"
    )
    lines = [
        header + (" RMSE (b) tuned / oracle |" if rmse else ""),
        "|---|---:|---:|---:|---:|" + ("---:|" if rmse else ""),
    ]
    for r in rows:
        lines.append(
            f"| {r['scenario']} | {r['tuned_pid']:.4f} | {r['oracle_pid']:.4f} | "
            f"{r['headroom']:+.4f} [{r['ci_low']:+.4f}, {r['ci_high']:+.4f}] | "
            f"{r['tuned_success']:.3f} / {r['oracle_success']:.3f} |"
            + (
                f" {r['tuned_rmse_step']:.4f} / {r['oracle_rmse_step']:.4f} |"
                if rmse
                else ""
            )
        )
    table = "\n".join(lines)
    (out / "table.md").write_text(
        f"# {title}\n\n"
        + about.format(episodes=TABLE1_EPISODES, seed=TABLE1_SEED)
        + " CI: 95 % BCa bootstrap of the paired per-episode difference.\n\n"
        f"{table}\n\n"
        f"Written {datetime.date.today().isoformat()} on {machine_info()['cpu_model']}, "
        f"torch {torch.__version__}; {records}.\n"
    )
    return table


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--scenarios",
        default=",".join(TABLE1_SCENARIOS),
        help="comma-separated Table-1 scenarios to tune (default: s1..s6)",
    )
    parser.add_argument(
        "--table-only",
        action="store_true",
        help="score the scenarios tuned so far and write table.md/table.csv",
    )
    args = parser.parse_args(argv)
    names = [s.strip() for s in args.scenarios.split(",") if s.strip()]
    bad = sorted(set(names) - set(TABLE1_SCENARIOS))
    if bad or not names:
        parser.error(
            f"--scenarios must name some of {TABLE1_SCENARIOS}, got {bad or names}"
        )
    torch.set_num_threads(1)
    if not args.table_only:
        for scenario in names:
            tune(scenario)
        return
    rows = []
    for scenario in TABLE1_SCENARIOS:
        path = OUT / f"{scenario}.json"
        if path.is_file():
            rows.append(score(scenario, json.loads(path.read_text())["poles"]))
    if not rows:
        parser.error(f"no scenario tuned yet under {OUT}")
    print(write_table(rows))


if __name__ == "__main__":
    main()
