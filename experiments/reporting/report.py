"""The report of one study: every snippet and figure under ``docs/results/<study>/report/``."""

from __future__ import annotations

import os
from collections.abc import Sequence

from .claims import claims_markdown
from .figures import plot_curves
from .markdown import (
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
from .paper import WINDOW
from .results import (
    REPORT_DIR,
    RunResult,
    group_cells,
    load_pid,
    load_study,
    pid_references,
)
from .scores import run_scores

#: The cell each study's comparisons take as reference: the B1 default when the ablation began
#: (sequences of 8 on the UUV; 16, the default it chose, on Hopper, whose ablation asks whether that
#: default holds on another task); BIER elsewhere.
REFERENCE_VARIANT = {
    "uuv-b1-ablation": "b1-seq8",
    "hopper-b1-ablation": "b1-seq16",
    # the objective pilot: every reading against the literal one
    "uuv-objective-pilot": "terminate-absolute",
}


def study_report(
    results_root: str,
    study: str,
    *,
    out_dir: str | None = None,
    reps: int = 10_000,
    poi_reps: int = 2_000,
    curve_reps: int = 2_000,
    window: int = WINDOW,
    seed: int = 0,
    pid_reference: float | None = None,
    table1_studies: Sequence[str] | None = None,
) -> dict[str, str]:
    """Writes the study's snippets and figures; returns ``{name: path}`` of every file written.

    ``reps``: bootstrap resamples of the CIs of means, IQMs, differences and ratios; ``poi_reps``:
    of the probabilities of improvement (rliable's own examples use 2,000; each costs a
    Mann-Whitney U test); ``curve_reps``: of the curves' bands.

    ``table1_studies``: for a UUV study, the studies whose runs make Table 1 (default: this study,
    plus ``uuv-uniform`` when this is ``uuv-main``).
    """
    runs = load_study(results_root, study)
    if not runs:
        raise FileNotFoundError(
            f"no finished run of study {study!r} under {results_root!r}."
        )
    out_dir = out_dir or os.path.join(results_root, study, REPORT_DIR)
    os.makedirs(out_dir, exist_ok=True)
    pid = load_pid(results_root, study)
    refs = pid_references(pid, pid_reference)
    cells = group_cells(runs)
    scores = {r.label: run_scores(r, window=window, pid=refs) for r in runs}
    written: dict[str, str] = {}
    snippets: dict[str, str] = {}

    for preset in dict.fromkeys(p for p, _ in cells):
        png = plot_curves(
            cells,
            os.path.join(out_dir, f"curves_{preset}.png"),
            preset=preset,
            window=window,
            refs=refs if any(r.is_uuv for r in runs) else None,
            reps=curve_reps,
            seed=seed,
        )
        written[f"curves_{preset}"] = png
    snippets["cells"] = cells_markdown(
        cells, scores, reps=reps, seed=seed, window=window
    )
    reference = REFERENCE_VARIANT.get(study, "bier")
    keys = (
        ("final_eval", "auc_eval", "final_train", "auc_train")
        if any(r.is_uuv for r in runs)
        else ("final_eval", "late_eval", "auc_eval", "early_eval")
    )  # early: the Hopper claim "B2 alone is best early"
    comp = comparisons(
        cells,
        scores,
        reference=reference,
        reps=reps,
        seed=seed,
        keys=keys,
        poi_reps=poi_reps,
    )
    if comp:
        snippets["comparisons"] = comparisons_markdown(comp, window=window)
    if any(r.is_uuv for r in runs):
        snippets["crossings"] = crossings_markdown(cells, scores, refs, window=window)
        t_studies = (
            list(table1_studies)
            if table1_studies is not None
            else (
                [study]
                + (
                    ["uuv-uniform"]
                    if study == "uuv-main" and load_study(results_root, "uuv-uniform")
                    else []
                )
            )
        )
        by_variant: dict[str, list[RunResult]] = {}
        for s in t_studies:
            for r in runs if s == study else load_study(results_root, s):
                if r.table1():
                    by_variant.setdefault(r.variant, []).append(r)
        best_by_variant = {
            v: [b for b in (r.best() for r in rs) if b is not None]
            for v, rs in by_variant.items()
        }
        best_by_variant = {v: rs for v, rs in best_by_variant.items() if rs}
        for name, cells_v in (("table1", by_variant), ("table1_best", best_by_variant)):
            if cells_v:
                snippets[name] = table1_markdown(
                    table1_cells(cells_v, reps=reps, seed=seed),
                    pid["table1"],
                    reps=reps,
                    seed=seed,
                    poi_reps=poi_reps,
                    cells_by_variant=cells_v,
                    simulator_rows=pid["simulator"],
                )
    else:
        ref_md = references_markdown(cells, scores)
        if ref_md:
            snippets["references"] = ref_md
    claims = claims_markdown(
        study, cells, scores, refs, reps=reps, seed=seed, poi_reps=poi_reps
    )
    if claims:
        snippets["claims"] = claims
    snippets["provenance"] = provenance_markdown(runs)
    for name, text in snippets.items():
        path = os.path.join(out_dir, f"{name}.md")
        with open(path, "w") as f:
            f.write(text + "\n")
        written[name] = path
    summary = [f"# Study `{study}`: {len(runs)} finished runs", ""]
    titles = {
        "cells": "Scores per cell",
        "comparisons": f"{display(reference)} against the others",
        "crossings": "When the learned controllers first beat the fixed PID",
        "table1": "Table 1 (final policies)",
        "table1_best": "Table 1 (best periodic-evaluation policies)",
        "references": "Public SAC references",
        "claims": "The paper's claims",
        "provenance": "Runs",
    }
    for name in (
        "claims",
        "table1",
        "table1_best",
        "crossings",
        "cells",
        "comparisons",
        "references",
        "provenance",
    ):
        if name in snippets:
            summary += [f"## {titles[name]}", "", snippets[name], ""]
    for key, png in written.items():
        if key.startswith("curves_"):
            summary += [f"![{key}]({os.path.basename(png)})", ""]
    path = os.path.join(out_dir, "summary.md")
    with open(path, "w") as f:
        f.write("\n".join(summary))
    written["summary"] = path
    return written
