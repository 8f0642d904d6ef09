"""The adaptive pilot's envelope: the better fixed PID of each scenario."""

import csv

from experiments import adaptive_pilot


def test_the_envelope_is_the_better_pid_and_the_difference_is_paired():
    env = adaptive_pilot.envelope()
    with open(adaptive_pilot.RESULTS / "current-pid" / "table.csv") as f:
        rows = {r["scenario"]: r for r in csv.DictReader(f)}
    assert set(env) == set(adaptive_pilot.SCENARIOS)
    for s, (value, which) in env.items():
        tuned, current = float(rows[s]["tuned_pid"]), float(rows[s]["oracle_pid"])
        assert value == max(tuned, current)
        assert which == ("train-current" if current > tuned else "tuned")
    # the committed readings: the training-tuned PID wins the nominal scenarios, the
    # train-current PID S6
    assert env["baseline"][1] == "tuned" and env["s6"][1] == "train-current"
    pid = {s: 0.9 for s in env}
    run = {"minus_pid": {"baseline": 0.01, "s6": -0.02}, "best_minus_pid": {}}
    (out,) = adaptive_pilot.with_envelope([run], pid)
    assert out["minus_envelope"]["baseline"] == 0.9 + 0.01 - env["baseline"][0]
    assert out["minus_envelope"]["s6"] == 0.9 - 0.02 - env["s6"][0]
    assert out["best_minus_envelope"] == {}


def test_cell_means_group_seeds_and_match_a_naive_mean_with_a_ci_inside_the_range():
    s = adaptive_pilot.SCENARIOS
    rows = [
        {"run": f"study/uuv-bier-seed{i}", "d": {sc: 0.001 * i for sc in s}}
        for i in range(3)
    ]
    rows.append(
        {"run": "uuv-cer-seed0", "d": {sc: 0.5 for sc in s}}
    )  # one seed: left out
    rows.append({"run": "uuv-x-seed0", "d": {}})  # no values: left out
    (cell,) = adaptive_pilot.cell_means(rows, "d")
    assert cell["cell"] == "study/uuv-bier" and cell["seeds"] == 3
    for sc in s:
        mean, low, high = cell["stats"][sc]
        assert abs(mean - 0.001) < 1e-12
        assert 0.0 <= low <= mean <= high <= 0.002
    text = adaptive_pilot.means_markdown([cell])
    assert "| study/uuv-bier | 3 | +0.0010 [" in text and text.count("\n") == 3
