"""``docs/REPRODUCTION.md``: per claim of the paper, hand-written prose and the generated tables."""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping

from .crosstask import CROSS_TASK, MUJOCO_TASKS, cross_task_report
from .paper import WINDOW
from .report import study_report
from .results import DEFAULT_RESULTS, REPORT_DIR, load_study


# docs/REPRODUCTION.md
@dataclasses.dataclass(frozen=True)
class Claim:
    key: str
    title: str
    paper: str
    studies: tuple[str, ...]
    snippets: tuple[str, ...]
    command: str


CLAIMS = (
    Claim(
        "uuv-training",
        "UUV training: both learned controllers beat the fixed PID, BIER about twice as fast",
        "Both learned controllers end above the fixed PID; PID+BIER first beats it "
        "after about 500 episodes, "
        "PID+CER after about 1200; BIER's spread across episodes is smaller; CER "
        "shows drops far below the PID "
        "(section V-D).",
        ("uuv-main", "uuv-uniform", "uuv-objective-main"),
        (
            "claims",
            "crossings",
            "time_to_pid",
            "cells",
            "comparisons",
            "curves_uuv-study",
        ),
        "python -m experiments.study --study uuv-main uuv-uniform uuv-objective-main "
        "--jobs 2 --git-commit",
    ),
    Claim(
        "uuv-table1",
        "UUV Table 1: the final policies on the six test scenarios",
        "BIER >= CER on every scenario; BIER best on S1, S2, S3, S6; the fixed PID "
        "best on S4 and S5 (section VII).",
        ("uuv-main", "uuv-objective-main"),
        ("table1",),
        "python -m experiments.study --study uuv-main --jobs 2 --git-commit && "
        "python -m experiments.study --study uuv-uniform uuv-objective-main --jobs 2 --git-commit",
    ),
    Claim(
        "uuv-objective",
        "UUV objective: the training return's maximum must be stabilising (readings compared)",
        '"The value of r_success was chosen in order to make sure that, for all '
        "trajectory lengths, the maximum sum "
        'of returns is obtained only by stabilising the vehicle" (section V-A, after Eq. 17).',
        ("uuv-objective-pilot", "uuv-objective-scale", "uuv-objective-k15"),
        ("cells", "comparisons", "table1", "curves_uuv-study"),
        "python -m experiments.incentives && python -m experiments.headroom && "
        "python -m experiments.study --study uuv-objective-pilot uuv-objective-scale "
        "uuv-objective-k15 --jobs 2 --git-commit",
    ),
    Claim(
        "uuv-learning",
        "UUV: a learned controller that adds to the PID it starts from",
        "PID+BIER beats the UUV Simulator's off-the-shelf PID on S1, S2, S3 and S6 and loses "
        "to it on S4 and S5 (Table 1, section VII); the policy adapts the PID's gains to the "
        "conditions (sections I and VII).",
        ("uuv-prior-main", "uuv-adaptive-main", "uuv-current-pilot"),
        ("time_to_pid", "table1", "table1_best", "comparisons", "curves_uuv-study"),
        "python -m experiments.study --study uuv-learning-pilot uuv-prior-main "
        "uuv-current-pilot uuv-adaptive-pilot uuv-adaptive-main --jobs 2 --git-commit && "
        "python -m experiments.oracle_pid && python -m experiments.current_pid && "
        "python -m experiments.box_oracle && python -m experiments.learning_pilot && "
        "python -m experiments.adaptive_pilot && "
        "python -m experiments.ship_policy --study uuv-adaptive-main --which best && "
        "python -m experiments.shipped_vs_pid && python -m experiments.ship_policy "
        "--study uuv-adaptive-pilot --name uuv-bier-smooth --only 'uuv-prior-smooth-caps-*' "
        "--smooth-bound 50 50 && python -m experiments.shipped_vs_pid --policy uuv-bier-smooth",
    ),
    Claim(
        "b1-default",
        "B1's replay rule (the ablation behind the default)",
        "B1 replays 'recent, successive transitions with the highest priority' "
        "(section IV; no formula).",
        ("uuv-b1-ablation", "hopper-b1-ablation"),
        ("cells", "comparisons", "curves_uuv-study", "curves_hopper"),
        "python -m experiments.study --study uuv-b1-ablation hopper-b1-ablation "
        "--jobs 2 --git-commit",
    ),
    Claim(
        "mujoco-pendulums",
        "MuJoCo pendulums: no difference",
        "No difference between BIER and CER on InvertedPendulum and "
        "InvertedDoublePendulum (section VI).",
        ("pendulums",),
        (
            "claims",
            "cells",
            "references",
            "curves_inverted-pendulum",
            "curves_inverted-double-pendulum",
        ),
        "python -m experiments.study --study pendulums --jobs 2 --git-commit",
    ),
    Claim(
        "mujoco-hopper",
        "Hopper: BIER about 3x CER; B1 + B2 beats each alone; B2 best early, worst overall",
        "At the end of training BIER is about 3x CER on Hopper; B1 + B2 beats B1 "
        "alone and B2 alone; B2 alone is "
        "best early but worst overall (section VI).",
        (CROSS_TASK, "hopper"),
        (
            "task_hopper",
            "claims",
            "cells",
            "comparisons",
            "references",
            "curves_hopper",
        ),
        "python -m experiments.study --study hopper --jobs 2 --git-commit",
    ),
    Claim(
        "mujoco-walker-cheetah",
        "Walker2d and HalfCheetah: BIER about 2x and 4x CER",
        "At the end of training BIER is about 2x CER on Walker2d and 4x on "
        "HalfCheetah (section VI).",
        (CROSS_TASK, "walker-cheetah"),
        (
            "task_walker2d",
            "task_halfcheetah",
            "claims",
            "cells",
            "references",
            "curves_walker2d",
            "curves_halfcheetah",
        ),
        "python -m experiments.study --study walker-cheetah --jobs 2 --git-commit",
    ),
    Claim(
        "mujoco-cross-task",
        "Across the five MuJoCo tasks: BIER against CER",
        "No difference on the pendulums; at the end of training BIER is about 3x CER on "
        "Hopper, 2x on Walker2d and 4x on HalfCheetah (section VI): BIER generalises beyond the "
        "UUV task.",
        (CROSS_TASK,),
        ("tasks", "aggregate", "efficiency"),
        "python -m experiments.study --study "
        + " ".join(dict.fromkeys(MUJOCO_TASKS.values()))
        + " --jobs 2 --git-commit",
    ),
)

#: Reports over several studies, by name: ``{name: writer(results_root, reps=, poi_reps=,
#: window=) -> {snippet: path}}``; a claim lists them among its studies.
AGGREGATE_REPORTS = {CROSS_TASK: cross_task_report}


def _report_files(
    results_root: str, study: str, *, regenerate: bool, **stats
) -> dict[str, str]:
    """``{snippet: path}`` of a study's report (or of an :data:`AGGREGATE_REPORTS` one):
    written anew when ``regenerate``, else those already under ``<study>/report/``; empty for a
    study without runs."""
    if study not in AGGREGATE_REPORTS and not load_study(results_root, study):
        return {}
    if regenerate:
        write = AGGREGATE_REPORTS.get(study)
        if write is not None:
            return write(results_root, **stats)
        return study_report(results_root, study, **stats)
    folder = os.path.join(results_root, study, REPORT_DIR)
    if not os.path.isdir(folder):
        return {}
    return {
        os.path.splitext(n)[0]: os.path.join(folder, n)
        for n in sorted(os.listdir(folder))
    }


def reproduction_sections(
    results_root: str = DEFAULT_RESULTS,
    *,
    docs_dir: str = "docs",
    reps: int = 10_000,
    poi_reps: int = 2_000,
    window: int = WINDOW,
    regenerate: bool = True,
) -> dict[str, str]:
    """``{claim key: Markdown}``: per claim, its generated tables and figures (links
    relative to ``docs_dir``), the command that reproduces it, or a line saying that its
    study has no results yet. ``regenerate=False`` reads the snippets already written
    under ``<study>/report/``."""
    done: dict[str, dict[str, str]] = {}
    out = {}
    for claim in CLAIMS:
        parts = []
        for study in claim.studies:
            if study not in done:
                done[study] = _report_files(
                    results_root,
                    study,
                    regenerate=regenerate,
                    reps=reps,
                    poi_reps=poi_reps,
                    window=window,
                )
            files = done[study]
            if not files:
                parts.append(
                    f"*Report `{study}`: not written yet (`python -m "
                    f"experiments.study_report --study {study}`).*"
                    if study in AGGREGATE_REPORTS
                    else f"*Study `{study}`: no finished run under `{results_root}` yet.*"
                )
                continue
            for name in claim.snippets:
                path = files.get(name)
                if path is None:
                    continue
                if path.endswith(".png"):
                    parts.append(
                        f"![{study} {name}]({os.path.relpath(path, docs_dir)})"
                    )
                else:
                    with open(path) as f:
                        parts.append(f"*{study}, {name}:*\n\n" + f.read().strip())
        parts.append(
            f"Reproduce: `{claim.command}`, then `python -m experiments.study_report --study "
            f"{' '.join(claim.studies)}`."
        )
        out[claim.key] = "\n\n".join(parts)
    return out


def assemble_reproduction(
    prose: Mapping[str, str],
    *,
    results_root: str = DEFAULT_RESULTS,
    out_path: str = os.path.join("docs", "REPRODUCTION.md"),
    intro: str = "",
    reps: int = 10_000,
    poi_reps: int = 2_000,
    window: int = WINDOW,
    regenerate: bool = True,
) -> str:
    """Writes ``docs/REPRODUCTION.md``: ``intro``, then per claim of :data:`CLAIMS` its
    title, the paper's statement, ``prose[claim.key]`` (the measured answer, written by
    hand), and the generated tables and figures of :func:`reproduction_sections`.
    Returns the path."""
    unknown = sorted(set(prose) - {c.key for c in CLAIMS})
    if unknown:
        raise ValueError(
            f"prose has keys that are no claim: {unknown}; claims: {[c.key for c in CLAIMS]}."
        )
    sections = reproduction_sections(
        results_root,
        docs_dir=os.path.dirname(os.path.abspath(out_path)),
        reps=reps,
        poi_reps=poi_reps,
        window=window,
        regenerate=regenerate,
    )
    lines = ["# Reproduction of the paper's claims", ""]
    if intro:
        lines += [intro.strip(), ""]
    for claim in CLAIMS:
        lines += [f"## {claim.title}", "", f"**The paper:** {claim.paper}", ""]
        if prose.get(claim.key):
            lines += [prose[claim.key].strip(), ""]
        lines += [sections[claim.key], ""]
    os.makedirs(os.path.dirname(os.path.abspath(out_path)), exist_ok=True)
    with open(out_path, "w") as f:
        f.write("\n".join(lines))
    return out_path
