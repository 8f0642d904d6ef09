"""BIER against CER across the paper's five MuJoCo tasks: the report ``cross-task``.

Reads the committed runs of the MuJoCo studies (:data:`MUJOCO_TASKS`: each task and the study
that holds it) and writes, under ``docs/results/cross-task/report/``:

- ``tasks.md``: per task, BIER's and CER's final evaluation (mean over seeds, rliable's
  stratified-bootstrap 95 % CI), BIER / CER with its 95 % bootstrap CI (the seeds of each
  buffer resampled on their own, ``scipy.stats.bootstrap``) and the reading against the paper's
  claim; ``task_<preset>.md``: the same as one sentence (the answer ``docs/REPRODUCTION.md``
  quotes);
- ``aggregate.md``: across the tasks, the IQM of the scores normalised by CER's mean on each
  task, and the probability of improvement P(BIER > CER) (rliable, stratified bootstrap);
- ``efficiency.md``: per seed, the steps until the periodic evaluation first exceeds
  :data:`REACH_FRACTION` of CER's mean final evaluation on the task, the seeds that never do
  kept as censored, with Kaplan-Meier medians;
- ``readme_rows.md``: one row per task for the README's table of headline results.

A task without runs is reported as missing. The runs are shorter than the paper's (every table
says how long they are).

Examples:
    >>> print(ratio_reading(0.8, 3.5, factor=2.0))
    not determinable (CI includes 1 and the paper's 2x)
    >>> print(ratio_reading(1.4, 3.5, factor=2.0))
    holds
    >>> print(ratio_reading(2.1, 5.0, factor=2.0))
    does not hold (CI above the paper's 2x)
    >>> print(ratio_reading(0.5, 1.5, factor=None))
    holds (no difference detected: CI includes 1)
    >>> print(ratio_reading(1.1, 1.6, factor=3.0))
    does not hold (CI below the paper's 3x)
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping

import numpy as np

from .formatting import display, fmt, fmt_ci, md_table
from .paper import PAPER_RATIO, WINDOW, paper_length
from .reaching import reach_markdown
from .results import DEFAULT_RESULTS, REPORT_DIR, group_cells, load_study
from .scores import run_scores
from .statistics import (
    across_tasks,
    interval_estimates,
    probability_of_improvement,
    ratio_ci,
    verdict,
)
from .survival import first_reach

#: The report's name (its folder under ``docs/results/``, and ``study_report --study``'s).
CROSS_TASK = "cross-task"
#: The paper's five MuJoCo tasks (section VI), in its order, with the study that runs each.
MUJOCO_TASKS = {
    "inverted-pendulum": "pendulums",
    "inverted-double-pendulum": "pendulums",
    "hopper": "hopper",
    "walker2d": "walker-cheetah",
    "halfcheetah": "walker-cheetah",
}
TASK_NAMES = {
    "inverted-pendulum": "InvertedPendulum",
    "inverted-double-pendulum": "InvertedDoublePendulum",
    "hopper": "Hopper",
    "walker2d": "Walker2d",
    "halfcheetah": "HalfCheetah",
}
#: Sample efficiency: the level is this fraction of CER's mean final evaluation on the task.
REACH_FRACTION = 0.8
ARMS = ("bier", "cer")


def ratio_reading(lo: float, hi: float, *, factor: float | None) -> str:
    """The reading of BIER / CER's CI against the paper's claim: "BIER about ``factor`` x CER"
    (holds when the CI lies above 1 and contains the factor), or, with ``factor=None``, "no
    difference" (holds when the CI contains 1)."""
    if lo != lo or hi != hi:
        return "not determinable (too few seeds for a CI)"
    if factor is None:
        return (
            "holds (no difference detected: CI includes 1)"
            if lo <= 1.0 <= hi
            else f"does not hold (a difference: CI {'above' if lo > 1 else 'below'} 1)"
        )
    if hi < factor:
        return f"does not hold (CI below the paper's {factor:g}x)"
    if lo > factor:
        return f"does not hold (CI above the paper's {factor:g}x)"
    if lo > 1.0:
        return "holds"
    return f"not determinable (CI includes 1 and the paper's {factor:g}x)"


def task_runs(results_root: str) -> dict[str, dict[str, list]]:
    """``{preset: {"bier": [runs], "cer": [runs]}}`` for every task of :data:`MUJOCO_TASKS`
    (empty lists where a study has no finished run of the cell)."""
    cells_of: dict[str, dict] = {}
    out = {}
    for preset, study in MUJOCO_TASKS.items():
        if study not in cells_of:
            cells_of[study] = group_cells(load_study(results_root, study))
        out[preset] = {v: cells_of[study].get((preset, v), []) for v in ARMS}
    return out


def _scores(runs, window: int) -> dict[str, dict]:
    return {r.label: run_scores(r, window=window) for r in runs}


def _frames(runs) -> str:
    frames = sorted({int(r.summary.get("frames") or 0) for r in runs} - {0})
    return "/".join(f"{f:,}" for f in frames) or "—"


def task_rows(tasks, scores, *, reps: int, seed: int) -> dict[str, dict]:
    """Per task: seeds, final evaluations (mean [CI]), BIER / CER [CI] and the reading."""
    finals = {
        (p, v): [scores[r.label]["final_eval"] for r in runs]
        for p, arms in tasks.items()
        for v, runs in arms.items()
        if runs
    }
    est = interval_estimates(
        {f"{p}|{v}": x for (p, v), x in finals.items()}, reps=reps, seed=seed
    )
    rows = {}
    for p, arms in tasks.items():
        row = {
            "study": MUJOCO_TASKS[p],
            "steps": _frames(arms["bier"] + arms["cer"]),
            "n": {v: len(arms[v]) for v in ARMS},
            "mean": {},
        }
        for v in ARMS:
            e = est.get(f"{p}|{v}")
            row["mean"][v] = (
                (e["mean"], e["mean_lo"], e["mean_hi"])
                if e and e["n"] > 1
                else (e["mean"], math.nan, math.nan)
                if e
                else None
            )
        factor = PAPER_RATIO.get(p)
        if all(row["n"].values()):
            row["ratio"] = ratio_ci(
                finals[(p, "bier")], finals[(p, "cer")], reps=reps, seed=seed
            )
            row["reading"] = ratio_reading(*row["ratio"][1:], factor=factor)
        else:
            row["ratio"] = None
            row["reading"] = (
                "not determinable (no finished run of "
                + " and ".join(display(v) for v in ARMS if not row["n"][v])
                + ")"
            )
        rows[p] = row
    return rows


def _paper(p: str) -> str:
    factor = PAPER_RATIO.get(p)
    return f"about {factor:g}x" if factor else "no difference"


def tasks_markdown(rows: Mapping[str, dict]) -> str:
    table = md_table(
        [
            "task",
            "study",
            "steps",
            "seeds (BIER / CER)",
            "BIER final evaluation [95% CI]",
            "CER final evaluation [95% CI]",
            "BIER / CER [95% CI]",
            "paper",
            "reading",
        ],
        [
            [
                TASK_NAMES[p],
                f"`{r['study']}`",
                r["steps"],
                f"{r['n']['bier']} / {r['n']['cer']}",
                *(fmt_ci(*r["mean"][v]) if r["mean"][v] else "missing" for v in ARMS),
                fmt_ci(*r["ratio"]) if r["ratio"] else "—",
                _paper(p),
                r["reading"],
            ]
            for p, r in rows.items()
        ],
    )
    return table + (
        "\n\nFinal evaluation: the last periodic deterministic evaluation (10 episodes) of each "
        "seed; means with rliable's stratified-bootstrap CI; BIER / CER: ratio of the means, "
        "percentile bootstrap with each buffer's seeds resampled on their own. Reading: the "
        "paper's factor holds when the ratio's CI lies above 1 and contains it, does not hold "
        "when the CI excludes it, and is not determinable when the CI contains both 1 and it; "
        "on the pendulums (no difference claimed) it holds when the CI contains 1. "
        "The runs are the steps listed, shorter than the paper's, which gives no step count "
        "(docs/paper.md; the presets read 100,000 steps for InvertedPendulum, 200,000 for "
        "InvertedDoublePendulum, 1M for the others)."
    )


def task_sentence(p: str, r: Mapping) -> str:
    """One task's answer, for ``docs/REPRODUCTION.md``."""
    name = TASK_NAMES[p]
    if not any(r["n"].values()):
        return (
            f"**{name} (the paper: {_paper(p)}): not determinable: no finished run** of "
            f"`{r['study']}` yet "
            "(0 BIER and 0 CER seeds)."
        )
    parts = [
        f"{display(v)} {fmt_ci(*r['mean'][v]) if r['mean'][v] else 'missing'}"
        for v in ARMS
    ]
    text = (
        f"**{name} (the paper: {_paper(p)}): {r['reading']}.** "
        f"{r['n']['bier']} BIER and {r['n']['cer']} CER "
        f"seeds of {r['steps']} steps (`{r['study']}`; {paper_length(p)}). Final "
        f"evaluation, mean over seeds [95% CI]: {', '.join(parts)}"
    )
    if r["ratio"]:
        text += f"; BIER / CER {fmt_ci(*r['ratio'])} against the paper's {_paper(p)}"
    return text + "."


#: The fewest seeds per buffer a task needs to enter the aggregate: with fewer, every task is
#: cut to them (rliable's matrices are rectangular) and a bootstrap over one seed is a point.
MIN_AGGREGATE_SEEDS = 3
#: The scores the aggregate is computed on.
AGGREGATE_KEYS = {
    "final_eval": "final evaluation",
    "late_eval": "mean of the last 3 evaluations",
}


def _normalised(used, scores, key: str) -> dict[str, np.ndarray]:
    """Per buffer the ``[runs, tasks]`` matrix of ``key`` divided by CER's mean on each task:
    the lowest seeds that every task has (rliable's matrices are rectangular)."""
    n = {v: min(len(arms[v]) for arms in used.values()) for v in ARMS}
    mats = {}
    for v in ARMS:
        cols = []
        for arms in used.values():
            norm = np.mean([scores[r.label][key] for r in arms["cer"]])
            cols.append([scores[r.label][key] / norm for r in arms[v][: n[v]]])
        mats[v] = np.asarray(cols).T
    return mats


def aggregate_markdown(tasks, scores, *, reps: int, poi_reps: int, seed: int) -> str:
    """IQM of CER-normalised scores and P(BIER > CER) across the tasks with both buffers."""
    missing = [TASK_NAMES[p] for p, arms in tasks.items() if not all(arms.values())]
    # a ratio to CER's mean needs a positive mean
    used = {
        p: arms
        for p, arms in tasks.items()
        if all(arms.values())
        and all(
            np.mean([scores[r.label][k] for r in arms["cer"]]) > 0
            for k in AGGREGATE_KEYS
        )
    }
    left_out = [
        TASK_NAMES[p]
        for p, arms in tasks.items()
        if all(arms.values()) and p not in used
    ]
    few = [
        TASK_NAMES[p]
        for p, arms in used.items()
        if min(len(arms[v]) for v in ARMS) < MIN_AGGREGATE_SEEDS
    ]
    used = {
        p: arms
        for p, arms in used.items()
        if min(len(arms[v]) for v in ARMS) >= MIN_AGGREGATE_SEEDS
    }
    if not used:
        return "No task has finished runs of both BIER and CER: no aggregate" + (
            f" (missing: {', '.join(missing)})." if missing else "."
        )
    rows = []
    for key, what in AGGREGATE_KEYS.items():
        mats = _normalised(used, scores, key)
        iqm = across_tasks(mats, reps=reps, seed=seed)
        poi = probability_of_improvement(
            mats["bier"], mats["cer"], reps=poi_reps, seed=seed
        )
        rows.append(
            [
                what,
                fmt_ci(*iqm["bier"]),
                fmt_ci(*iqm["cer"]),
                fmt_ci(*poi),
                "BIER better " + verdict(poi[1], poi[2], null=0.5),
            ]
        )
    n = {v: len(m) for v, m in mats.items()}
    table = md_table(
        [
            "score",
            "IQM, BIER [95% CI]",
            "IQM, CER [95% CI]",
            "P(BIER > CER) [95% CI]",
            "reading",
        ],
        rows,
    )
    return table + "\n\n" + _aggregate_note(list(used), n, missing + few, left_out)


def _aggregate_note(used, n, missing, left_out) -> str:
    """What the aggregate table is computed on, and how to read it."""
    return (
        f"Tasks: {', '.join(TASK_NAMES[p] for p in used)} "
        f"({n['bier']} BIER and {n['cer']} CER seeds each: the lowest seeds every task has, "
        "as rliable's score matrices are rectangular)"
        + (
            f"; missing, or under {MIN_AGGREGATE_SEEDS} seeds a buffer: {', '.join(missing)}"
            if missing
            else ""
        )
        + (
            f"; left out (CER's mean not above 0): {', '.join(left_out)}"
            if left_out
            else ""
        )
        + ". Scores normalised per task by CER's mean on it (CER's IQM is near 1 by "
        "construction; BIER's is its typical multiple of CER); IQM: the mean of the middle "
        "half of all normalised runs; P(BIER > CER): the probability that a BIER run beats a "
        "CER run of the same task, averaged over tasks (a normalisation does not change it). "
        "Stratified bootstrap over the seeds of each task (rliable). Reading: BIER is better "
        "when the CI of P(BIER > CER) lies above 0.5."
    )


def efficiency_groups(tasks, scores, *, fraction: float = REACH_FRACTION):
    """Per task with CER runs, the level (``fraction`` of CER's mean final evaluation) and per
    buffer the groups of :func:`~.reaching.reach_markdown`."""
    groups = []
    for p, arms in tasks.items():
        if not arms["cer"]:
            continue
        level = fraction * np.mean([scores[r.label]["final_eval"] for r in arms["cer"]])
        for v in ARMS:
            seeds = []
            for r in arms[v]:
                s = scores[r.label]
                reach = first_reach(s["eval_steps"], s["eval_values"], threshold=level)
                if reach is not None:
                    seeds.append((r.seed, reach, None))
            if seeds:
                groups.append((f"{TASK_NAMES[p]} (level {fmt(level)})", v, seeds))
    return groups


def efficiency_markdown(tasks, scores) -> str:
    groups = efficiency_groups(tasks, scores)
    if not groups:
        return "No task has a finished CER run: no level to reach."
    return reach_markdown(groups) + (
        f"\n\nThe level: {REACH_FRACTION:g} x CER's mean final evaluation on the task; a "
        "seed's time is the first periodic evaluation above it (every 10,000 steps; 5,000 on "
        "the pendulums), or *not within* the run's steps when none is (right-censored, kept); "
        "medians: Kaplan-Meier over all seeds (CI from the log-log band; *not reached*: the "
        "estimate never falls to one half)."
    )


def readme_rows(rows: Mapping[str, dict]) -> str:
    """The README's headline rows, one per task."""
    return md_table(
        [
            "MuJoCo task",
            "steps",
            "seeds (BIER / CER)",
            "SAC+BIER final",
            "SAC+CER final",
            "BIER / CER [95% CI]",
            "paper",
            "reading",
        ],
        [
            [
                TASK_NAMES[p],
                r["steps"],
                f"{r['n']['bier']} / {r['n']['cer']}",
                *(fmt(r["mean"][v][0]) if r["mean"][v] else "—" for v in ARMS),
                fmt_ci(*r["ratio"]) if r["ratio"] else "—",
                _paper(p),
                r["reading"],
            ]
            for p, r in rows.items()
        ],
    )


def cross_task_report(
    results_root: str = DEFAULT_RESULTS,
    *,
    out_dir: str | None = None,
    reps: int = 10_000,
    poi_reps: int = 2_000,
    window: int = WINDOW,
    seed: int = 0,
) -> dict[str, str]:
    """Writes the cross-task report (the module's docstring lists its files); returns
    ``{name: path}``."""
    out_dir = out_dir or os.path.join(results_root, CROSS_TASK, REPORT_DIR)
    os.makedirs(out_dir, exist_ok=True)
    tasks = task_runs(results_root)
    scores = _scores(
        [r for arms in tasks.values() for v in ARMS for r in arms[v]], window
    )
    rows = task_rows(tasks, scores, reps=reps, seed=seed)
    snippets = {
        "tasks": tasks_markdown(rows),
        **{f"task_{p}": task_sentence(p, r) for p, r in rows.items()},
        "aggregate": aggregate_markdown(
            tasks, scores, reps=reps, poi_reps=poi_reps, seed=seed
        ),
        "efficiency": efficiency_markdown(tasks, scores),
        "readme_rows": readme_rows(rows),
    }
    written = {}
    for name, text in snippets.items():
        path = os.path.join(out_dir, f"{name}.md")
        with open(path, "w") as f:
            f.write(text + "\n")
        written[name] = path
    summary = ["# BIER against CER across the MuJoCo tasks", ""]
    for name, title in (
        ("tasks", "Per task"),
        ("aggregate", "Across the tasks"),
        ("efficiency", "Sample efficiency"),
    ):
        summary += [f"## {title}", "", snippets[name], ""]
    path = os.path.join(out_dir, "summary.md")
    with open(path, "w") as f:
        f.write("\n".join(summary))
    written["summary"] = path
    return written
