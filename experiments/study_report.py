"""Every table and figure of the study, recomputed from ``docs/results/`` alone.

Reads the result folders that ``experiments/study.py`` writes (``run_meta.json``, ``summary.json``,
the CSV logs, each UUV run's ``table1.csv`` and the study's ``fixed-pid/``) and writes, per study,
Markdown snippets and PNGs under ``docs/results/<study>/report/``:

- ``curves_<preset>.png``: learning curves as the paper draws them: the moving mean of the
  training episodes over a window of 100 episodes, averaged over seeds, its 95% confidence band
  shaded (percentile bootstrap of whole seeds), the fixed PID dashed (UUV); beside it the
  periodic deterministic evaluation against steps;
- ``cells.md``: per cell (task x buffer), final and area-under-curve scores with 95% CIs over
  seeds (rliable: mean and IQM with stratified bootstrap CIs);
- ``comparisons.md``: the reference buffer (BIER; in the B1 ablations the B1 default
  when each began: ``b1-seq8`` on the UUV, ``b1-seq16`` on Hopper) against each
  other: probability of improvement (rliable), difference and ratio of means (scipy.stats.bootstrap,
  independent samples), each with its 95% CI;
- ``crossings.md`` (UUV): per seed, the episode at which the full-window moving average first
  exceeds the fixed PID, or "not within N episodes";
- ``table1.md`` (UUV, in ``uuv-main``'s report, uniform from ``uuv-uniform`` when present): Table 1
  of the final policies, mean over seeds with 95% CI, both RMSE readings, the PID on the same
  episodes, next to the paper's numbers (:data:`PAPER_TABLE1`);
- ``claims.md``: each claim of the paper this study tests, the numbers, and the mechanical
  verdict of :func:`verdict` (the CI of the effect against zero or one);
- ``time_to_pid.md`` (UUV): per seed, the steps and training episodes until the periodic
  evaluation first exceeds the tuned PID, censored seeds kept, Kaplan-Meier medians;
- ``summary.md``: all of the above in one file.

and, across the MuJoCo studies, the report ``cross-task`` (``docs/results/cross-task/report/``,
:mod:`experiments.reporting.crosstask`): per task BIER / CER with its CI against the paper's
factor, the IQM and the probability of improvement across the tasks, the steps to reach 0.8 x
CER's final return (censored seeds kept); written after the studies (or with ``--study
cross-task``).

:func:`reproduction_sections` returns the tables of ``docs/REPRODUCTION.md`` claim by claim and
:func:`assemble_reproduction` writes that file from them and prose written by hand.

The statistics are rliable's (Agarwal et al. 2021) and scipy's; with 2-5 seeds a bootstrap CI
is coarse (it cannot be wider than the range of the seeds' values), and is reported as such.

Usage::

    .venv/bin/python -m experiments.study_report      # every study under docs/results
    .venv/bin/python -m experiments.study_report --study uuv-main hopper --reps 20000
    .venv/bin/python -m experiments.study_report --study cross-task   # the cross-task report only

The code is the package ``experiments/reporting/`` (one module per concept; this script is its
command line and re-exports its public names).
"""

from __future__ import annotations

import sys

if not __package__:  # run as a file: the imports below need the package
    sys.exit(
        "run it as a module, from the repository root: python -m experiments.study_report"
    )

import argparse
import os
from collections.abc import Sequence

from experiments.reporting.claims import claims_markdown
from experiments.reporting.crosstask import (
    CROSS_TASK,
    MUJOCO_TASKS,
    REACH_FRACTION,
    cross_task_report,
)
from experiments.reporting.document import (
    CLAIMS,
    Claim,
    assemble_reproduction,
    reproduction_sections,
)
from experiments.reporting.figures import plot_curves
from experiments.reporting.markdown import (
    DISPLAY,
    SCORE_LABELS,
    TABLE1_COLUMNS,
    cells_markdown,
    comparisons,
    comparisons_markdown,
    crossings_markdown,
    display,
    provenance_markdown,
    references_markdown,
    table1_cells,
    table1_markdown,
)
from experiments.reporting.paper import (
    HOPPER_UNIFORM_ORIENTATION,
    PAPER_BEST,
    PAPER_CROSSING,
    PAPER_RATIO,
    PAPER_TABLE1,
    SAC_AT_STEPS,
    SAC_REFERENCES,
    WINDOW,
    sac_reference_at,
)
from experiments.reporting.report import REFERENCE_VARIANT, study_report
from experiments.reporting.results import (
    DEFAULT_RESULTS,
    PID_LABEL,
    REPORT_DIR,
    RunResult,
    find_studies,
    group_cells,
    load_pid,
    load_study,
    pid_references,
    read_scalar,
    read_table,
)
from experiments.reporting.scores import DROP_MARGIN, run_scores
from experiments.reporting.statistics import (
    across_tasks,
    curve_band,
    difference_ci,
    first_crossing,
    first_crossing_steps,
    interval_estimates,
    moving_average,
    probability_of_improvement,
    ratio_ci,
    verdict,
)
from experiments.reporting.survival import Reach, first_reach, km_median

__all__ = [
    "CLAIMS",
    "CROSS_TASK",
    "Claim",
    "DEFAULT_RESULTS",
    "DISPLAY",
    "DROP_MARGIN",
    "HOPPER_UNIFORM_ORIENTATION",
    "MUJOCO_TASKS",
    "PAPER_BEST",
    "PAPER_CROSSING",
    "PAPER_RATIO",
    "PAPER_TABLE1",
    "PID_LABEL",
    "REACH_FRACTION",
    "REFERENCE_VARIANT",
    "Reach",
    "REPORT_DIR",
    "RunResult",
    "SAC_AT_STEPS",
    "SAC_REFERENCES",
    "SCORE_LABELS",
    "TABLE1_COLUMNS",
    "WINDOW",
    "across_tasks",
    "assemble_reproduction",
    "cells_markdown",
    "claims_markdown",
    "comparisons",
    "comparisons_markdown",
    "cross_task_report",
    "crossings_markdown",
    "curve_band",
    "difference_ci",
    "display",
    "find_studies",
    "first_crossing",
    "first_crossing_steps",
    "first_reach",
    "group_cells",
    "interval_estimates",
    "km_median",
    "load_pid",
    "load_study",
    "moving_average",
    "pid_references",
    "plot_curves",
    "probability_of_improvement",
    "provenance_markdown",
    "ratio_ci",
    "read_scalar",
    "read_table",
    "references_markdown",
    "reproduction_sections",
    "run_scores",
    "sac_reference_at",
    "study_report",
    "table1_cells",
    "table1_markdown",
    "verdict",
]


def _report(args: argparse.Namespace, study: str) -> None:
    """One study's report (or the cross-task one), and the files it wrote."""
    if study == CROSS_TASK:
        written = cross_task_report(
            args.results, reps=args.reps, poi_reps=args.poi_reps, window=args.window
        )
    elif not load_study(args.results, study):
        # a study named before its first run lands (the reproduce lines name them)
        print(f"{study}: no finished run under {args.results}, no report")
        return
    else:
        written = study_report(
            args.results,
            study,
            reps=args.reps,
            poi_reps=args.poi_reps,
            curve_reps=args.curve_reps,
            window=args.window,
            pid_reference=args.pid_reference,
        )
    print(f"{study}: " + ", ".join(sorted(map(os.path.relpath, written.values()))))


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument(
        "--study",
        nargs="+",
        help=f"studies, or {CROSS_TASK!r} for the cross-task report (default: every study "
        f"with results, then {CROSS_TASK!r})",
    )
    p.add_argument("--results", default=DEFAULT_RESULTS)
    p.add_argument(
        "--reps", type=int, default=10_000, help="bootstrap resamples of the score CIs"
    )
    p.add_argument(
        "--poi-reps",
        type=int,
        default=2_000,
        help="bootstrap resamples of the probabilities of improvement",
    )
    p.add_argument(
        "--curve-reps",
        type=int,
        default=2_000,
        help="bootstrap resamples of the curve bands",
    )
    p.add_argument(
        "--window",
        type=int,
        default=WINDOW,
        help="moving window of the training curves (episodes)",
    )
    p.add_argument(
        "--pid-reference",
        type=float,
        default=None,
        help="UUV: the PID's value on training episodes (default: the study's "
        "fixed-pid evaluation)",
    )
    args = p.parse_args(argv)
    studies = args.study or find_studies(args.results)
    if not studies:
        print(f"no finished run under {args.results}")
        return 1
    if args.study is None:
        studies = [*studies, CROSS_TASK]
    for s in studies:
        _report(args, s)
    return 0


if __name__ == "__main__":
    sys.exit(main())
