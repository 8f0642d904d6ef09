"""The study's Markdown tables: scores per cell, comparisons, crossings, Table 1,
references, runs."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from .formatting import (  # noqa: F401  (re-exported: the tables' vocabulary)
    DISPLAY,
    SCORE_LABELS,
    display,
    fmt,
    fmt_ci,
    md_table,
)
from .paper import (
    HOPPER_UNIFORM_ORIENTATION,
    PAPER_BEST,
    PAPER_TABLE1,
    PAPER_TABLE1_SOURCE,
    SAC_AT_STEPS_SOURCE,
    SAC_REFERENCES,
    sac_reference_at,
)
from .results import RunResult
from .scores import DROP_MARGIN
from .statistics import (
    difference_ci,
    interval_estimates,
    probability_of_improvement,
    ratio_ci,
    verdict,
)


def cells_markdown(
    cells: Mapping[tuple[str, str], list[RunResult]],
    scores: Mapping[str, dict],
    *,
    reps: int,
    seed: int,
    window: int,
) -> str:
    """Per cell and score: mean [95% CI] and IQM [95% CI] over seeds."""
    rows = []
    per = {
        f"{key}|{p}|{v}": [
            scores[r.label][key]
            for r in runs
            if scores[r.label][key] == scores[r.label][key]
        ]
        for key in SCORE_LABELS
        for (p, v), runs in cells.items()
    }
    est = interval_estimates(per, reps=reps, seed=seed)
    for key in SCORE_LABELS:
        for (p, v), runs in cells.items():
            e = est.get(f"{key}|{p}|{v}")
            if e is None:
                continue
            # one seed: no interval to show (a zero-width one would mislead)
            if e["n"] < 2:
                mean_cell, iqm_cell = (
                    f"{fmt(e['mean'])} [— 1 seed]",
                    f"{fmt(e['iqm'])} [— 1 seed]",
                )
            else:
                mean_cell = fmt_ci(e["mean"], e["mean_lo"], e["mean_hi"])
                iqm_cell = fmt_ci(e["iqm"], e["iqm_lo"], e["iqm_hi"])
            rows.append(
                [
                    p,
                    display(v),
                    SCORE_LABELS[key].format(w=window),
                    e["n"],
                    mean_cell,
                    iqm_cell,
                    ", ".join(fmt(scores[r.label][key]) for r in runs),
                ]
            )
    return md_table(
        [
            "task",
            "buffer",
            "score",
            "seeds",
            "mean [95% CI]",
            "IQM [95% CI]",
            "per seed",
        ],
        rows,
    )


def comparisons(
    cells: Mapping[tuple[str, str], list[RunResult]],
    scores: Mapping[str, dict],
    *,
    reference: str,
    reps: int,
    seed: int,
    keys: Sequence[str] = ("final_eval", "auc_eval"),
    poi_reps: int = 2_000,
) -> list[dict]:
    """The reference variant against every other variant of the same task, for each score."""
    out = []
    for (preset, variant), runs in cells.items():
        ref = cells.get((preset, reference))
        if variant == reference or ref is None:
            continue
        for key in keys:
            x = [scores[r.label][key] for r in ref]
            y = [scores[r.label][key] for r in runs]
            out.append(
                {
                    "task": preset,
                    "a": reference,
                    "b": variant,
                    "score": key,
                    "poi": probability_of_improvement(x, y, reps=poi_reps, seed=seed),
                    "diff": difference_ci(x, y, reps=reps, seed=seed),
                    "ratio": ratio_ci(x, y, reps=reps, seed=seed),
                }
            )
    return out


def comparisons_markdown(rows: Sequence[dict], *, window: int) -> str:
    return md_table(
        [
            "task",
            "A",
            "B",
            "score",
            "P(A > B) [95% CI]",
            "mean A - mean B [95% CI]",
            "mean A / mean B [95% CI]",
            "A > B?",
        ],
        [
            [
                c["task"],
                display(c["a"]),
                display(c["b"]),
                SCORE_LABELS[c["score"]].format(w=window),
                fmt_ci(*c["poi"]),
                fmt_ci(*c["diff"]),
                fmt_ci(*c["ratio"]),
                verdict(c["diff"][1], c["diff"][2]),
            ]
            for c in rows
        ],
    )


def crossings_markdown(
    cells: Mapping[tuple[str, str], list[RunResult]],
    scores: Mapping[str, dict],
    refs: Mapping[str, float | None],
    *,
    window: int,
) -> str:
    """Per seed: the episode at which the moving average first exceeds the PID (or not within N)."""
    rows = []
    for (_preset, variant), runs in cells.items():
        for r in runs:
            s = scores[r.label]
            c = s.get("crossing")
            ec = s.get("eval_crossing")
            rows.append(
                [
                    display(variant),
                    r.seed,
                    s["episodes"],
                    f"episode {c}"
                    if c is not None
                    else f"not within {s['episodes']} episodes",
                    f"{ec:,.0f} steps"
                    if ec is not None
                    else f"not within {fmt(s['frames'])} steps",
                    fmt(s.get("spread")),
                    fmt(s.get("drops")),
                ]
            )
    note = (
        f"PID references: training episodes (ends at success, `train`) {fmt(refs.get('train'))}; "
        "deterministic evaluation on `baseline` (full horizon) "
        f"{fmt(refs.get('eval'))}. Moving window "
        f"{window} episodes, full windows only. Spread: std of the training episodes' "
        "normalised return "
        "over the second half of the run; drops: share of those episodes more than "
        f"{DROP_MARGIN} below "
        f"the PID's training reading."
    )
    return (
        md_table(
            [
                "buffer",
                "seed",
                "training episodes",
                "moving average first above the PID",
                "evaluation first above the PID",
                "spread (2nd half)",
                "drops (2nd half)",
            ],
            rows,
        )
        + "\n\n"
        + note
    )


TABLE1_COLUMNS = (
    ("norm_return_mean", "norm. return"),
    ("rmse_mean", "RMSE (a)"),
    ("rmse_step_mean", "RMSE (b)"),
    ("success_rate", "success"),
)
#: Table 1's optional control-quality columns (docs/design-notes.md#metrics-control-quality):
#: a block each where the runs' or the PID's ``table1.csv`` has them (older runs do not).
TABLE1_QUALITY_COLUMNS = (
    ("wrench_rate_force_max", "steady-state mean |dW| per step, largest force DoF (N)"),
    (
        "wrench_rate_moment_max",
        "steady-state mean |dW| per step, largest moment DoF (N m)",
    ),
    ("effort_force_mean", "effort: mean |W| over the force DoFs (N)"),
    ("effort_moment_mean", "effort: mean |W| over the moment DoFs (N m)"),
)


def table1_cells(
    cells_by_variant: Mapping[str, list[RunResult]], *, reps: int, seed: int
) -> dict:
    """``{variant: {scenario: {column: estimate dict}}}``: per scenario and Table-1 column, the mean
    over seeds (each seed's value is its mean over the 500 episodes) with a 95% CI. Columns a run's
    CSV lacks are left out."""
    out: dict = {}
    for variant, runs in cells_by_variant.items():
        per: dict[str, dict[str, list[float]]] = {}
        for r in runs:
            for row in r.table1():
                for col, _ in TABLE1_COLUMNS + TABLE1_QUALITY_COLUMNS:
                    if isinstance(row.get(col), float):
                        per.setdefault(row["scenario"], {}).setdefault(col, []).append(
                            row[col]
                        )
        flat = interval_estimates(
            {
                f"{sc}|{col}": vals
                for sc, cols in per.items()
                for col, vals in cols.items()
            },
            reps=reps,
            seed=seed,
        )
        out[variant] = {}
        for key, e in flat.items():
            sc, col = key.split("|")
            out[variant].setdefault(sc, {})[col] = e
    return out


def table1_markdown(
    est: Mapping[str, dict],
    pid_rows: Sequence[dict],
    *,
    reps: int,
    seed: int,
    poi_reps: int = 2_000,
    cells_by_variant: Mapping[str, list[RunResult]] | None = None,
    simulator_rows: Sequence[dict] = (),
) -> str:
    """Table 1 (final policies): normalised return and both RMSE readings per scenario,
    mean over seeds [95% CI], the fixed PID on the same episodes (and the UUV Simulator's PID
    when ``simulator_rows`` has it), the paper's numbers, the best controller here and in the
    paper; the control-quality blocks (:data:`TABLE1_QUALITY_COLUMNS`) where the tables have
    them; then BIER - CER per scenario (claim 2) and BIER - uniform where uniform ran."""
    variants = [v for v in ("bier", "cer", "uniform") if v in est] + [
        v for v in est if v not in ("bier", "cer", "uniform")
    ]
    pid = {r["scenario"]: r for r in pid_rows}
    sim = {r["scenario"]: r for r in simulator_rows}
    scenarios = [
        s for s in PAPER_TABLE1 if any(s in est[v] for v in variants) or s in pid
    ]
    blocks = [
        _table1_block(est, variants, scenarios, pid, sim, col, name)
        for col, name in TABLE1_COLUMNS
        + tuple(
            c for c in TABLE1_QUALITY_COLUMNS if _has_column(est, pid, scenarios, c[0])
        )
    ]
    for other in ("cer", "uniform"):
        # claim 2 (BIER >= CER); uniform: does prioritised replay help at all
        if (
            not cells_by_variant
            or "bier" not in cells_by_variant
            or other not in cells_by_variant
        ):
            continue
        blocks.append(
            _bier_minus_block(
                cells_by_variant,
                other,
                scenarios,
                reps=reps,
                seed=seed,
                poi_reps=poi_reps,
            )
        )
    if cells_by_variant:
        blocks.append(
            minus_pid_markdown(cells_by_variant, pid, scenarios, reps=reps, seed=seed)
        )
    blocks.append(
        "Mean over seeds of each seed's mean over the evaluation episodes (the same "
        "episodes for every "
        f"controller), 95% stratified-bootstrap CI over seeds. RMSE (a) = sqrt(mean_t e_L2^2), "
        f"(b) = mean_t e_L2 / sqrt(6). Paper: {PAPER_TABLE1_SOURCE} (its normalised return is "
        f"+- the std over episodes, not a CI)."
    )
    return "\n\n".join(blocks)


def _has_column(est, pid, scenarios, col: str) -> bool:
    """Whether a variant or the PID has ``col`` on one of ``scenarios``."""
    return any(col in cols for v in est.values() for cols in v.values()) or any(
        isinstance(pid.get(sc, {}).get(col), float) for sc in scenarios
    )


#: The column of the paper's Table-1 triple each of our columns is compared to.
_PAPER_COLUMN = {"norm_return_mean": 1, "rmse_mean": 0, "rmse_step_mean": 0}


def _table1_row(est, variants, sc, pid, sim, col, paper_idx) -> list[str]:
    """One scenario's row of a Table-1 column: each variant, the PIDs, the paper, the best."""
    row = [sc]
    means = {}
    for v in variants:
        e = est[v].get(sc, {}).get(col)
        row.append(fmt_ci(e["mean"], e["mean_lo"], e["mean_hi"]) if e else "—")
        if e:
            means[display(v)] = e["mean"]
    p = pid.get(sc, {}).get(col)
    row.append(fmt(p) if isinstance(p, float) else "—")
    if isinstance(p, float):
        means["PID"] = p
    if sim:
        q = sim.get(sc, {}).get(col)
        row.append(fmt(q) if isinstance(q, float) else "—")
        if isinstance(q, float):
            means["simulator PID"] = q
    if paper_idx is not None:
        paper = PAPER_TABLE1.get(sc, {})
        for who in ("BIER", "CER"):
            vals = paper.get(who)
            if vals is None:
                row.append("—")
            elif col == "norm_return_mean":
                row.append(f"{vals[1]:.3f} +- {vals[2]:.3f}")
            else:
                row.append(f"{vals[0]:.3f}")
    if col == "norm_return_mean":
        row.append(max(means, key=means.get) if means else "—")
        row.append(PAPER_BEST.get(sc, "BIER (of BIER, CER)"))
    return row


def _table1_block(est, variants, scenarios, pid, sim, col, name) -> str:
    """One Table-1 column (normalised return, RMSE (a) or (b)) as its own table."""
    head = (
        ["scenario"]
        + [f"{display(v)} (n={_n(est[v])})" for v in variants]
        + ["fixed PID"]
        + (["simulator PID"] if sim else [])
    )
    paper_idx = _PAPER_COLUMN.get(col)
    if paper_idx is not None:
        head += ["paper BIER", "paper CER"]
    if col == "norm_return_mean":
        head += ["best here", "best in the paper"]
    rows = [
        _table1_row(est, variants, sc, pid, sim, col, paper_idx) for sc in scenarios
    ]
    return (
        f"**{name}**"
        + (
            " (the paper's RMSE column compared to both readings)"
            if paper_idx == 0
            else ""
        )
        + "\n\n"
        + md_table(head, rows)
    )


def _bier_minus_block(
    cells_by_variant, other, scenarios, *, reps, seed, poi_reps
) -> str:
    """BIER - ``other`` per scenario: difference and probability of improvement."""
    rows = []
    for sc in scenarios:
        x = _table1_values(cells_by_variant["bier"], sc, "norm_return_mean")
        y = _table1_values(cells_by_variant[other], sc, "norm_return_mean")
        if not x or not y:
            continue
        d = difference_ci(x, y, reps=reps, seed=seed)
        rows.append(
            [
                sc,
                fmt_ci(*d),
                fmt_ci(*probability_of_improvement(x, y, reps=poi_reps, seed=seed)),
                verdict(d[1], d[2]),
            ]
        )
    o = display(other)
    why = " (claim 2: BIER >= CER everywhere)" if other == "cer" else ""
    return f"**BIER - {o}, normalised return, per scenario{why}**\n\n" + md_table(
        [
            "scenario",
            f"BIER - {o} [95% CI]",
            f"P(BIER > {o}) [95% CI]",
            f"BIER > {o}?",
        ],
        rows,
    )


def minus_pid_markdown(
    cells_by_variant: Mapping[str, list[RunResult]],
    pid: Mapping[str, dict],
    scenarios: Sequence[str],
    *,
    reps: int,
    seed: int,
) -> str:
    """Per scenario and variant, the normalised return minus the fixed PID's on the same episodes:
    mean over seeds [95% CI over seeds] and whether it lies above 0 ("beats the PID")."""
    variants = list(cells_by_variant)
    diffs = {}
    for sc in scenarios:
        p = pid.get(sc, {}).get("norm_return_mean")
        if not isinstance(p, float):
            continue
        for v in variants:
            vals = _table1_values(cells_by_variant[v], sc, "norm_return_mean")
            if vals:
                diffs[f"{sc}|{v}"] = [x - p for x in vals]
    est = interval_estimates(diffs, reps=reps, seed=seed) if diffs else {}
    rows = []
    for sc in scenarios:
        row = [sc]
        for v in variants:
            e = est.get(f"{sc}|{v}")
            if e is None:
                row.append("—")
                continue
            mark = {"holds": " (above)", "does not hold (CI below 0)": " (below)"}.get(
                verdict(e["mean_lo"], e["mean_hi"]), ""
            )
            row.append(fmt_ci(e["mean"], e["mean_lo"], e["mean_hi"]) + mark)
        rows.append(row)
    head = ["scenario"] + [f"{display(v)} - PID [95% CI]" for v in variants]
    return (
        "**Learned minus fixed PID, normalised return, per scenario** (CI over seeds; "
        '"above" / "below": '
        "the CI excludes 0)\n\n" + md_table(head, rows)
    )


def _n(est_by_scenario: Mapping[str, dict]) -> int:
    return max(
        (e["n"] for cols in est_by_scenario.values() for e in cols.values()), default=0
    )


def _table1_values(runs: Sequence[RunResult], scenario: str, col: str) -> list[float]:
    return [
        row[col]
        for r in runs
        for row in r.table1()
        if row.get("scenario") == scenario and isinstance(row.get(col), float)
    ]


def references_markdown(cells, scores) -> str:
    """Our final evaluation per MuJoCo cell next to public SAC references (at 1M steps)."""
    rows = []
    for (preset, variant), runs in cells.items():
        if runs[0].is_uuv:
            continue
        finals = [scores[r.label]["final_eval"] for r in runs]
        frames = max((scores[r.label]["frames"] or 0) for r in runs)
        refs = "; ".join(
            f"{src.split(' (')[0]} {v[preset]}"
            for src, v in SAC_REFERENCES.items()
            if preset in v
        )
        rows.append(
            [
                preset,
                display(variant),
                f"{frames:,}",
                fmt(float(np.mean(finals))),
                sac_reference_at(preset, frames),
                refs or "—",
            ]
        )
    if not rows:
        return ""
    orientation = ", ".join(
        f"{fmt(v)} at {k // 1000}k" for k, v in HOPPER_UNIFORM_ORIENTATION.items()
    )
    return md_table(
        [
            "task",
            "buffer",
            "steps",
            "final evaluation (mean over seeds)",
            "public SAC at the same steps",
            "public SAC references at 1M steps",
        ],
        rows,
    ) + (
        f"\n\nAt the same steps: {SAC_AT_STEPS_SOURCE}. "
        "At 1M steps (docs/paper.md#8-the-mujoco-ablation): "
        + "; ".join(SAC_REFERENCES)
        + ". This project's orientation run (one seed, `--preset hopper "
        "buffer.kind=uniform`, 2026-12-15): "
        f"{orientation} steps."
    )


def provenance_markdown(runs: Sequence[RunResult]) -> str:
    """Per run: seed, steps, episodes, wall time, attempts, machine and code."""
    rows = []
    for r in runs:
        m = r.meta
        commit = r.summary.get("commit") or m.get("trained_on_commit") or "?"
        start = r.summary.get("commit_at_start") or m.get("commit_at_start")
        code = commit[:10] + ("+dirty" if str(commit).endswith("+dirty") else "")
        if start and start != commit:
            code += f" (started on {str(start)[:10]})"
        rows.append(
            [
                r.label,
                r.seed,
                fmt(float(r.summary.get("frames", m.get("frames")) or 0)),
                r.summary.get("episodes", m.get("episodes", "—")),
                f"{(m.get('train_wall_s') or 0) / 60:.1f}",
                f"{(m.get('eval_wall_s') or 0) / 60:.1f}",
                m.get("train_attempts", "—"),
                m.get("cpu_model", "—"),
                code,
            ]
        )
    return md_table(
        [
            "run",
            "seed",
            "steps",
            "episodes",
            "train wall (min)",
            "eval wall (min)",
            "train attempts",
            "CPU",
            "code (commit)",
        ],
        rows,
    )
