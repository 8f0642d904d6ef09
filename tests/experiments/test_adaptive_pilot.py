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
