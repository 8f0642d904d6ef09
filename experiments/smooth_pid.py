"""The smooth fixed PIDs on every Table-1 scenario: return and steady-state |dW| against the bound.

A smooth controller must meet the steady-state bound (mean |dW| per step <= 50 N per force DoF and
<= 50 N m per moment DoF over steps 200-500) on every scenario, not only where it was tuned. This
scores, on Table 1's episodes (500 per scenario, seed 2023), the training-tuned PID and the smooth
PIDs: tuned on ``train`` (``docs/results/smooth-pid/poles-train.json``), on ``train-mixture``
(``torchrl_bier/data/fixed_pid_poles_smooth.json``, a copy of
``docs/results/smooth-pid/poles-train-mixture.json``: the bound on the mean over the episodes),
on ``train-mixture`` with the bound on the worst 20 % of the episodes
(``poles-train-mixture-worst20.json``) and the same on ``train-current``, the tables' smooth PID
(``torchrl_bier/data/fixed_pid_poles_smooth_robust.json``, a copy of
``poles-train-current-worst20.json``): normalised return, the largest force / moment |dW|,
whether the bound holds and the share of episodes above it. Writes
``docs/results/smooth-pid/table.md`` and ``.csv``::

    OMP_NUM_THREADS=1 .venv/bin/python -m experiments.smooth_pid

(the tunings: docs/design-notes.md#pid-steady-state-chatter; the scoring takes about 5
CPU-minutes.) ``--late-window`` writes ``late-window.md`` instead: S5 and S6 over the
steady-state window and over steps 450-500 (after S6's current jump has settled), about a
CPU-minute.
"""

from __future__ import annotations

import sys

if not __package__:  # run as a file: the imports below need the package
    sys.exit(
        "run it as a module, from the repository root: python -m experiments.smooth_pid"
    )

import argparse
import csv
import datetime
import json
from pathlib import Path

import torch

from experiments.runner.provenance import machine_info
from torchrl_bier.envs import evaluate_controller, fixed_pid_poles
from torchrl_bier.envs.baseline import SMOOTH_PID_OBJECTIVE
from torchrl_bier.envs.scenarios import TABLE_SCENARIOS

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "results" / "smooth-pid"
ON_TRAIN = OUT / "poles-train.json"
ON_MIXTURE_WORST = OUT / "poles-train-mixture-worst20.json"
BOUND_FORCE, BOUND_MOMENT = 50.0, 50.0


#: The label of the tables' smooth PID (:data:`SMOOTH_PID_OBJECTIVE`).
ROBUST_LABEL = "smooth PID (worst 20 %, train-current; the tables')"
MEAN_BOUND_LABEL = "smooth PID (train-mixture)"


def controllers() -> dict[str, torch.Tensor]:
    return {
        "tuned PID": fixed_pid_poles(),
        "smooth PID (train)": torch.tensor(json.loads(ON_TRAIN.read_text())["poles"]),
        MEAN_BOUND_LABEL: fixed_pid_poles(objective="smooth"),
        "smooth PID (worst 20 %, train-mixture)": torch.tensor(
            json.loads(ON_MIXTURE_WORST.read_text())["poles"]
        ),
        ROBUST_LABEL: fixed_pid_poles(objective=SMOOTH_PID_OBJECTIVE),
    }


def share_over_bound(wrench_rate: torch.Tensor) -> float:
    """The share of episodes (rows of the ``[K, 6]`` steady-state mean ``|dW|``) with a
    force DoF above :data:`BOUND_FORCE` or a moment DoF above :data:`BOUND_MOMENT`: the
    episodes that entered the loop's limit cycle.

    Examples:
        >>> share_over_bound(torch.tensor([[60.0, 0, 0, 0, 0, 0], [1, 1, 1, 1, 1, 1]]))
        0.5
    """
    over = (wrench_rate[:, :3] > BOUND_FORCE).any(-1) | (
        wrench_rate[:, 3:] > BOUND_MOMENT
    ).any(-1)
    return float(over.double().mean())


def rows() -> list[dict]:
    out = []
    for scenario in TABLE_SCENARIOS:
        for name, poles in controllers().items():
            r = evaluate_controller(
                poles, scenario=scenario, num_episodes=500, seed=2023
            )
            force, moment = r["wrench_rate_force_max"], r["wrench_rate_moment_max"]
            out.append(
                {
                    "scenario": scenario,
                    "controller": name,
                    "norm_return": r["norm_return_mean"],
                    "wrench_rate_force_max": force,
                    "wrench_rate_moment_max": moment,
                    "meets_bound": force <= BOUND_FORCE and moment <= BOUND_MOMENT,
                    "episodes_over_bound": share_over_bound(r["wrench_rate"]),
                }
            )
    return out


def write(table: list[dict]) -> str:
    OUT.mkdir(parents=True, exist_ok=True)
    with open(OUT / "table.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(table[0]))
        writer.writeheader()
        writer.writerows(table)
    lines = [
        "| scenario | controller | norm. return | max abs(dW) F (N) | max abs(dW) M (N m) "
        "| meets the bound | episodes over it |",
        "|---|---|---:|---:|---:|---|---:|",
    ]
    for r in table:
        lines.append(
            f"| {r['scenario']} | {r['controller']} | {r['norm_return']:.4f} | "
            f"{r['wrench_rate_force_max']:.0f} | {r['wrench_rate_moment_max']:.0f} | "
            f"{'yes' if r['meets_bound'] else 'no'} | "
            f"{100 * r['episodes_over_bound']:.0f} % |"
        )
    text = "\n".join(lines)
    (OUT / "table.md").write_text(
        "# The smooth fixed PIDs against the steady-state bound\n\n"
        "`python -m experiments.smooth_pid`: Table 1's episodes (500 per scenario, seed "
        "2023); `max abs(dW)`: the largest, over the force (moment) DoFs, of the mean |dW| "
        f"per step over steps 200-500; the bound is {BOUND_FORCE:g} N and "
        f"{BOUND_MOMENT:g} N m; `episodes over it`: the share of episodes with a DoF "
        "above it (the chatter is a limit cycle that some episodes enter).\n\n"
        f"{text}\n\nWritten {datetime.date.today().isoformat()} "
        f"on {machine_info()['cpu_model']}, torch {torch.__version__}.\n"
    )
    return text


#: The late window: steps 450-500, after S6's current jump (steps 100-400) has had at least
#: 50 steps (2.5 s) to settle in every episode.
LATE_WINDOW = (450, 500)


def late_window_rows() -> list[dict]:
    """S5 (S6 without the jump) and S6, the tuned and the shipped smooth PID: the largest
    force / moment |dW| over the steady-state window and over :data:`LATE_WINDOW` (is S6's
    excess the jump's transient?)."""
    out = []
    every = controllers()
    for scenario in ("s5", "s6"):
        for name in ("tuned PID", MEAN_BOUND_LABEL, ROBUST_LABEL):
            poles = every[name]
            for window in ((200, 500), LATE_WINDOW):
                r = evaluate_controller(
                    poles,
                    scenario=scenario,
                    num_episodes=500,
                    seed=2023,
                    smoothness_window=window,
                )
                out.append(
                    {
                        "scenario": scenario,
                        "controller": name,
                        "window": f"{window[0]}-{window[1]}",
                        "dw_force_max": r["wrench_rate_force_max"],
                        "dw_moment_max": r["wrench_rate_moment_max"],
                    }
                )
    return out


def write_late_window(table: list[dict]) -> str:
    lines = [
        "| scenario | controller | window (steps) | max abs(dW) F (N) | max abs(dW) M (N m) |",
        "|---|---|---|---:|---:|",
    ]
    for r in table:
        lines.append(
            f"| {r['scenario']} | {r['controller']} | {r['window']} | "
            f"{r['dw_force_max']:.0f} | {r['dw_moment_max']:.0f} |"
        )
    text = "\n".join(lines)
    cpu = machine_info()["cpu_model"]
    (OUT / "late-window.md").write_text(
        "# Is S6's steady-state |dW| the current jump's transient?\n\n"
        "`python -m experiments.smooth_pid --late-window`: Table 1's episodes (500 per "
        "scenario, seed 2023); S6's current jumps between steps 100 and 400, so steps "
        f"{LATE_WINDOW[0]}-{LATE_WINDOW[1]} are at least 2.5 s after it in every episode; S5 "
        "is S6 without the jump.\n\n"
        f"{text}\n\nWritten {datetime.date.today().isoformat()} on {cpu}, torch "
        f"{torch.__version__}.\n"
    )
    return text


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--late-window",
        action="store_true",
        help="only the S5/S6 table over the steady-state and the late window",
    )
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    if args.late_window:
        print(write_late_window(late_window_rows()))
        return
    print(write(rows()))


if __name__ == "__main__":
    main()
