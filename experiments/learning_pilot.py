"""The learning pilot's table: each cell of ``uuv-learning-pilot`` against its control cell.

The control is ``uuv-objective-k15``'s BIER (terminal_value, residual poles, kappa = ln 1.5, the
same 64,000-step command); each pilot cell changes one thing (``experiments/runner/grids.py``,
``LEARNING_PILOT_VARIANTS``). Per run: the periodic deterministic evaluation (32 ``baseline``
episodes, seed + 10,000) first / best / last and its least-squares slope per 10,000 steps, the
critic's RMS TD error at the end (``sqrt(2 loss_qvalue)``, also divided by ``C1`` so that a
rescaled reward compares), mean |a| of the final policy over one ``baseline`` episode (where the
checkpoint is still on this machine), and Table 1 (500 episodes per scenario, seed 2023) minus the
fixed PID's on the same episodes. Writes ``docs/results/uuv-learning-pilot/pilot.md``::

    OMP_NUM_THREADS=1 .venv/bin/python -m experiments.learning_pilot
"""

from __future__ import annotations

import sys

if not __package__:  # run as a file: the imports below need the package
    sys.exit(
        "run it as a module, from the repository root: python -m experiments.learning_pilot"
    )

import csv
import json
import math
from pathlib import Path

from experiments import pilot_diagnostics

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"
STUDY, CONTROL = "uuv-learning-pilot", "uuv-objective-k15"
#: Runs of later studies that continue the pilot: uuv-prior-main's BIER runs are the actor-prior
#: cell's command (its seed 1 is the pilot cell's second seed), uuv-current-pilot trains that
#: cell on train-current.
FOLLOW_UPS = ("uuv-prior-main", "uuv-current-pilot")
SCENARIOS = ("baseline", "s1", "s2", "s3", "s4", "s5", "s6")


def _table1(folder: Path) -> dict[str, float]:
    path = folder / "table1.csv"
    if not path.is_file():
        return {}
    with open(path) as f:
        rows = list(csv.DictReader(f))
    out: dict[str, float] = {}
    for (
        r
    ) in rows:  # the first controller of the table (the PID's folder also has others)
        if r["controller"] == rows[0]["controller"]:
            out[r["scenario"]] = float(r["norm_return_mean"])
    return out


def _slope(points: list[tuple[float, float]]) -> float:
    if len(points) < 2:
        return math.nan
    xs, ys = [p[0] for p in points], [p[1] for p in points]
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    sxx = sum((x - mx) ** 2 for x in xs)
    return 1e4 * sum((x - mx) * (y - my) for x, y in zip(xs, ys, strict=True)) / sxx


def rows_of(study: str, labels: list[str] | None = None) -> list[dict]:
    pid = _table1(RESULTS / study / "fixed-pid")
    out = []
    for row in pilot_diagnostics.diagnose(
        str(RESULTS), str(ROOT / "runs" / "studies"), study
    ):
        if labels is not None and row["run"] not in labels:
            continue
        folder = RESULTS / study / row["run"]
        cfg = json.loads((folder / "config.json").read_text())
        c1 = cfg["uuv_task"]["reward_scale"]
        ev = pilot_diagnostics._csv(
            str(folder / "logs/scalars/eval/norm_return_mean.csv")
        )
        t1 = _table1(folder)
        best = _table1(folder / "evaluation-best")
        row.update(
            best_minus_pid={
                s: best[s] - pid[s] for s in SCENARIOS if s in best and s in pid
            },
            study=study,
            slope=_slope(ev),
            td_rms_per_c1=row["td_rms_last"] / c1,
            minus_pid={s: t1[s] - pid[s] for s in SCENARIOS if s in t1 and s in pid},
        )
        out.append(row)
    return out


def markdown(rows: list[dict]) -> str:
    head = " | ".join(SCENARIOS)
    lines = [
        "| run | eval first / best / last | slope per 10k steps | RMS TD error (/ C1) "
        f"| mean abs(a) | Table 1 - PID: {head} |",
        "|---|---|---:|---:|---:|" + "---:|" * len(SCENARIOS),
    ]
    for r in rows:
        act = f"{r['mean_abs_action']:.3f}" if "mean_abs_action" in r else "—"
        diffs = " | ".join(
            f"{r['minus_pid'][s]:+.3f}" if s in r["minus_pid"] else "—"
            for s in SCENARIOS
        )
        lines.append(
            f"| {r['run']} | {r['eval_first']:.3f} / {r['eval_best']:.3f} / "
            f"{r['eval_last']:.3f} | {r['slope']:+.4f} | {r['td_rms_last']:.1f} "
            f"({r['td_rms_per_c1']:.2f}) | {act} | {diffs} |"
        )
    return "\n".join(lines) + "\n"


def _mean_row(label: str, rows: list[dict], key: str) -> str:
    vals = {s: [r[key][s] for r in rows if s in r[key]] for s in SCENARIOS}
    cells = " | ".join(
        f"{sum(v) / len(v):+.4f} ({min(v):+.3f} .. {max(v):+.3f})" if v else "—"
        for v in vals.values()
    )
    return f"| {label} | {len(rows)} | {cells} |"


def last_and_best(rows: list[dict]) -> str:
    """Per study and buffer: Table 1 - PID of the final policy (the paper's column) and of the
    policy of the best periodic evaluation, mean over seeds (min .. max)."""
    head = " | ".join(SCENARIOS)
    lines = [
        f"| cell, policy | seeds | Table 1 - PID: {head} |",
        "|---|---:|" + "---|" * len(SCENARIOS),
    ]
    cells: dict[str, list[dict]] = {}
    for r in rows:
        arm = "cer" if "-cer-" in r["run"] else "bier"
        cells.setdefault(f"{r['study']} {arm}", []).append(r)
    for name, group in cells.items():
        lines.append(_mean_row(f"{name}, last", group, "minus_pid"))
        with_best = [r for r in group if r["best_minus_pid"]]
        if with_best:
            lines.append(_mean_row(f"{name}, best", with_best, "best_minus_pid"))
    return "\n".join(lines) + "\n"


def main() -> None:
    import torch

    torch.set_num_threads(1)
    control = rows_of(CONTROL, ["uuv-bier-seed0", "uuv-bier-seed1"])
    pilot = rows_of(STUDY)
    every = [
        row
        for study in FOLLOW_UPS
        if (RESULTS / study).is_dir()
        for row in rows_of(study)
    ]
    follow = [row for row in every if "-cer-" not in row["run"]]
    text = (
        "# The learning pilot (uuv-learning-pilot) against its control (uuv-objective-k15 BIER)\n\n"
        "Written by `python -m experiments.learning_pilot` from the committed results (the "
        "mean abs(a) column needs the run's checkpoint, kept only on the machine that trained "
        "it). The PID's periodic-evaluation score on the same 32 episodes is "
        f"{pilot[0]['pid_same_episodes'] if pilot else math.nan:.3f} (seed 10,000) and "
        f"{pilot[-1]['pid_same_episodes'] if pilot else math.nan:.3f} (the last run's seed).\n\n"
        + markdown(control + pilot)
        + (
            "\nLater studies with the actor-prior cell's command (`uuv-prior-main`'s BIER runs; "
            "its seed 1 is the cell's second seed) and that cell trained on `train-current` "
            "(`uuv-current-pilot`); each against the fixed PID of its own study folder (the "
            "same 500 episodes per scenario).\n\n"
            + markdown(follow)
            + "\nThe final policy (`last`, the paper's column) and the policy of the best "
            "periodic evaluation (`best`: 32 `baseline` episodes every 8,000 steps, seeds "
            "disjoint from Table 1's), Table 1 - PID, mean over seeds (min .. max):\n\n"
            + last_and_best(every)
            if follow
            else ""
        )
    )
    out = RESULTS / STUDY / "pilot.md"
    out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
