"""The cross-task statistics (ratio CI, time to reach a level with censoring, Kaplan-Meier
medians, IQM and probability of improvement across tasks) against naive references on
synthetic data, and the cross-task report on a synthetic results tree."""

import math
import os
from fractions import Fraction

import numpy as np
import pytest
from scipy import stats

from experiments import study_report as rep
from experiments.reporting.scores import run_scores
from tests.experiments.test_study_report import _csv, _run

Z = stats.norm.ppf(0.975)


# ------------------------------------------------------------------------ naive references
def naive_ratio_ci(x, y, *, reps, rng):
    """Percentile bootstrap of mean(x) / mean(y), each group's seeds resampled on their own."""
    x, y = np.asarray(x), np.asarray(y)
    ratios = [
        rng.choice(x, len(x)).mean() / rng.choice(y, len(y)).mean() for _ in range(reps)
    ]
    return np.percentile(ratios, [2.5, 97.5])


def naive_first_reach(steps, values, threshold):
    for s, v in zip(steps, values, strict=True):
        if v > threshold:
            return s, True
    return steps[-1], False


def naive_km(times, reached):
    """Product-limit estimate (exact fractions) with Greenwood's sum and the log-log band, by a
    loop."""
    times, reached = np.asarray(times, float), np.asarray(reached, bool)
    out, s, greenwood = [], Fraction(1), 0.0
    for t in np.unique(times):
        at_risk = int(np.sum(times >= t))
        d = int(np.sum((times == t) & reached))
        if d:
            s *= 1 - Fraction(d, at_risk)
            greenwood += d / (at_risk * (at_risk - d)) if at_risk > d else math.inf
        if 0 < s < 1 and math.isfinite(greenwood):
            se = math.sqrt(greenwood) / abs(math.log(s))
            lo, hi = float(s) ** math.exp(Z * se), float(s) ** math.exp(-Z * se)
        else:
            lo = hi = float(s)
        out.append((t, s, lo, hi))
    return out


def naive_km_median(times, reached):
    def first(col):
        return next(
            (row[0] for row in naive_km(times, reached) if row[col] <= 0.5), math.inf
        )

    return first(1), first(2), first(3)


def naive_iqm(matrix):
    v = np.sort(np.ravel(matrix))
    q = len(v) // 4
    return v[q : len(v) - q].mean()


def naive_poi(x, y):
    """Average over tasks (columns) of P(X > Y) + P(X = Y) / 2 over all pairs of runs."""
    x, y = np.asarray(x), np.asarray(y)
    return np.mean(
        [
            np.mean([(a > b) + 0.5 * (a == b) for a in x[:, t] for b in y[:, t]])
            for t in range(x.shape[1])
        ]
    )


# ------------------------------------------------------------------------ the statistics
def test_the_ratio_ci_is_the_naive_two_group_bootstrap():
    rng = np.random.default_rng(3)
    x, y = rng.normal(300, 60, 5), rng.normal(100, 25, 5)
    p, lo, hi = rep.ratio_ci(x, y, reps=20_000, seed=1)
    assert p == pytest.approx(x.mean() / y.mean(), rel=1e-12)
    nlo, nhi = naive_ratio_ci(x, y, reps=20_000, rng=np.random.default_rng(7))
    # two Monte Carlo estimates of the same percentiles: within 3 % of the interval's width
    assert lo == pytest.approx(nlo, abs=0.03 * (nhi - nlo))
    assert hi == pytest.approx(nhi, abs=0.03 * (nhi - nlo))
    assert lo < p < hi


@pytest.mark.parametrize("seed", range(5))
def test_first_reach_is_the_first_point_above_or_censored_at_the_end(seed):
    rng = np.random.default_rng(seed)
    steps = list(range(10_000, 110_000, 10_000))
    values = np.cumsum(rng.normal(50, 100, len(steps))).tolist()
    for threshold in (-1e9, 0.0, 200.0, 400.0, 1e9):
        reach = rep.first_reach(steps, values, threshold=threshold)
        assert (reach.time, reach.reached) == naive_first_reach(
            steps, values, threshold
        )
    never = rep.first_reach(steps, values, threshold=1e9)
    assert never == rep.Reach(100_000.0, False)
    assert never.text() == "not within 100,000 steps"
    assert rep.first_reach([], [], threshold=0.0) is None


def test_km_median_on_a_hand_computed_example():
    # events at 3, 5, 5, 8; censored at 6 and 10: S = 5/6 after 3, 5/6 x 3/5 = 1/2 after 5,
    # 1/2 x 1/2 = 1/4 after 8. Median: 5 (S first <= 1/2). Log-log band: at 3,
    # se = sqrt(1/30) / |ln(5/6)| = 1.0014, lower S = (5/6)^exp(1.96 se) = 0.273 <= 1/2, so the
    # CI starts at 3; the upper band ends at 0.25^exp(-1.96 x 0.589) = 0.646 > 1/2: no end.
    assert rep.km_median([3, 5, 5, 8, 6, 10], [1, 1, 1, 1, 0, 0]) == (
        5.0,
        3.0,
        math.inf,
    )
    # no censoring: the empirical median (first time with S <= 1/2)
    assert rep.km_median([4, 1, 3, 2], [1, 1, 1, 1])[0] == 2.0
    # nothing reached: nothing to estimate
    assert rep.km_median([5, 5], [0, 0]) == (math.inf, math.inf, math.inf)
    with pytest.raises(ValueError, match="times and reached"):
        rep.km_median([], [])


@pytest.mark.parametrize("seed", range(6))
def test_km_median_and_its_ci_against_a_naive_product_limit(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(5, 30))
    event = rng.exponential(50, n).round()
    follow = rng.uniform(20, 150, n).round()
    times, reached = np.minimum(event, follow), event <= follow
    assert rep.km_median(times, reached) == pytest.approx(
        naive_km_median(times, reached)
    )


def test_iqm_across_tasks_against_a_naive_stratified_bootstrap():
    rng = np.random.default_rng(0)
    m = rng.normal(1.0, 0.3, (8, 3)) + np.array([0.0, 0.5, 1.0])
    p, lo, hi = rep.across_tasks({"x": m}, reps=5_000, seed=0)["x"]
    assert p == pytest.approx(naive_iqm(m), rel=1e-12)
    boot_rng = np.random.default_rng(1)
    boots = [
        naive_iqm(
            np.stack(
                [m[boot_rng.integers(0, 8, 8), t] for t in range(3)], axis=1
            )  # the runs of each task resampled on their own
        )
        for _ in range(5_000)
    ]
    nlo, nhi = np.percentile(boots, [2.5, 97.5])
    assert lo == pytest.approx(nlo, abs=0.05 * (nhi - nlo))
    assert hi == pytest.approx(nhi, abs=0.05 * (nhi - nlo))
    with pytest.raises(ValueError, match="runs, tasks"):
        rep.across_tasks({"x": np.zeros(3)})


def test_probability_of_improvement_across_tasks_against_a_naive_count():
    rng = np.random.default_rng(2)
    x, y = rng.normal(1.2, 0.3, (5, 4)), rng.normal(1.0, 0.3, (4, 4))
    x[0, 0] = y[0, 0]  # a tie counts one half
    p, lo, hi = rep.probability_of_improvement(x, y, reps=500, seed=0)
    assert p == pytest.approx(naive_poi(x, y), abs=1e-12)
    assert lo <= p <= hi
    # toy cases: every run better on every task, and the same runs
    assert rep.probability_of_improvement(y + 10, y, reps=50)[0] == 1.0
    assert rep.probability_of_improvement(y, y, reps=50)[0] == 0.5
    with pytest.raises(ValueError, match="same tasks"):
        rep.probability_of_improvement(x, y[:, :2])


# ------------------------------------------------------------------------ the UUV time to the PID
def test_the_uuv_time_to_pid_counts_the_episodes_finished_by_then(tmp_path):
    root = str(tmp_path)
    _run(
        root,
        "s",
        "uuv-bier-seed0",
        preset="uuv-study",
        variant="bier",
        seed=0,
        train=[0.5] * 30,
        evals=[(1000, 0.7), (2000, 0.95), (3000, 0.96)],
    )
    d = os.path.join(root, "s", "uuv-bier-seed0", "logs", "scalars", "episode")
    lengths = [300 + 10 * i for i in range(30)]
    _csv(os.path.join(d, "length.csv"), enumerate(lengths, start=1))
    (run,) = rep.load_study(root, "s")
    s = run_scores(run, pid={"eval": 0.9})
    # evaluation above 0.9 first at 2,000 steps; episodes whose cumulative length <= 2,000
    done = sum(np.cumsum(lengths) <= 2000)
    assert s["eval_reach"] == rep.Reach(2000.0, True)
    assert s["eval_reach_episodes"] == rep.Reach(float(done), True) and done == 6
    never = run_scores(run, pid={"eval": 0.99})
    assert never["eval_reach"] == rep.Reach(3000.0, False)
    assert never["eval_reach_episodes"] == rep.Reach(30.0, False)  # all its episodes


def _uuv_tree(root):
    # BIER reaches the PID (0.9) at the 2nd evaluation on seeds 0-3, at the 3rd on seed 4; CER
    # at the 4th on seeds 0-1, never on 2-4
    for v, hits in (("bier", [2, 2, 2, 2, 3]), ("cer", [4, 4, None, None, None])):
        for seed, hit in enumerate(hits):
            evals = [
                (1000 * (i + 1), 0.95 if hit is not None and i + 1 >= hit else 0.8)
                for i in range(5)
            ]
            label = f"uuv-{v}-seed{seed}"
            _run(
                root,
                "uuv-prior-main",
                label,
                preset="uuv-study",
                variant=v,
                seed=seed,
                train=[0.5] * 50,
                evals=evals,
            )
            d = os.path.join(root, "uuv-prior-main", label, "logs/scalars/episode")
            _csv(os.path.join(d, "length.csv"), [(i + 1, 100) for i in range(50)])
    pid = os.path.join(root, "uuv-prior-main", "fixed-pid")
    os.makedirs(pid)
    with open(os.path.join(pid, "table1.csv"), "w") as f:
        f.write("controller,scenario,horizon,episodes,norm_return_mean\n")
        f.write("PID,baseline,full,500,0.9\n")


def test_the_uuv_report_has_the_time_to_pid_with_kaplan_meier_medians(tmp_path):
    root = str(tmp_path)
    _uuv_tree(root)
    written = rep.study_report(
        root, "uuv-prior-main", reps=100, poi_reps=50, curve_reps=50
    )
    table = open(written["time_to_pid"]).read()
    # BIER: 2,000 steps (20 episodes of 100 steps) on 4 seeds, 3,000 (30) on one: S = 1/5
    # after 2,000, so the median is 2,000; the upper band at 2,000 is 0.2^exp(-1.96 x 0.556)
    # = 0.58 > 1/2, and 0 after 3,000: CI [2,000, 3,000]
    bier = next(line for line in table.splitlines() if "| BIER |" in line)
    assert "| uuv-study | BIER | 5 of 5 | seed 0: 2,000 (20);" in bier
    assert bier.endswith("| 2,000 [2,000, 3,000] | 20 [20, 30] |")
    # CER: 2 of 5 reached (S = 3/5 after 4,000): the median is not reached; the lower band at
    # 4,000 is 0.6^exp(1.96 x 0.714) = 0.13 <= 1/2
    cer = next(line for line in table.splitlines() if "| CER |" in line)
    assert (
        "| 2 of 5 |" in cer
        and "seed 4: not within 5,000 steps (not within 50 episodes)" in cer
    )
    assert cer.endswith(
        "| not reached [4,000, not reached] | not reached [40, not reached] |"
    )
    claims = open(written["claims"]).read()
    row = next(
        line for line in claims.splitlines() if "periodic evaluation reaches" in line
    )
    assert "BIER 5 of 5 seeds, Kaplan-Meier median 20 episodes [20, 30]" in row
    assert (
        "CER 2 of 5 seeds, Kaplan-Meier median not reached episodes [40, not reached]"
        in row
    )
    # BIER's CI ends (30 episodes) before CER's begins (40)
    assert row.endswith("| BIER faster holds (the medians' CIs do not overlap) |")


# ------------------------------------------------------------------------ the cross-task report
def _mujoco_tree(root, *, walker_seeds=5):
    """Walker2d: BIER 2x CER at the end, 5 seeds (one CER seed never reaches 0.8 x CER's mean);
    HalfCheetah and the pendulums: no run; Hopper: 3 seeds, BIER = CER."""
    for seed in range(walker_seeds):
        for v, final in (("bier", 2000.0), ("cer", 1000.0)):
            rise = 1.0 if v == "bier" else 0.5
            evals = [
                (10_000 * (i + 1), min(final, 2000.0 * rise * (i + 1) / 10) + 10 * seed)
                for i in range(10)
            ]
            if v == "cer" and seed == 0:
                evals = [(s, 500.0) for s, _ in evals]
            _run(
                root,
                "walker-cheetah",
                f"walker2d-{v}-seed{seed}",
                preset="walker2d",
                variant=v,
                seed=seed,
                train=list(np.linspace(0, final, 120)),
                evals=evals,
            )
    for seed in range(3):
        for v in ("bier", "cer"):
            _run(
                root,
                "hopper",
                f"hopper-{v}-seed{seed}",
                preset="hopper",
                variant=v,
                seed=seed,
                train=[10.0] * 120,
                evals=[(10_000 * (i + 1), 100.0 * (i + 1) + seed) for i in range(10)],
            )


def test_the_cross_task_report_answers_each_task_and_reports_the_missing(tmp_path):
    root = str(tmp_path)
    _mujoco_tree(root)
    written = rep.cross_task_report(root, reps=1000, poi_reps=200)
    tasks = open(written["tasks"]).read()
    walker = next(line for line in tasks.splitlines() if line.startswith("| Walker2d"))
    # CER final: 500 (seed 0) and 1,000 + 10 s (seeds 1-4): mean 920; BIER 2,000 + 10 s: 2,020
    ratio = 2020.0 / 920.0
    assert "| 5 / 5 | 2,020 [" in walker and f"| {ratio:.3f} [" in walker
    assert "| about 2x |" in walker
    for name in ("HalfCheetah", "InvertedPendulum", "InvertedDoublePendulum"):
        row = next(
            line for line in tasks.splitlines() if line.startswith(f"| {name} |")
        )
        assert "| 0 / 0 | missing | missing | — |" in row
        assert "not determinable (no finished run of BIER and CER)" in row
    sentence = open(written["task_walker2d"]).read()
    assert sentence.startswith("**Walker2d (the paper: about 2x): ")
    assert "5 BIER and 5 CER seeds of 100,000 steps" in sentence
    assert "the paper trained longer" in sentence
    assert "no finished run" in open(written["task_halfcheetah"]).read()
    aggregate = open(written["aggregate"]).read()
    assert "Tasks: Hopper, Walker2d (3 BIER and 3 CER seeds each" in aggregate
    assert (
        "missing, or under 3 seeds a buffer: InvertedPendulum, InvertedDoublePendulum, "
        "HalfCheetah" in aggregate
    )
    efficiency = open(written["efficiency"]).read()
    # Walker2d's level: 0.8 x 920 = 736; CER seed 0 (500 throughout) never reaches it
    assert "| Walker2d (level 736.0) | CER | 4 of 5 |" in efficiency
    assert "seed 0: not within 100,000 steps" in efficiency
    # BIER is above 736 first at 40,000 steps (800 + 10 s), every seed
    assert "| Walker2d (level 736.0) | BIER | 5 of 5 |" in efficiency
    assert "| 40,000 [40,000, 40,000] |" in efficiency
    readme = open(written["readme_rows"]).read()
    assert len(readme.strip().splitlines()) == 7  # head, separator, one row per task


def test_the_cross_task_aggregate_matches_rliable_by_hand(tmp_path):
    root = str(tmp_path)
    _mujoco_tree(root)
    from experiments.reporting import crosstask

    tasks = crosstask.task_runs(root)
    scores = {
        r.label: run_scores(r) for arms in tasks.values() for v in arms for r in arms[v]
    }
    text = crosstask.aggregate_markdown(tasks, scores, reps=500, poi_reps=200, seed=0)
    final = next(
        line for line in text.splitlines() if line.startswith("| final evaluation")
    )
    # by hand: the first 3 seeds of Hopper and Walker2d, each divided by CER's mean on its task
    cols = {}
    for p in ("hopper", "walker2d"):
        cer = np.mean([scores[r.label]["final_eval"] for r in tasks[p]["cer"]])
        cols[p] = {
            v: [scores[r.label]["final_eval"] / cer for r in tasks[p][v][:3]]
            for v in ("bier", "cer")
        }
    bier = np.array([cols[p]["bier"] for p in cols]).T
    cer = np.array([cols[p]["cer"] for p in cols]).T
    assert final.startswith(f"| final evaluation | {naive_iqm(bier):.3f} [")
    assert f"| {naive_poi(bier, cer):.3f} [" in final


def test_reproduction_has_the_cross_task_section_with_and_without_runs(tmp_path):
    empty = str(tmp_path / "empty")
    os.makedirs(empty)
    docs = tmp_path / "docs"
    text = open(
        rep.assemble_reproduction(
            {}, results_root=empty, out_path=str(docs / "R0.md"), reps=50, poi_reps=20
        )
    ).read()
    assert "## Across the five MuJoCo tasks: BIER against CER" in text
    assert (
        "**Walker2d (the paper: about 2x): not determinable: no finished run**" in text
    )
    assert "No task has finished runs of both BIER and CER" in text
    root = str(tmp_path / "results")
    _mujoco_tree(root)
    text = open(
        rep.assemble_reproduction(
            {}, results_root=root, out_path=str(docs / "R.md"), reps=200, poi_reps=50
        )
    ).read()
    section = text.split("## Walker2d and HalfCheetah")[1].split("\n## ")[0]
    assert (
        "**Walker2d (the paper: about 2x): " in section
        and "BIER / CER 2.196 [" in section
    )
    assert (
        "**HalfCheetah (the paper: about 4x): not determinable: no finished run"
        in section
    )
    assert "--study cross-task walker-cheetah" in section


def test_the_walker_cheetah_claims_give_the_ratio_its_seeds_and_the_curves_the_claim(
    tmp_path,
):
    root = str(tmp_path)
    _mujoco_tree(root)
    written = rep.study_report(
        root, "walker-cheetah", reps=300, poi_reps=50, curve_reps=50
    )
    claims = open(written["claims"]).read()
    row = next(line for line in claims.splitlines() if "final evaluation, " in line)
    assert row.startswith("| walker2d: at the end of training BIER is about 2x CER |")
    assert "BIER / CER, final evaluation, 2.196 [" in row and "(n = 5 / 5)" in row
    from experiments.reporting.report import _figure_claim

    cells = rep.group_cells(rep.load_study(root, "walker-cheetah"))
    assert _figure_claim(cells, "walker2d") == (
        "paper: BIER about 2x CER at the end of training;\nthese runs: 100,000 steps;\n"
        "the paper trained longer: it gives no step count, the presets read 1,000,000 steps"
    )
    assert os.path.getsize(written["curves_walker2d"]) > 10_000
