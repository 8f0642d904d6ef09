"""The report of one study: every snippet and figure under ``docs/results/<study>/report/``."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence

from .claims import claims_markdown
from .figures import plot_curves
from .formatting import display
from .markdown import (
    cells_markdown,
    comparisons,
    comparisons_markdown,
    crossings_markdown,
    provenance_markdown,
    references_markdown,
    table1_cells,
    table1_markdown,
)
from .paper import WINDOW, paper_claim, paper_length
from .reaching import time_to_pid_markdown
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
    uuv = any(r.is_uuv for r in runs)
    stats = dict(reps=reps, seed=seed)
    written = _plot_presets(
        cells,
        out_dir,
        window=window,
        refs=refs if uuv else None,
        reps=curve_reps,
        seed=seed,
    )
    reference = REFERENCE_VARIANT.get(study, "bier")
    snippets = _score_snippets(
        cells,
        scores,
        uuv=uuv,
        reference=reference,
        window=window,
        poi_reps=poi_reps,
        **stats,
    )
    if uuv:
        snippets["crossings"] = crossings_markdown(cells, scores, refs, window=window)
        reach = time_to_pid_markdown(cells, scores)
        if reach:
            snippets["time_to_pid"] = reach
        t_studies = _table1_studies(results_root, study, table1_studies)
        snippets.update(
            _table1_snippets(
                results_root, study, runs, t_studies, pid, poi_reps=poi_reps, **stats
            )
        )
    else:
        ref_md = references_markdown(cells, scores)
        if ref_md:
            snippets["references"] = ref_md
    claims = claims_markdown(study, cells, scores, refs, poi_reps=poi_reps, **stats)
    if claims:
        snippets["claims"] = claims
    snippets["provenance"] = provenance_markdown(runs)
    for name, text in snippets.items():
        written[name] = _write(os.path.join(out_dir, f"{name}.md"), text + "\n")
    summary = summary_markdown(study, len(runs), snippets, written, reference=reference)
    written["summary"] = _write(os.path.join(out_dir, "summary.md"), summary)
    return written


def _write(path: str, text: str) -> str:
    with open(path, "w") as f:
        f.write(text)
    return path


def _plot_presets(cells, out_dir, *, window, refs, reps, seed) -> dict[str, str]:
    """The learning curves of every preset of the study, ``{curves_<preset>: path}``."""
    written: dict[str, str] = {}
    for preset in dict.fromkeys(p for p, _ in cells):
        png = plot_curves(
            cells,
            os.path.join(out_dir, f"curves_{preset}.png"),
            preset=preset,
            window=window,
            refs=refs,
            reps=reps,
            seed=seed,
            claim=_figure_claim(cells, preset),
        )
        written[f"curves_{preset}"] = png
    return written


def _figure_claim(cells, preset: str) -> str | None:
    """The paper's claim on ``preset`` and the length of this study's runs of it, for its
    figure (MuJoCo: the paper trained longer)."""
    claim = paper_claim(preset)
    if claim is None:
        return None
    frames = sorted(
        {
            int(r.summary.get("frames") or 0)
            for (p, _), runs in cells.items()
            if p == preset
            for r in runs
        }
    )
    length = "/".join(f"{f:,}" for f in frames if f)
    if preset.startswith("uuv"):
        return f"{claim}; these runs: {length} steps" if length else claim
    return f"{claim};\nthese runs: {length} steps;\n{paper_length(preset)}"


def _score_snippets(
    cells, scores, *, uuv, reference, window, reps, seed, poi_reps
) -> dict[str, str]:
    """``cells`` and (when there is more than one variant) ``comparisons``."""
    snippets = {
        "cells": cells_markdown(cells, scores, reps=reps, seed=seed, window=window)
    }
    # early: the Hopper claim "B2 alone is best early"
    keys = (
        ("final_eval", "auc_eval", "final_train", "auc_train")
        if uuv
        else ("final_eval", "late_eval", "auc_eval", "early_eval")
    )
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
    return snippets


def _table1_studies(
    results_root: str, study: str, table1_studies: Sequence[str] | None
) -> list[str]:
    """The studies whose runs make a UUV study's Table 1 (``uuv-main`` takes
    ``uuv-uniform``'s uniform runs when there are some)."""
    if table1_studies is not None:
        return list(table1_studies)
    uniform = study == "uuv-main" and load_study(results_root, "uuv-uniform")
    return [study] + (["uuv-uniform"] if uniform else [])


def _table1_snippets(
    results_root, study, runs, t_studies, pid, *, reps, seed, poi_reps
) -> dict[str, str]:
    """``table1`` (final policies) and ``table1_best`` (best periodic-evaluation ones)."""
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
    snippets = {}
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
    return snippets


#: The order of ``summary.md``'s sections.
SUMMARY_ORDER = (
    "claims",
    "table1",
    "table1_best",
    "crossings",
    "time_to_pid",
    "cells",
    "comparisons",
    "references",
    "provenance",
)


def summary_markdown(
    study: str,
    n_runs: int,
    snippets: Mapping[str, str],
    written: Mapping[str, str],
    *,
    reference: str,
) -> str:
    """``summary.md``: every snippet under its title, then the figures."""
    summary = [f"# Study `{study}`: {n_runs} finished runs", ""]
    titles = {
        "cells": "Scores per cell",
        "comparisons": f"{display(reference)} against the others",
        "crossings": "When the learned controllers first beat the fixed PID",
        "time_to_pid": "When the periodic evaluation first reaches the tuned PID",
        "table1": "Table 1 (final policies)",
        "table1_best": "Table 1 (best periodic-evaluation policies)",
        "references": "Public SAC references",
        "claims": "The paper's claims",
        "provenance": "Runs",
    }
    for name in SUMMARY_ORDER:
        if name in snippets:
            summary += [f"## {titles[name]}", "", snippets[name], ""]
    for key, png in written.items():
        if key.startswith("curves_"):
            summary += [f"![{key}]({os.path.basename(png)})", ""]
    return "\n".join(summary)
