"""The study's statistics and report (experiments/study_report.py) on synthetic data
with known answers."""

import doctest
import importlib
import json
import math
import os
import pkgutil

import numpy as np
import pytest

from experiments import study_report as rep

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))


REPS = 1000


REPORTING_MODULES = sorted(
    m.name
    for m in pkgutil.iter_modules([os.path.join(REPO, "experiments", "reporting")])
)


def test_the_reporting_package_has_its_modules():
    assert {
        "paper",
        "results",
        "statistics",
        "scores",
        "markdown",
        "figures",
        "claims",
        "report",
        "document",
        "formatting",
        "records",
    } <= set(REPORTING_MODULES)


def test_the_report_is_layered_one_way():
    """records -> statistics -> claims -> markdown -> document: each module of
    experiments/reporting/ imports only modules listed before it in ``LAYERS``."""
    import ast

    from experiments.reporting import LAYERS

    order = [m for _, modules in LAYERS for m in modules]
    assert sorted(order) == sorted(m for m in REPORTING_MODULES)
    for i, name in enumerate(order):
        path = os.path.join(REPO, "experiments", "reporting", f"{name}.py")
        with open(path) as f:
            tree = ast.parse(f.read())
        imported = {
            (node.module or "").split(".")[0]
            for node in ast.walk(tree)
            if isinstance(node, ast.ImportFrom) and node.level == 1
        }
        assert imported <= set(order[:i]), (name, imported - set(order[:i]))


@pytest.mark.parametrize("name", REPORTING_MODULES)
def test_docstring_examples(name):
    # experiments/reporting/ (the library behind study_report.py) is not in the
    # package's doctest sweep
    module = importlib.import_module(f"experiments.reporting.{name}")
    result = doctest.testmod(
        module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE
    )
    assert result.failed == 0, result


def test_the_examples_cover_the_statistics_and_the_references():
    finder = doctest.DocTestFinder()
    for name in ("statistics", "paper"):
        module = importlib.import_module(f"experiments.reporting.{name}")
        assert sum(len(t.examples) for t in finder.find(module)) > 0, name


def test_the_script_re_exports_the_library():
    import experiments.reporting.statistics

    assert rep.difference_ci is experiments.reporting.statistics.difference_ci
    for name in rep.__all__:
        assert hasattr(rep, name), name


# ------------------------------------------------------------------------------ pure statistics
def test_moving_average_against_a_loop():
    rng = np.random.default_rng(0)
    v = rng.normal(size=57)
    naive = [sum(v[i : i + 10]) / 10 for i in range(len(v) - 9)]
    np.testing.assert_allclose(rep.moving_average(v, 10), naive)
    assert len(rep.moving_average(v[:9], 10)) == 0
    with pytest.raises(ValueError, match="window"):
        rep.moving_average(v, 0)


@pytest.mark.parametrize("k", [0, 37, 400])
def test_first_crossing_at_a_known_episode(k):
    # k episodes at 0.5 then 0.9: the mean of the last 100 exceeds 0.81 once 78 of them are at 0.9
    values = [0.5] * k + [0.9] * 300
    assert rep.first_crossing(values, threshold=0.81, window=100) == max(k + 78, 100)
    naive = next(
        i for i in range(100, len(values) + 1) if np.mean(values[i - 100 : i]) > 0.81
    )
    assert rep.first_crossing(values, threshold=0.81, window=100) == naive
    assert rep.first_crossing([0.5] * 500, threshold=0.81, window=100) is None
    # a single early spike does not count: full windows only
    assert rep.first_crossing([5.0] + [0.0] * 200, threshold=0.5, window=100) is None
    assert rep.first_crossing_steps([10, 20, 30], [0.1, 0.9, 0.95], threshold=0.8) == 20
    assert rep.first_crossing_steps([10, 20], [0.1, 0.2], threshold=0.8) is None


def test_the_ci_of_a_known_difference_contains_it():
    rng = np.random.default_rng(1)
    base = rng.normal(100.0, 5.0, size=5)
    x, y = base + 7.0, base  # the means differ by exactly 7
    d, lo, hi = rep.difference_ci(x, y, reps=REPS)
    assert d == pytest.approx(7.0) and lo < 7.0 < hi
    est = rep.interval_estimates({"x": x, "y": y}, reps=REPS)
    assert est["x"]["mean"] - est["y"]["mean"] == pytest.approx(7.0)
    for k in ("x", "y"):
        assert est[k]["mean_lo"] <= est[k]["mean"] <= est[k]["mean_hi"]
        assert est[k]["iqm_lo"] <= est[k]["iqm"] <= est[k]["iqm_hi"]
        assert est[k]["n"] == 5
    # IQM of 5 seeds: the mean of the middle three (scipy's trim_mean, 25 % cut at each end)
    assert est["x"]["iqm"] == pytest.approx(np.mean(np.sort(x)[1:4]))
    r, rlo, rhi = rep.ratio_ci(3.0 * y, y, reps=REPS)
    assert r == pytest.approx(3.0) and rlo <= 3.0 <= rhi
    assert (
        rep.verdict(lo, hi) == "holds"
        and rep.verdict(-hi, -lo) == "does not hold (CI below 0)"
    )
    assert rep.verdict(rlo, rhi, null=1.0) == "holds"


def test_the_ci_of_a_mean_covers_it_in_about_95_percent_of_experiments():
    rng = np.random.default_rng(2)
    trials = {
        f"t{t}": rng.normal(0.0, 1.0, size=30) for t in range(200)
    }  # bootstrapped together, one per task
    est = rep.interval_estimates(trials, reps=1000)
    hits = sum(e["mean_lo"] <= 0.0 <= e["mean_hi"] for e in est.values())
    assert 170 <= hits <= 200  # percentile bootstrap of 30 normal samples: ~93-95 %
    # each key's interval is the one a bootstrap of that key alone gives (up to resampling noise)
    alone = rep.interval_estimates({"t0": trials["t0"]}, reps=1000, seed=9)["t0"]
    assert alone["mean_lo"] == pytest.approx(est["t0"]["mean_lo"], abs=0.08)
    assert alone["mean_hi"] == pytest.approx(est["t0"]["mean_hi"], abs=0.08)


def test_probability_of_improvement_known_cases():
    REPS = 200
    same = [1.0, 2.0, 3.0, 4.0]
    p, lo, hi = rep.probability_of_improvement(same, same, reps=REPS)
    assert p == 0.5 and lo <= 0.5 <= hi
    assert (
        rep.probability_of_improvement([10.0, 11.0, 12.0], [1.0, 2.0, 3.0], reps=REPS)[
            0
        ]
        == 1.0
    )
    assert (
        rep.probability_of_improvement([1.0, 2.0, 3.0], [10.0, 11.0, 12.0], reps=REPS)[
            0
        ]
        == 0.0
    )
    # against a naive count of pairs (ties one half)
    x, y = [1.0, 3.0, 5.0], [2.0, 3.0, 4.0]
    naive = np.mean([(a > b) + 0.5 * (a == b) for a in x for b in y])
    assert rep.probability_of_improvement(x, y, reps=REPS)[0] == pytest.approx(naive)
    # two samples of one distribution: close to one half
    rng = np.random.default_rng(3)
    p = rep.probability_of_improvement(
        rng.normal(size=200), rng.normal(size=200), reps=200
    )[0]
    assert abs(p - 0.5) < 0.07


def test_intervals_are_reproducible_and_leave_numpy_s_generator_alone():
    np.random.seed(123)
    expected = np.random.rand()
    np.random.seed(123)
    a = rep.interval_estimates({"x": [1.0, 5.0, 2.0]}, reps=300, seed=4)
    b = rep.interval_estimates({"x": [1.0, 5.0, 2.0]}, reps=300, seed=4)
    assert a == b
    assert np.random.rand() == expected


def test_too_few_seeds_give_no_ci_instead_of_a_false_one():
    d, lo, hi = rep.difference_ci([1.0], [0.0, 0.5])
    assert d == pytest.approx(0.75) and math.isnan(lo) and math.isnan(hi)
    assert rep.verdict(lo, hi).startswith("not determinable")
    assert math.isnan(rep.ratio_ci([1.0, 2.0], [-1.0, -2.0])[0])


def test_curve_band_contains_the_mean_and_is_zero_width_without_spread():
    curves = np.array([[0.0, 1.0, 2.0], [2.0, 3.0, 4.0], [1.0, 2.0, 3.0]])
    mean, lo, hi = rep.curve_band(curves, reps=500)
    np.testing.assert_allclose(mean, [1.0, 2.0, 3.0])
    assert np.all(lo <= mean) and np.all(mean <= hi) and np.all(hi - lo > 0)
    # against a naive bootstrap of whole seeds
    rng = np.random.default_rng(5)
    curves = rng.normal(size=(6, 40)).cumsum(axis=1)
    mean, lo, hi = rep.curve_band(curves, reps=4000)
    draws = np.stack(
        [curves[rng.integers(0, 6, size=6)].mean(axis=0) for _ in range(4000)]
    )
    scale = curves.std()
    np.testing.assert_allclose(lo, np.percentile(draws, 2.5, axis=0), atol=0.1 * scale)
    np.testing.assert_allclose(hi, np.percentile(draws, 97.5, axis=0), atol=0.1 * scale)
    mean, lo, hi = rep.curve_band(np.ones((3, 4)), reps=100)
    np.testing.assert_allclose(lo, hi)
    with pytest.raises(ValueError, match="seeds, T"):
        rep.curve_band(np.zeros((3, 0)))


# ------------------------------------------------------------------------ a synthetic study tree
def _csv(path, rows):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w") as f:
        f.writelines(f"{s},{v}\n" for s, v in rows)


def _run(root, study, label, *, preset, variant, seed, train, evals, table=None):
    d = os.path.join(root, study, label)
    metric = "norm_return" if preset.startswith("uuv") else "return"
    _csv(
        os.path.join(d, "logs/scalars/episode", metric + ".csv"),
        enumerate(train, start=1),
    )
    _csv(os.path.join(d, "logs/scalars/eval", metric + "_mean.csv"), evals)
    with open(os.path.join(d, "summary.json"), "w") as f:
        json.dump(
            {
                "commit": "abc123",
                "commit_at_start": "abc123",
                "frames": evals[-1][0],
                "episodes": len(train),
            },
            f,
        )
    meta = {
        "study": study,
        "label": label,
        "preset": preset,
        "variant": variant,
        "seed": seed,
        "complete": True,
        "task": "uuv" if preset.startswith("uuv") else preset,
        "train_wall_s": 60.0,
        "eval_wall_s": 6.0,
        "train_attempts": 1,
        "cpu_model": "test CPU",
    }
    with open(os.path.join(d, "run_meta.json"), "w") as f:
        json.dump(meta, f)
    if table:
        with open(os.path.join(d, "table1.csv"), "w") as f:
            f.write(
                "controller,scenario,horizon,episodes,rmse_mean,norm_return_mean,norm_return_std,success_rate\n"
            )
            for sc, (rmse, nr) in table.items():
                f.write(f"SAC+{variant.upper()},{sc},full,500,{rmse},{nr},0.05,0.5\n")


SCEN = ("baseline", "s1", "s2", "s3", "s4", "s5", "s6")


@pytest.fixture
def tree(tmp_path):
    root = str(tmp_path / "results")
    # UUV: BIER crosses the PID's 0.81 at episode k + 78 (k = 100, 120, 140); CER never does.
    for seed in range(3):
        k = 100 + 20 * seed
        _run(
            root,
            "uuv-main",
            f"uuv-bier-seed{seed}",
            preset="uuv-study",
            variant="bier",
            seed=seed,
            train=[0.5] * k + [0.9] * 200,
            evals=[(16000, 0.7), (32000, 0.85 + 0.01 * seed)],
            table={sc: (0.10, 0.90 + 0.01 * seed) for sc in SCEN},
        )
        _run(
            root,
            "uuv-main",
            f"uuv-cer-seed{seed}",
            preset="uuv-study",
            variant="cer",
            seed=seed,
            train=[0.5, 0.6] * 150,
            evals=[(16000, 0.6), (32000, 0.7 + 0.01 * seed)],
            table={sc: (0.12, 0.80 + 0.01 * seed) for sc in SCEN},
        )
    pid = os.path.join(root, "uuv-main", "fixed-pid")
    os.makedirs(os.path.join(pid, "train-ends-at-success"))
    with open(os.path.join(pid, "table1.csv"), "w") as f:
        f.write(
            "controller,scenario,horizon,episodes,rmse_mean,rmse_step_mean,norm_return_mean,norm_return_std,success_rate\n"
        )
        f.writelines(
            f"PID,{sc},full,500,0.11,0.02,{0.95 if sc in ('s4', 's5') else 0.81},0.02,0.1\n"
            for sc in SCEN
        )
    with open(os.path.join(pid, "train-ends-at-success", "table1.csv"), "w") as f:
        f.write(
            "controller,scenario,horizon,episodes,rmse_mean,rmse_step_mean,norm_return_mean,norm_return_std,success_rate\n"
            "PID,train,ends at success,500,0.2,0.03,0.81,0.05,0.1\n"
        )
    # Hopper: BIER = 3 x CER at the end; B2 best early, worst overall
    finals = {"bier": 900.0, "cer": 300.0, "b1": 600.0, "b2": 100.0}
    for v, final in finals.items():
        for seed in range(3):
            early = 500.0 if v == "b2" else 50.0
            evals = [
                (10000 * (i + 1), early if i < 2 else final + 10 * seed)
                for i in range(9)
            ]
            _run(
                root,
                "hopper",
                f"hopper-{v}-seed{seed}",
                preset="hopper",
                variant=v,
                seed=seed,
                train=list(np.linspace(10, final, 150)),
                evals=evals,
            )
    return root


def test_the_report_of_a_uuv_study_has_the_known_answers(tree):
    written = rep.study_report(tree, "uuv-main", reps=300, poi_reps=100, curve_reps=100)
    out = os.path.join(tree, "uuv-main", "report")
    for name in (
        "curves_uuv-study",
        "cells",
        "comparisons",
        "crossings",
        "table1",
        "claims",
        "provenance",
        "summary",
    ):
        assert os.path.isfile(written[name]) and os.path.dirname(written[name]) == out
    assert os.path.getsize(written["curves_uuv-study"]) > 10_000  # a real PNG
    crossings = open(written["crossings"]).read()
    for seed in range(3):
        assert (
            f"| BIER | {seed} | {100 + 20 * seed + 200} | episode {100 + 20 * seed + 78} |"
            in crossings
        )
        assert f"| CER | {seed} | 300 | not within 300 episodes |" in crossings
    assert (
        "0.810" in crossings
    )  # the PID's training reading, from fixed-pid/train-ends-at-success
    table = open(written["table1"]).read()
    # BIER's normalised return per scenario: mean of 0.90, 0.91, 0.92 over the seeds
    assert (
        "| baseline | 0.910 [" in table
        and "0.922 +- 0.025" in table
        and "0.910 +- 0.046" in table
    )
    s4 = next(
        line
        for line in table.splitlines()
        if line.startswith("| s4 |") and "PID" in line
    )
    assert s4.rstrip(" |").endswith(
        "PID | PID"
    )  # best here: the PID (0.95); in the paper: the PID
    assert (
        "RMSE (b)" in table
    )  # the reading is named even when only the PID's CSV has the column
    claims = open(written["claims"]).read()
    assert "3 of 3 seeds crossed (episodes 178, 198, 218)" in claims
    assert "0 of 3 seeds crossed" in claims
    assert "BIER ends above CER (final evaluation) | BIER - CER 0.150 [" in claims


def test_table1_takes_the_uniform_column_from_uuv_uniform_and_compares_bier_with_it(
    tree,
):
    for seed in range(3):  # uniform 0.05 below BIER on every scenario and seed
        _run(
            tree,
            "uuv-uniform",
            f"uuv-uniform-seed{seed}",
            preset="uuv-study",
            variant="uniform",
            seed=seed,
            train=[0.5] * 300,
            evals=[(16000, 0.6), (32000, 0.7)],
            table={sc: (0.11, 0.85 + 0.01 * seed) for sc in SCEN},
        )
    table = open(
        rep.study_report(tree, "uuv-main", reps=300, poi_reps=100, curve_reps=100)[
            "table1"
        ]
    ).read()
    assert "| scenario | BIER (n=3) | CER (n=3) | uniform (n=3) | fixed PID |" in table
    baseline = next(
        line for line in table.splitlines() if line.startswith("| baseline | 0.910 [")
    )
    assert baseline.split(" | ")[3].startswith(
        "0.860 ["
    )  # the uniform column: mean of 0.85, 0.86, 0.87
    assert (
        "**BIER - CER, normalised return, per scenario (claim 2: BIER >= CER everywhere)**"
        in table
    )
    block = table.split("**BIER - uniform, normalised return, per scenario**")[1]
    assert "| s6 | 0.050 [" in block, block  # 0.91 - 0.86
    assert "| baseline | 0.050 [" in block and block.count("| holds |") == 7, block


def test_the_report_of_the_hopper_study_has_the_known_answers(tree):
    written = rep.study_report(tree, "hopper", reps=300, poi_reps=100, curve_reps=100)
    claims = open(written["claims"]).read()
    assert "BIER / CER, final evaluation, 2.9" in claims  # (900 + 10) / (300 + 10)
    assert (
        "BIER / CER, mean of the last 3 evaluations, 2.9" in claims
    )  # the last 3 points are the final's
    assert (
        "the paper's factor inside the CI" in claims
        or "the paper's factor outside the CI" in claims
    )
    assert (
        "hopper: B2 alone is best early but worst overall" in claims
        and "| holds on the means" in claims
    )
    assert "B1 + B2 (BIER) beats B1 alone | BIER - B1 alone final 300.0 [" in claims
    refs = open(written["references"]).read()
    assert (
        "3542 +- 52" in refs and "| hopper | BIER | 90,000 | 910.0 | — |" in refs
    )  # no public SAC at 90k
    assert "public SAC at the same steps" in refs and "thu-ml/tianshou@39acf209" in refs
    cells = open(written["cells"]).read()
    assert "| hopper | CER | final evaluation | 3 | 310.0 [300.0, 320.0] |" in cells
    comparisons = open(
        written["comparisons"]
    ).read()  # B2's "best early" has its CIs too
    assert (
        "| hopper | BIER | B2 alone | early evaluation (first third after the warm-up) |"
        in comparisons
    )


def test_public_sac_references_at_the_runs_step_counts():
    # Tianshou's benchmark CSVs (10 seeds, one evaluation point), at exactly the steps of a run only
    assert rep.sac_reference_at("hopper", 100_000) == "2613.5 +- 990.8"
    assert rep.sac_reference_at("hopper", 50_000.0) == "851.2 +- 372.5"
    assert rep.sac_reference_at("halfcheetah", 100_000) == "6514.6 +- 514.2"
    assert rep.sac_reference_at("walker2d", 99_999) == "—"
    assert rep.sac_reference_at("inverted-pendulum", 30_000) == "—"
    assert rep.sac_reference_at("hopper", None) == "—"


def test_reproduction_sections_and_assembly(tree, tmp_path):
    docs = tmp_path / "docs"
    path = rep.assemble_reproduction(
        {"mujoco-hopper": "Our measured answer."},
        results_root=tree,
        out_path=str(docs / "REPRODUCTION.md"),
        reps=100,
        poi_reps=50,
    )
    text = open(path).read()
    for claim in rep.CLAIMS:
        assert f"## {claim.title}" in text
    assert "Our measured answer." in text
    assert "*Study `pendulums`: no finished run" in text
    assert "](../results/hopper/report/curves_hopper.png)" in text
    with pytest.raises(ValueError, match="no claim"):
        rep.assemble_reproduction(
            {"nope": "x"}, results_root=tree, out_path=str(docs / "R.md")
        )


def test_early_scores_leave_out_the_evaluations_of_the_untrained_policy(tmp_path):
    root = str(tmp_path / "results")
    evals = [(10_000, 999.0)] + [
        (s, float(s // 1000)) for s in range(20_000, 100_001, 10_000)
    ]
    _run(
        root,
        "hopper",
        "hopper-b2-seed0",
        preset="hopper",
        variant="b2",
        seed=0,
        train=[1.0] * 10,
        evals=evals,
    )
    (run,) = rep.load_study(root, "hopper")
    assert run.learning_starts == 0  # no config.json: every point counts
    assert rep.run_scores(run)["early_eval"] == (999.0 + 20 + 30) / 3
    with open(os.path.join(run.path, "config.json"), "w") as f:
        json.dump({"init_random_frames": 10_000}, f)
    scores = rep.run_scores(run)
    assert run.learning_starts == 10_000
    assert (
        scores["early_eval"] == (20 + 30 + 40) / 3
    )  # the first third of the 9 points after 10k steps
    assert scores["auc_eval"] == np.mean(
        [v for _, v in evals]
    )  # the AUC keeps every point
    assert scores["late_eval"] == (80 + 90 + 100) / 3 and scores["final_eval"] == 100


def test_table1_shows_each_learned_controller_minus_the_pid_per_scenario(tree):
    table = open(
        rep.study_report(tree, "uuv-main", reps=300, poi_reps=100, curve_reps=100)[
            "table1"
        ]
    ).read()
    block = table.split("**Learned minus fixed PID, normalised return, per scenario**")[
        1
    ].split("\n\n")[1]
    assert "| scenario | BIER - PID [95% CI] | CER - PID [95% CI] |" in block
    baseline = next(
        line for line in block.splitlines() if line.startswith("| baseline |")
    )
    assert (
        "| 0.100 [" in baseline and "(above)" in baseline.split(" | ")[1]
    )  # 0.91 - 0.81
    assert (
        "(above)" not in baseline.split(" | ")[2]
        and "(below)" not in baseline.split(" | ")[2]
    )  # CER: 0.81 - 0.81
    s4 = next(line for line in block.splitlines() if line.startswith("| s4 |"))
    assert "-0.040 [" in s4 and "(below)" in s4.split(" | ")[1]  # 0.91 - 0.95


def test_table1_shows_the_simulator_pid_and_the_best_policies_where_they_exist(tree):
    # old results (no simulator row, no evaluation-best/): neither shows
    written = rep.study_report(tree, "uuv-main", reps=200, poi_reps=50, curve_reps=50)
    assert "table1_best" not in written
    assert "simulator PID" not in open(written["table1"]).read()
    # the fixed PID's table with the simulator's rows, and BIER seed 0's best policy
    with open(os.path.join(tree, "uuv-main", "fixed-pid", "table1.csv"), "a") as f:
        f.writelines(
            f"simulator PID,{sc},full,500,0.12,0.03,0.70,0.05,0.1\n" for sc in SCEN
        )
    best = os.path.join(tree, "uuv-main", "uuv-bier-seed0", "evaluation-best")
    os.makedirs(best)
    with open(os.path.join(best, "table1.csv"), "w") as f:
        f.write("controller,scenario,horizon,episodes,rmse_mean,norm_return_mean\n")
        f.writelines(f"SAC+BIER,{sc},full,500,0.09,0.97\n" for sc in SCEN)
    written = rep.study_report(tree, "uuv-main", reps=200, poi_reps=50, curve_reps=50)
    table = open(written["table1"]).read()
    head = next(line for line in table.splitlines() if "fixed PID" in line)
    assert head.split(" | ")[3:5] == ["fixed PID", "simulator PID"]
    base = next(line for line in table.splitlines() if line.startswith("| baseline |"))
    # BIER, CER, the fixed PID (0.81, not the simulator's 0.70), the simulator PID
    assert base.split(" | ")[3:5] == ["0.810", "0.700"]
    assert "| baseline | 0.910 [" in table  # the last policies, as before
    best_table = open(written["table1_best"]).read()
    assert "| baseline | 0.970 " in best_table  # one seed: no CI
    assert "BIER (n=1)" in best_table and "CER (n=" not in best_table
    summary = open(written["summary"]).read()
    assert "## Table 1 (final policies)" in summary
    assert "## Table 1 (best periodic-evaluation policies)" in summary


def test_table1_shows_the_control_quality_blocks_only_where_the_tables_have_them(tree):
    # old results (no control-quality columns): no block
    written = rep.study_report(tree, "uuv-main", reps=200, poi_reps=50, curve_reps=50)
    assert "|dW|" not in open(written["table1"]).read()
    # BIER seeds' tables and the PID's with the largest steady-state |dW| of a force DoF
    for seed in range(3):
        path = os.path.join(tree, "uuv-main", f"uuv-bier-seed{seed}", "table1.csv")
        with open(path, "w") as f:
            f.write(
                "controller,scenario,horizon,episodes,norm_return_mean,wrench_rate_force_max\n"
            )
            f.writelines(
                f"SAC+BIER,{sc},full,500,0.9,{100.0 + 10 * seed}\n" for sc in SCEN
            )
    path = os.path.join(tree, "uuv-main", "fixed-pid", "table1.csv")
    with open(path, "w") as f:
        f.write(
            "controller,scenario,horizon,episodes,norm_return_mean,wrench_rate_force_max\n"
        )
        f.writelines(f"PID,{sc},full,500,0.81,306.0\n" for sc in SCEN)
    table = open(
        rep.study_report(tree, "uuv-main", reps=200, poi_reps=50, curve_reps=50)[
            "table1"
        ]
    ).read()
    block = table.split("largest force DoF (N)**")[1].split("\n\n")[1]
    baseline = next(
        line for line in block.splitlines() if line.startswith("| baseline |")
    )
    cells = [c.strip() for c in baseline.strip("|").split("|")]
    assert cells[1].startswith("110.0") and cells[-1] == "306.0"  # mean over 3 seeds
    assert cells[2] == "—"  # CER's tables have no such column
    assert "moment DoF (N m)**" not in table  # no table has it


@pytest.mark.parametrize("window", [1, 10, 100])
@pytest.mark.parametrize("episodes", [4, 7, 99, 100, 399, 400, 401, 5_000])
def test_the_training_panel_window_leaves_a_curve_of_at_least_three_quarters(
    window, episodes
):
    from experiments.reporting.figures import fitted_window

    used = fitted_window(window, episodes)
    assert 1 <= used <= window
    # a moving mean over `used` of `episodes` values has episodes - used + 1 points
    assert episodes - used + 1 >= 0.75 * episodes
    # and the window is only cut when it has to be
    assert used == window or 4 * window > episodes
