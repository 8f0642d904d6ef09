"""The tables of time to reach a level: per seed (the runs that never reach it as "not within
N"), and per buffer the Kaplan-Meier median with its 95 % CI (:mod:`.survival`).

Examples:
    >>> rows = [("hopper", "bier", [(0, Reach(20000.0, True), None),
    ...                             (1, Reach(1e5, False), None)])]
    >>> cells = reach_markdown(rows).splitlines()[2].split(" | ")
    >>> cells[2:4]
    ['1 of 2', 'seed 0: 20,000; seed 1: not within 100,000 steps']
    >>> cells[4]
    '20,000 [20,000, not reached] |'
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from .formatting import display, md_table
from .survival import Reach, fmt_time, km_median

#: One group of a table: task, buffer, and per seed its steps to the level and (optional) the
#: training episodes finished by then.
Group = tuple[str, str, Sequence[tuple[int, Reach, Reach | None]]]


def _median_text(reaches: Sequence[Reach]) -> str:
    m, lo, hi = km_median([r.time for r in reaches], [r.reached for r in reaches])
    return f"{fmt_time(m)} [{fmt_time(lo)}, {fmt_time(hi)}]"


def reach_markdown(groups: Sequence[Group]) -> str:
    """Per task and buffer: how many seeds reached the level, each seed's steps (and episodes),
    and the Kaplan-Meier median steps (and episodes) with 95 % CIs."""
    episodes = any(e is not None for _, _, seeds in groups for _, _, e in seeds)
    head = [
        "task",
        "buffer",
        "reached",
        "per seed: steps" + (" (episodes)" if episodes else ""),
    ]
    head += ["median steps, Kaplan-Meier [95% CI]"]
    if episodes:
        head += ["median episodes, Kaplan-Meier [95% CI]"]
    rows = []
    for task, variant, seeds in groups:
        if not seeds:
            continue
        per_seed = "; ".join(
            f"seed {s}: {st.text()}"
            + (f" ({ep.text('episodes')})" if ep is not None else "")
            for s, st, ep in seeds
        )
        row = [
            task,
            display(variant),
            f"{sum(st.reached for _, st, _ in seeds)} of {len(seeds)}",
            per_seed,
            _median_text([st for _, st, _ in seeds]),
        ]
        if episodes:
            eps = [ep for _, _, ep in seeds if ep is not None]
            row.append(_median_text(eps) if len(eps) == len(seeds) else "—")
        rows.append(row)
    return md_table(head, rows)


def time_to_pid_markdown(cells: Mapping, scores: Mapping[str, dict]) -> str:
    """UUV: per cell, the steps and training episodes until each seed's periodic evaluation first
    exceeds the tuned PID on baseline (``eval_reach``), censored seeds as "not within N"; empty
    when no run has the PID's reference."""
    groups = []
    for (preset, variant), runs in cells.items():
        seeds = [
            (
                r.seed,
                scores[r.label]["eval_reach"],
                scores[r.label].get("eval_reach_episodes"),
            )
            for r in runs
            if scores[r.label].get("eval_reach") is not None
        ]
        if seeds:
            groups.append((preset, variant, seeds))
    if not groups:
        return ""
    return reach_markdown(groups) + (
        "\n\nThe first periodic evaluation (deterministic, full horizon, `baseline`) above the "
        "tuned PID's score on Table 1's `baseline` episodes; episodes: the training episodes "
        "finished by then (the vehicles' episodes still running are not counted). A seed that "
        "never gets there is kept as *not within* its run's length (right-censored), and the "
        "medians are Kaplan-Meier estimates over all seeds (`scipy.stats.ecdf`; CI from the "
        "log-log band; *not reached*: the estimate never falls to one half). The evaluations are "
        "a grid of points: a time is the first point above the level, not the step it was "
        "crossed at; under residual poles the untrained policy is the PID itself, so a first "
        "point above it is a start at the PID's level, not learning past it."
    )
