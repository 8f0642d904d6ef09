"""The oracle inside the action box: fixed PIDs tuned with poles held to tau_pid exp(+-kappa).

The residual policy places poles ``tau_pid * exp(kappa * a)``, ``|a| <= 1`` (``action_mode=
residual``, ``residual_scale=kappa``). Whether a learner *can* reach the gains that win under
strong currents is then a question about that box: this tunes a fixed PID on a scenario with
``tune_fixed_pid.py``'s scheme and budget, but searching log factors ``|r| <= kappa`` on the box's
base poles (``--box-kappa``; stage 1 one factor per DoF, stage 2 all 18, the base itself in both
initial populations), and scores it on every Table-1 scenario against the training-tuned PID and
against the envelope of the fixed PIDs (per scenario, the better on those episodes of the
training-tuned PID and the PID tuned on ``train-current``, ``docs/results/current-pid/``), paired
on Table 1's episodes (500 per scenario, seed 2023) with 95 % BCa bootstrap CIs.

The cells (:data:`CELLS`): S6 and ``train-current``, each at kappa = ln 1.5 (the presets') and
ln 3, around the training-tuned poles; and ``train-current`` at ln 1.5 around the geometric
midpoint of the two fixed PIDs (``residual_base=midpoint``). Resumable per cell (a cell whose
JSON exists is not tuned again); ``--cells`` picks some::

    OMP_NUM_THREADS=1 nice -n 10 .venv/bin/python -m experiments.box_oracle
    OMP_NUM_THREADS=1 .venv/bin/python -m experiments.box_oracle --table-only

(about 9-10 CPU-minutes of tuning per cell and ~2 min of scoring per cell for the seven
scenarios). Output: ``docs/results/box-oracle/`` (one JSON per cell, ``table.md``, ``table.csv``).
"""

from __future__ import annotations

import sys

if not __package__:  # run as a file: the imports below need the package
    sys.exit(
        "run it as a module, from the repository root: python -m experiments.box_oracle"
    )

import argparse
import csv
import datetime
import json
import math
from pathlib import Path

import torch

from experiments import tune_fixed_pid
from experiments.runner.provenance import machine_info
from experiments.tuning import bootstrap_ci
from torchrl_bier.envs import fixed_pid_poles, residual_base_poles
from torchrl_bier.envs.metrics import evaluate_controller
from torchrl_bier.envs.scenarios import TABLE_SCENARIOS

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "results" / "box-oracle"
CURRENT_PID = ROOT / "docs" / "results" / "current-pid" / "poles.json"
TABLE1_EPISODES, TABLE1_SEED = 500, 2023
LN15, LN3 = math.log(1.5), math.log(3.0)
#: name -> (tuned on, kappa, box base: "tuned" or "midpoint")
CELLS = {
    "s6-ln1.5": ("s6", LN15, "tuned"),
    "train-current-ln1.5": ("train-current", LN15, "tuned"),
    "train-current-ln1.5-midpoint": ("train-current", LN15, "midpoint"),
    "s6-ln3": ("s6", LN3, "tuned"),
    "train-current-ln3": ("train-current", LN3, "tuned"),
}


def current_pid_poles() -> torch.Tensor:
    """The fixed PID tuned on ``train-current`` (the package's copy of ``CURRENT_PID``)."""
    return residual_base_poles("train-current", torch.float32)


def base_poles(kind: str) -> torch.Tensor:
    """A box's base: ``"tuned"`` or ``"midpoint"`` (:func:`residual_base_poles`)."""
    return residual_base_poles(kind, torch.float32)


def tune(name: str) -> dict:
    """The cell's poles (tuned now, or read back from an earlier run)."""
    path = OUT / f"{name}.json"
    if path.is_file():
        return json.loads(path.read_text())
    scenario, kappa, base = CELLS[name]
    OUT.mkdir(parents=True, exist_ok=True)
    return tune_fixed_pid.main(
        [
            "--scenario",
            scenario,
            "--box-kappa",
            f"{kappa:.7f}",
            "--box-base",
            ",".join(f"{x:.6f}" for x in base_poles(base).tolist()),
            "--out",
            str(path.relative_to(ROOT)),
        ]
    )


def _paired(a: torch.Tensor, b: torch.Tensor) -> tuple[float, float, float]:
    diff = (a.double() - b.double()).numpy()
    low, high = bootstrap_ci(diff, n_resamples=10_000, seed=0)
    return float(diff.mean()), low, high


def score(poles: dict[str, torch.Tensor], scenario: str) -> list[dict]:
    """Every cell against the training-tuned PID and the envelope on ``scenario``."""
    kw = dict(scenario=scenario, num_episodes=TABLE1_EPISODES, seed=TABLE1_SEED)
    tuned = evaluate_controller(fixed_pid_poles(), **kw)["norm_return"]
    current = evaluate_controller(current_pid_poles(), **kw)["norm_return"]
    envelope = current if current.double().mean() > tuned.double().mean() else tuned
    rows = []
    for name, p in poles.items():
        mine = evaluate_controller(p, **kw)["norm_return"]
        d_t, lo_t, hi_t = _paired(mine, tuned)
        d_e, lo_e, hi_e = _paired(mine, envelope)
        rows.append(
            {
                "cell": name,
                "scenario": scenario,
                "cell_return": float(mine.double().mean()),
                "tuned_pid": float(tuned.double().mean()),
                "current_pid": float(current.double().mean()),
                "minus_tuned": d_t,
                "minus_tuned_low": lo_t,
                "minus_tuned_high": hi_t,
                "minus_envelope": d_e,
                "minus_envelope_low": lo_e,
                "minus_envelope_high": hi_e,
            }
        )
    return rows


def write_table(rows: list[dict]) -> str:
    """``table.csv`` and ``table.md`` under :data:`OUT`; the markdown table."""
    with open(OUT / "table.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    lines = [
        "| cell | scenario | box oracle | - training-tuned PID [95 % CI] | "
        "- best fixed PID [95 % CI] |",
        "|---|---|---:|---:|---:|",
    ]
    for r in sorted(rows, key=lambda r: (r["cell"], r["scenario"])):
        lines.append(
            f"| {r['cell']} | {r['scenario']} | {r['cell_return']:.4f} | "
            f"{r['minus_tuned']:+.4f} [{r['minus_tuned_low']:+.4f}, "
            f"{r['minus_tuned_high']:+.4f}] | {r['minus_envelope']:+.4f} "
            f"[{r['minus_envelope_low']:+.4f}, {r['minus_envelope_high']:+.4f}] |"
        )
    table = "\n".join(lines)
    (OUT / "table.md").write_text(
        "# The oracle inside the action box\n\n"
        "Fixed PIDs tuned by `python -m experiments.box_oracle` (`tune_fixed_pid.py "
        "--box-kappa`: poles `base * exp(r)`, `|r| <= kappa`) on the scenario of the cell "
        "name, scored on Table 1's episodes "
        f"({TABLE1_EPISODES} per scenario, seed {TABLE1_SEED}) against the training-tuned "
        "PID and against the best fixed PID of each scenario (the better, on these "
        "episodes, of the training-tuned PID and the PID tuned on `train-current`). CI: 95 "
        "% BCa bootstrap of the paired per-episode difference.\n\n"
        f"{table}\n\n"
        f"Written {datetime.date.today().isoformat()} on "
        f"{machine_info()['cpu_model']}, torch {torch.__version__}; the tuning records "
        "(poles, box, budget, CPU time, command) are the JSON files beside this table.\n"
    )
    return table


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--cells",
        default=",".join(CELLS),
        help=f"comma-separated cells to tune (default: all of {tuple(CELLS)})",
    )
    parser.add_argument(
        "--table-only", action="store_true", help="score the cells tuned so far"
    )
    args = parser.parse_args(argv)
    names = [c.strip() for c in args.cells.split(",") if c.strip()]
    bad = sorted(set(names) - set(CELLS))
    if bad or not names:
        parser.error(f"--cells must name some of {tuple(CELLS)}, got {bad or names}")
    torch.set_num_threads(1)
    if not args.table_only:
        for name in names:
            tune(name)
    tuned = {
        name: torch.tensor(json.loads((OUT / f"{name}.json").read_text())["poles"])
        for name in CELLS
        if (OUT / f"{name}.json").is_file()
    }
    if not tuned:
        parser.error(f"no cell tuned yet under {OUT}")
    rows = [r for s in TABLE_SCENARIOS for r in score(tuned, s)]
    print(write_table(rows))


if __name__ == "__main__":
    main()
