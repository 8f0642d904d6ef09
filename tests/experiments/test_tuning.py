"""The tuners' shared pieces: the batch log and the paired table writer of the PID studies."""

import csv

import numpy as np
import pytest

from experiments import current_pid, oracle_pid
from experiments.tuning import BatchLog, finalists, pad_population


def _row(scenario, tuned, other):
    return {
        "scenario": scenario,
        "tuned_pid": tuned,
        "oracle_pid": other,
        "headroom": other - tuned,
        "ci_low": other - tuned - 0.001,
        "ci_high": other - tuned + 0.001,
        "tuned_success": 0.5,
        "oracle_success": 0.75,
        "tuned_rmse_step": 0.25,
        "oracle_rmse_step": 0.125,
    }


def test_batch_log_keeps_one_record_per_call_and_prints_it(capsys):
    log = BatchLog("smooth", start=0.0)
    log("triple", np.array([0.25, 0.75]))
    log("full", np.array([0.5]))
    assert [r["stage"] for r in log.records] == ["triple", "full"]
    assert [(r["best"], r["mean"]) for r in log.records] == [(0.75, 0.5), (0.5, 0.5)]
    assert all(r["cpu"] >= 0 and r["t"] > 0 for r in log.records)
    lines = capsys.readouterr().out.splitlines()
    assert (
        lines[0].startswith("[smooth ") and "triple batch   1: best 0.7500" in lines[0]
    )
    assert "full batch   2: best 0.5000 mean 0.5000" in lines[1]


def test_finalists_are_distinct_and_best_first():
    cands = [(-0.1, np.array([1.0])), (-0.9, np.array([2.0])), (-0.9, np.array([2.0]))]
    chosen = finalists(cands, 3)
    assert [float(x[0]) for x in chosen] == [2.0, 1.0]  # the copy of 2.0 counted once
    assert pad_population(np.ones((3, 2)), 2).shape == (3, 2)  # never truncates


@pytest.mark.parametrize("rmse", [True, False])
def test_paired_table_has_one_row_per_scenario_and_the_csv(tmp_path, rmse):
    rows = [_row("s1", 0.9, 0.91), _row("s6", 0.8, 0.78)]
    if rmse:
        table = oracle_pid.write_table(rows, out=tmp_path)
    else:
        current_pid.OUT, saved = tmp_path, current_pid.OUT
        try:
            table = current_pid.write(rows)
        finally:
            current_pid.OUT = saved
    lines = table.splitlines()
    assert len(lines) == 2 + len(rows)
    assert all(line.count("|") == lines[0].count("|") for line in lines)
    assert lines[0].count("|") == (7 if rmse else 6)
    assert (
        "| s6 | 0.8000 | 0.7800 | -0.0200 [-0.0210, -0.0190] | 0.500 / 0.750 |" in table
    )
    assert ("0.2500 / 0.1250" in table) == rmse
    md = (tmp_path / "table.md").read_text()
    assert table in md and "500 per scenario, seed 2023" in md and "Written " in md
    with open(tmp_path / "table.csv") as f:
        back = list(csv.DictReader(f))
    assert [r["scenario"] for r in back] == ["s1", "s6"]
    assert float(back[1]["headroom"]) == pytest.approx(-0.02)
