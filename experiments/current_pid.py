"""A fixed PID tuned on ``train-current`` against the training-tuned PID, on all of Table 1.

``train-current`` (``torchrl_bier.envs.scenarios``) contains the conditions of S3-S6 (faster set
points, currents up to 1 m/s from any side, a jump in half of the episodes). A fixed PID tuned on
it with ``tune_fixed_pid.py``'s scheme and budget (started from the shipped training-tuned poles)
is a baseline that has seen those conditions: if it beats the training-tuned PID where the current
is strong without losing on the nominal scenarios, it is the stronger baseline. Both are scored
on Table 1's episodes (500 per scenario, seed 2023), paired, with a 95 % BCa bootstrap CI of the
per-episode difference (``oracle_pid.score``). Resumable: the tuning is skipped when
``docs/results/current-pid/poles.json`` exists::

    OMP_NUM_THREADS=1 .venv/bin/python -m experiments.current_pid            # tune, then score
    OMP_NUM_THREADS=1 .venv/bin/python -m experiments.current_pid --table-only
"""

from __future__ import annotations

import sys

if not __package__:  # run as a file: the imports below need the package
    sys.exit(
        "run it as a module, from the repository root: python -m experiments.current_pid"
    )

import argparse
import json
from pathlib import Path

import torch

from experiments import oracle_pid, tune_fixed_pid
from torchrl_bier.envs import fixed_pid_poles
from torchrl_bier.envs.scenarios import TABLE_SCENARIOS

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "results" / "current-pid"
TUNED_ON = "train-current"


def tune() -> dict:
    """The poles tuned on ``train-current`` (tuned now, or read back)."""
    path = OUT / "poles.json"
    if path.is_file():
        return json.loads(path.read_text())
    OUT.mkdir(parents=True, exist_ok=True)
    init = ",".join(f"{x:.6f}" for x in fixed_pid_poles().tolist())
    return tune_fixed_pid.main(
        ["--scenario", TUNED_ON, "--init-poles", init, "--out", str(path)]
    )


def write(rows: list[dict]) -> str:
    """``table.csv`` and ``table.md`` of the two PIDs' paired rows; the markdown table."""
    return oracle_pid.write_table(
        rows,
        out=OUT,
        title="A fixed PID tuned on train-current against the training-tuned PID",
        names=(
            "training-tuned PID",
            "PID tuned on train-current",
            "difference",
        ),
        success="success: training-tuned / train-current",
        rmse=False,
        about=(
            "Normalised return on Table 1's episodes ({episodes} per scenario, seed "
            "{seed}); the PID of the third column is tuned on `train-current` episodes "
            "(seeds 0 and 1) by `python -m experiments.current_pid` (`tune_fixed_pid.py`'s "
            "scheme and budget, from the training-tuned poles)."
        ),
        records="the tuning record (poles, budget, CPU time, command) is `poles.json` "
        "beside this table",
    )


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--table-only", action="store_true", help="score the poles tuned already"
    )
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    if args.table_only and not (OUT / "poles.json").is_file():
        parser.error(f"nothing tuned yet: {OUT / 'poles.json'} is missing")
    poles = tune()["poles"]
    print(write([oracle_pid.score(s, poles) for s in TABLE_SCENARIOS]))


if __name__ == "__main__":
    main()
