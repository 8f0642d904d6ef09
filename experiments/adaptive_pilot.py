"""The adaptive-control pilot's table: each lever of ``uuv-adaptive-pilot`` against the envelope.

An adaptive controller must be at least the best fixed PID of every scenario. The envelope of a
scenario is the better of the training-tuned PID and the PID tuned on ``train-current`` on Table
1's episodes (500 per scenario, seed 2023; ``docs/results/current-pid/table.csv``); every run's
Table 1 is scored on those same episodes, so ``Table 1 - envelope`` is a paired difference of
means. Per run (``experiments/runner/grids.py``, ``ADAPTIVE_PILOT_VARIANTS``; the control is
``uuv-prior-main``'s BIER seeds 0-1, the same setting without the lever): the periodic evaluation
first / best / last, the critic's RMS TD error at the end (and per ``C1``), mean |a| (where the
checkpoint is on this machine), and Table 1 minus the envelope for the final and the
best-evaluation policies; the same for the combination's runs (``uuv-adaptive-main``, once its
fixed PID is evaluated). Writes ``docs/results/uuv-adaptive-pilot/pilot.md``::

    OMP_NUM_THREADS=1 .venv/bin/python -m experiments.adaptive_pilot
"""

from __future__ import annotations

import sys

if not __package__:  # run as a file: the imports below need the package
    sys.exit(
        "run it as a module, from the repository root: python -m experiments.adaptive_pilot"
    )

import csv
import math
import re
from pathlib import Path

import torch

from experiments import learning_pilot

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"
STUDY, CONTROL = "uuv-adaptive-pilot", "uuv-prior-main"
#: The combination's BIER vs CER study (``residual_base=box-current``): its runs are rows too.
MAIN = "uuv-adaptive-main"
#: The residual bases whose fixed PID (``a = 0``) is a row.
BASES = ("midpoint", "box-current")
CONTROL_RUNS = ["uuv-bier-seed0", "uuv-bier-seed1"]
SCENARIOS = learning_pilot.SCENARIOS


def envelope() -> dict[str, tuple[float, str]]:
    """Per scenario: the best fixed PID's Table-1 score and which PID it is."""
    with open(RESULTS / "current-pid" / "table.csv") as f:
        rows = list(csv.DictReader(f))
    out = {}
    for r in rows:
        tuned, current = float(r["tuned_pid"]), float(r["oracle_pid"])
        out[r["scenario"]] = (
            (current, "train-current") if current > tuned else (tuned, "tuned")
        )
    return out


def base_pid_rows(pid: dict[str, float]) -> list[dict]:
    """The fixed PIDs at the boxes' centres (``a = 0`` of a residual base) on Table 1's
    episodes, as rows of the table (computed once, then read from ``base_pids.csv``)."""
    path = RESULTS / STUDY / "base_pids.csv"
    done = set()
    if path.is_file():
        with open(path) as f:
            done = {r["base"] for r in csv.DictReader(f)}
    missing = [b for b in BASES if b not in done]
    if missing:
        from torchrl_bier.envs import evaluate_controller, residual_base_poles

        with open(path, "a", newline="") as f:
            writer = csv.writer(f)
            if not done:
                writer.writerow(["base", "scenario", "norm_return_mean"])
            for base in missing:
                for s in SCENARIOS:
                    out = evaluate_controller(
                        residual_base_poles(base, torch.float32),
                        scenario=s,
                        num_episodes=500,
                        seed=2023,
                    )
                    writer.writerow([base, s, out["norm_return_mean"]])
    rows: dict[str, dict] = {}
    with open(path) as f:
        for r in csv.DictReader(f):
            row = rows.setdefault(
                r["base"],
                {
                    "run": f"fixed PID at residual_base={r['base']} (a = 0)",
                    "eval_first": math.nan,
                    "eval_best": math.nan,
                    "eval_last": math.nan,
                    "td_rms_last": math.nan,
                    "td_rms_per_c1": math.nan,
                    "minus_pid": {},
                    "best_minus_pid": {},
                },
            )
            row["minus_pid"][r["scenario"]] = (
                float(r["norm_return_mean"]) - pid[r["scenario"]]
            )
    return list(rows.values())


def smoothness(folder: Path) -> dict[str, float]:
    """Per scenario: the largest steady-state mean |dW| over the force DoFs (N) of the
    run's Table 1 (empty for runs evaluated before the control-quality columns)."""
    path = folder / "table1.csv"
    if not path.is_file():
        return {}
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return {
        r["scenario"]: float(r["wrench_rate_force_max"])
        for r in rows
        if r.get("wrench_rate_force_max") and r["controller"] == rows[0]["controller"]
    }


def with_envelope(rows: list[dict], pid: dict[str, float]) -> list[dict]:
    """``rows`` of :func:`learning_pilot.rows_of` with ``minus_envelope`` (last and best)."""
    env = envelope()
    for r in rows:
        for key, out in (
            ("minus_pid", "minus_envelope"),
            ("best_minus_pid", "best_minus_envelope"),
        ):
            r[out] = {
                s: d + pid[s] - env[s][0]
                for s, d in r[key].items()
                if s in pid and s in env
            }
    return rows


def markdown(rows: list[dict], key: str) -> str:
    lines = [
        "| run | eval first / best / last | RMS TD error (/ C1) | mean abs(a) | "
        + " | ".join(SCENARIOS)
        + " | min | max abs(dW) F, baseline / s6 (N) |",
        "|---|---|---:|---:|" + "---:|" * (len(SCENARIOS) + 2),
    ]
    for r in rows:
        act = f"{r['mean_abs_action']:.3f}" if "mean_abs_action" in r else "—"
        vals = [r[key].get(s, math.nan) for s in SCENARIOS]
        cells = " | ".join("—" if v != v else f"{v:+.4f}" for v in vals)
        known = [v for v in vals if v == v]
        trained = r["eval_first"] == r["eval_first"]  # NaN: a fixed PID's row
        ev = (
            f"{r['eval_first']:.3f} / {r['eval_best']:.3f} / {r['eval_last']:.3f}"
            if trained
            else "—"
        )
        td = f"{r['td_rms_last']:.1f} ({r['td_rms_per_c1']:.2f})" if trained else "—"
        worst = f"{min(known):+.4f}" if known else "—"
        dw = r.get("smoothness", {})
        rate = (
            f"{dw['baseline']:.0f} / {dw['s6']:.0f}"
            if "baseline" in dw and "s6" in dw
            else "—"
        )
        lines.append(
            f"| {r['run']} | {ev} | {td} | {act} | {cells} | {worst} | {rate} |"
        )
    return "\n".join(lines) + "\n"


def cell_of(run: str) -> str:
    """A run's cell: its label without the seed.

    Examples:
        >>> cell_of("uuv-adaptive-main/uuv-bier-seed3"), cell_of("uuv-prior-caps-seed0")
        ('uuv-adaptive-main/uuv-bier', 'uuv-prior-caps')
    """
    return re.sub(r"-seed\d+$", "", run)


def cell_means(rows: list[dict], key: str, *, min_seeds: int = 2) -> list[dict]:
    """Per cell with at least ``min_seeds`` runs: per scenario the mean of ``key`` over the
    seeds and its 95 % percentile-bootstrap CI over seeds (``scipy.stats.bootstrap``, 2,000
    resamples, seed 0; with a few seeds the CI cannot be wider than their range)."""
    import numpy as np
    from scipy.stats import bootstrap

    cells: dict[str, list[dict]] = {}
    for r in rows:
        if r[key]:
            cells.setdefault(cell_of(r["run"]), []).append(r)
    out = []
    for cell, runs in cells.items():
        if len(runs) < min_seeds:
            continue
        stats = {}
        for s in SCENARIOS:
            vals = np.array([r[key][s] for r in runs if s in r[key]])
            if len(vals) < min_seeds:
                continue
            if np.ptp(vals) == 0:
                low = high = float(vals[0])
            else:
                ci = bootstrap(
                    (vals,),
                    np.mean,
                    n_resamples=2000,
                    method="percentile",
                    random_state=np.random.default_rng(0),
                ).confidence_interval
                low, high = float(ci.low), float(ci.high)
            stats[s] = (float(vals.mean()), low, high)
        out.append({"cell": cell, "seeds": len(runs), "stats": stats})
    return out


def means_markdown(cells: list[dict]) -> str:
    lines = [
        "| cell | seeds | " + " | ".join(SCENARIOS) + " | min |",
        "|---|---:|" + "---:|" * (len(SCENARIOS) + 1),
    ]
    for c in cells:
        vals = [c["stats"].get(s) for s in SCENARIOS]
        cells_text = " | ".join(
            "—" if v is None else f"{v[0]:+.4f} [{v[1]:+.4f}, {v[2]:+.4f}]"
            for v in vals
        )
        worst = min(v[0] for v in vals if v is not None)
        lines.append(f"| {c['cell']} | {c['seeds']} | {cells_text} | {worst:+.4f} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    torch.set_num_threads(1)
    pid_control = learning_pilot._table1(RESULTS / CONTROL / "fixed-pid")
    control = with_envelope(learning_pilot.rows_of(CONTROL, CONTROL_RUNS), pid_control)
    for r in control:
        r["run"] = f"{CONTROL}/{r['run']}"
    pid_pilot = learning_pilot._table1(RESULTS / STUDY / "fixed-pid")
    pilot = (
        with_envelope(learning_pilot.rows_of(STUDY), pid_pilot)
        if (RESULTS / STUDY).is_dir()
        else []
    )
    for r in pilot:
        r["smoothness"] = smoothness(RESULTS / STUDY / r["run"])
    main_rows = (
        with_envelope(
            learning_pilot.rows_of(MAIN),
            learning_pilot._table1(RESULTS / MAIN / "fixed-pid"),
        )
        if (RESULTS / MAIN / "fixed-pid").is_dir()
        else []
    )
    for r in main_rows:
        r["smoothness"] = smoothness(RESULTS / MAIN / r["run"])
        r["run"] = f"{MAIN}/{r['run']}"
    pilot += main_rows
    bases = with_envelope(base_pid_rows(pid_pilot), pid_pilot)
    env = envelope()
    best_of = ", ".join(f"{s}: {env[s][1]} {env[s][0]:.4f}" for s in SCENARIOS)
    text = (
        "# The adaptive-control pilot (uuv-adaptive-pilot) against the best fixed PID\n\n"
        "Written by `python -m experiments.adaptive_pilot` from the committed results. "
        "Table 1 (500 episodes per scenario, seed 2023) minus the envelope, the better "
        f"fixed PID of each scenario on the same episodes ({best_of}); `min`: the worst "
        "scenario. The first two rows are the control (`uuv-prior-main/` BIER seeds 0-1, "
        "the setting every lever changes one thing of); the `uuv-adaptive-main/` rows are "
        "the combination (`residual_base=box-current`, BIER and CER); the last rows are "
        "the fixed PIDs at the boxes' centres (the `prior-midpoint` policy's and the "
        "combination's a = 0).\n\n"
        "Final policy (the paper's column):\n\n"
        + markdown(control + pilot + bases, "minus_envelope")
        + "\nPolicy of the best periodic evaluation:\n\n"
        + markdown(
            [r for r in control + pilot if r["best_minus_envelope"]],
            "best_minus_envelope",
        )
        + "\nPer cell with two seeds or more: the mean over seeds of Table 1 minus the "
        "envelope, with its 95 % percentile-bootstrap CI over seeds. Final policy:\n\n"
        + means_markdown(cell_means(control + pilot, "minus_envelope"))
        + "\nPolicy of the best periodic evaluation:\n\n"
        + means_markdown(cell_means(control + pilot, "best_minus_envelope"))
    )
    out = RESULTS / STUDY / "pilot.md"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
