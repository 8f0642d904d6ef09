"""The paper's claims a study can test, each with its numbers and the mechanical reading
of its CI."""

from __future__ import annotations

import numpy as np

from .formatting import SCORE_LABELS, display, fmt, fmt_ci, md_table
from .paper import PAPER_CROSSING, PAPER_RATIO
from .statistics import (
    difference_ci,
    interval_estimates,
    probability_of_improvement,
    ratio_ci,
    verdict,
)
from .survival import fmt_time, km_median


def _scores(cells, scores, preset, variant, key):
    return [
        scores[r.label][key]
        for r in cells.get((preset, variant), [])
        if scores[r.label][key] == scores[r.label][key]
    ]


def _uuv_claim_rows(
    preset, cells, scores, refs, *, reps, seed, poi_reps
) -> list[list[str]]:
    return (
        _uuv_beats_pid_rows(preset, cells, scores, refs, reps=reps, seed=seed)
        + _uuv_crossing_rows(preset, cells, scores, refs, reps=reps, seed=seed)
        + _uuv_eval_reach_rows(preset, cells, scores, reps=reps, seed=seed)
        + _uuv_bier_cer_rows(
            preset, cells, scores, reps=reps, seed=seed, poi_reps=poi_reps
        )
    )


def _uuv_beats_pid_rows(preset, cells, scores, refs, *, reps, seed) -> list[list[str]]:
    """Each learned controller ends above the fixed PID (evaluation, training)."""
    rows = []
    for v, ref_key, key, what in (
        ("bier", "eval", "final_eval", "final evaluation on baseline"),
        ("cer", "eval", "final_eval", "final evaluation on baseline"),
        ("bier", "train", "final_train", "last training episodes"),
        ("cer", "train", "final_train", "last training episodes"),
    ):
        ref, xs = refs.get(ref_key), _scores(cells, scores, preset, v, key)
        if ref is None or not xs:
            continue
        e = interval_estimates({"d": [x - ref for x in xs]}, reps=reps, seed=seed)["d"]
        rows.append(
            [
                f"{display(v)} ends above the fixed PID ({what})",
                f"{display(v)} - PID {fmt_ci(e['mean'], e['mean_lo'], e['mean_hi'])} "
                f"(PID {fmt(ref)}, n={e['n']})",
                verdict(e["mean_lo"], e["mean_hi"])
                if e["n"] > 1
                else "not determinable (one seed)",
            ]
        )
    return rows


def _uuv_crossing_rows(preset, cells, scores, refs, *, reps, seed) -> list[list[str]]:
    """When each first beats the PID, and BIER twice as fast as CER."""
    rows = []
    crossed_all = {}
    for v in ("bier", "cer"):
        runs = cells.get((preset, v), [])
        if not runs or refs.get("train") is None:
            continue
        got = [scores[r.label].get("crossing") for r in runs]
        n_eps = min(scores[r.label]["episodes"] for r in runs)
        crossed = [c for c in got if c is not None]
        if len(crossed) == len(got):
            crossed_all[v] = crossed
            read = "crossed on every seed"
        elif crossed:
            read = "partly (some seeds crossed)"
        elif n_eps < PAPER_CROSSING[v]:
            read = (
                "not determinable at this scale (no seed crossed; runs of "
                f"{n_eps} episodes < {PAPER_CROSSING[v]})"
            )
        else:
            read = f"does not hold (no seed crossed within {n_eps} episodes)"
        rows.append(
            [
                f"{display(v)} first beats the fixed PID after about {PAPER_CROSSING[v]} episodes",
                f"{len(crossed)} of {len(got)} seeds crossed"
                + (f" (episodes {', '.join(map(str, crossed))})" if crossed else "")
                + f"; runs of >= {n_eps} episodes",
                read,
            ]
        )
    if len(crossed_all) == 2:
        r = ratio_ci(crossed_all["cer"], crossed_all["bier"], reps=reps, seed=seed)
        rows.append(
            [
                "BIER reaches the PID about twice as fast as CER (1200 / 500 episodes)",
                f"CER / BIER episodes to cross {fmt_ci(*r)}",
                "BIER faster " + verdict(r[1], r[2], null=1.0),
            ]
        )
    else:
        rows.append(
            [
                "BIER reaches the PID about twice as fast as CER (1200 / 500 episodes)",
                "not every seed of both crossed",
                "not determinable at this scale",
            ]
        )
    return rows


def _uuv_eval_reach_rows(preset, cells, scores, *, reps, seed) -> list[list[str]]:
    """BIER twice as fast on the periodic evaluation: the training episodes until each seed's
    evaluation first exceeds the tuned PID on baseline, censored seeds kept (Kaplan-Meier)."""
    reach = {}
    for v in ("bier", "cer"):
        got = [scores[r.label].get("eval_reach_episodes") for r in cells[(preset, v)]]
        if not got or any(g is None for g in got):
            return []
        reach[v] = got
    claim = (
        "BIER's periodic evaluation reaches the tuned PID about twice as fast as CER's "
        "(the paper: 500 / 1200 episodes)"
    )
    med = {
        v: km_median([g.time for g in got], [g.reached for g in got])
        for v, got in reach.items()
    }
    measured = "; ".join(
        f"{display(v)} {sum(g.reached for g in got)} of {len(got)} seeds, Kaplan-Meier "
        f"median {fmt_time(med[v][0])} episodes [{fmt_time(med[v][1])}, "
        f"{fmt_time(med[v][2])}]"
        for v, got in reach.items()
    )
    if all(g.reached for got in reach.values() for g in got):
        r = ratio_ci(
            [g.time for g in reach["cer"]],
            [g.time for g in reach["bier"]],
            reps=reps,
            seed=seed,
        )
        measured += f"; CER / BIER episodes {fmt_ci(*r)}"
        read = "BIER faster " + verdict(r[1], r[2], null=1.0)
    elif med["bier"][2] < med["cer"][1]:
        read = "BIER faster holds (the medians' CIs do not overlap)"
    elif med["cer"][2] < med["bier"][1]:
        read = "BIER faster does not hold (CER faster: the medians' CIs do not overlap)"
    else:
        read = "not determinable (the medians' CIs overlap)"
    return [[claim, measured, read]]


def _uuv_bier_cer_rows(
    preset, cells, scores, *, reps, seed, poi_reps
) -> list[list[str]]:
    """BIER's spread and drops against CER's, and BIER above CER at the end."""
    rows = []
    for key, claim in (
        ("spread", "BIER's spread across episodes is smaller than CER's"),
        ("drops", "CER drops far below the PID more often than BIER"),
    ):
        x, y = (
            _scores(cells, scores, preset, "bier", key),
            _scores(cells, scores, preset, "cer", key),
        )
        if x and y:
            # CER - BIER: > 0 when the claim holds
            d = difference_ci(y, x, reps=reps, seed=seed)
            poi = probability_of_improvement(
                [-a for a in x], [-b for b in y], reps=poi_reps, seed=seed
            )
            rows.append(
                [
                    claim,
                    f"CER - BIER {fmt_ci(*d)}; P(BIER < CER) {fmt_ci(*poi)}",
                    verdict(d[1], d[2]),
                ]
            )
    x, y = (
        _scores(cells, scores, preset, "bier", "final_eval"),
        _scores(cells, scores, preset, "cer", "final_eval"),
    )
    if x and y:
        d = difference_ci(x, y, reps=reps, seed=seed)
        rows.append(
            [
                "BIER ends above CER (final evaluation)",
                f"BIER - CER {fmt_ci(*d)}",
                verdict(d[1], d[2]),
            ]
        )
    return rows


_RATIO_LABELS = {"late_eval": "mean of the last 3 evaluations"}


def _bier_cer_row(preset, cells, scores, key, *, reps, seed) -> list[str]:
    """One BIER-against-CER row of a MuJoCo task: the ratio of means against the paper's factor
    where the paper gives one (:data:`PAPER_RATIO`), else the difference against "no
    difference" (the pendulums)."""
    x = _scores(cells, scores, preset, "bier", key)
    y = _scores(cells, scores, preset, "cer", key)
    if preset in PAPER_RATIO:
        what = _RATIO_LABELS.get(key, SCORE_LABELS[key])
        r = ratio_ci(x, y, reps=reps, seed=seed)
        where = (
            "no CI to hold the paper's factor against"
            if r[1] != r[1]
            else "the paper's factor "
            f"{'inside' if r[1] <= PAPER_RATIO[preset] <= r[2] else 'outside'} the CI"
        )
        return [
            f"{preset}: at the end of training BIER is about {PAPER_RATIO[preset]:g}x CER",
            f"BIER / CER, {what}, {fmt_ci(*r)} (n = {len(x)} / {len(y)}); {where}",
            "BIER > CER " + verdict(r[1], r[2], null=1.0),
        ]
    d = difference_ci(x, y, reps=reps, seed=seed)
    read = (
        "not determinable (too few seeds)"
        if d[1] != d[1]
        else "no difference detected (CI includes 0)"
        if d[1] <= 0 <= d[2]
        else "a difference (CI excludes 0)"
    )
    return [
        f"{preset}: no difference between BIER and CER ({SCORE_LABELS[key]})",
        f"BIER - CER {fmt_ci(*d)} (n = {len(x)} / {len(y)})",
        read,
    ]


def _mujoco_claim_rows(preset, cells, scores, *, reps, seed) -> list[list[str]]:
    rows = []
    x, y = (
        _scores(cells, scores, preset, "bier", "final_eval"),
        _scores(cells, scores, preset, "cer", "final_eval"),
    )
    if x and y:
        rows += [
            _bier_cer_row(preset, cells, scores, key, reps=reps, seed=seed)
            for key in (
                # the last evaluation, and the mean of the last three (one point of 10
                # episodes is noisy); without a paper's factor (the pendulums), the AUC
                ("final_eval", "late_eval")
                if preset in PAPER_RATIO
                else ("final_eval", "auc_eval")
            )
        ]
    if preset == "hopper" and all((preset, v) in cells for v in ("bier", "b1", "b2")):
        for other, key in (
            ("b1", "final_eval"),
            ("b1", "late_eval"),
            ("b2", "final_eval"),
            ("b2", "late_eval"),
        ):
            d = difference_ci(
                _scores(cells, scores, preset, "bier", key),
                _scores(cells, scores, preset, other, key),
                reps=reps,
                seed=seed,
            )
            what = "final" if key == "final_eval" else "last 3 evaluations"
            rows.append(
                [
                    f"hopper: B1 + B2 (BIER) beats {display(other)}",
                    f"BIER - {display(other)} {what} {fmt_ci(*d)}",
                    verdict(d[1], d[2]),
                ]
            )
        order = {}
        for key in ("early_eval", "auc_eval"):
            means = {
                v: float(np.mean(_scores(cells, scores, preset, v, key)))
                for (p, v) in cells
                if p == preset and _scores(cells, scores, preset, v, key)
            }
            order[key] = (sorted(means, key=means.get, reverse=True), means)
        (early, em), (overall, om) = order["early_eval"], order["auc_eval"]
        holds = early[:1] == ["b2"] and overall[-1:] == ["b2"]
        rows.append(
            [
                "hopper: B2 alone is best early but worst overall",
                "early (first third of the evaluations after the random warm-up): "
                + ", ".join(f"{display(v)} {fmt(em[v])}" for v in early)
                + "; overall (evaluation AUC): "
                + ", ".join(f"{display(v)} {fmt(om[v])}" for v in overall),
                ("holds" if holds else "does not hold")
                + " on the means over seeds (CIs: comparisons)",
            ]
        )
    return rows


def claims_markdown(
    study: str, cells, scores, refs=None, *, reps: int, seed: int, poi_reps: int = 2_000
) -> str:
    """The paper's claims this study can test, with numbers and :func:`verdict`'s reading."""
    rows = []
    for preset in dict.fromkeys(p for p, _ in cells):
        runs = next(iter(v for (p, _), v in cells.items() if p == preset))
        if runs[0].is_uuv:
            if (preset, "bier") in cells and (preset, "cer") in cells:
                rows += _uuv_claim_rows(
                    preset,
                    cells,
                    scores,
                    refs or {},
                    reps=reps,
                    seed=seed,
                    poi_reps=poi_reps,
                )
        else:
            rows += _mujoco_claim_rows(preset, cells, scores, reps=reps, seed=seed)
    if not rows:
        return ""
    return md_table(["claim (paper)", f"measured here ({study})", "reading"], rows) + (
        "\n\nReading of an effect: *holds* when its 95% CI over seeds lies above 0 (a "
        "ratio: above 1), "
        "*does not hold* when below, *not determinable* when it includes it."
    )
