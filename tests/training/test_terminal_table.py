"""The compact table ``evaluate`` and ``demo`` print: one line per scenario and controller,
at most 100 columns whatever the labels, every figure there."""

import math

import pytest

from torchrl_bier.training.evaluation import (
    TERMINAL_WIDTH,
    table_markdown,
    table_terminal,
)

CONTROLLERS = (
    ("SAC+BIER", "full"),
    ("untrained", "full"),
    ("shipped uuv-bier", "full"),
    ("PID", "full"),
    ("simulator PID", "full"),
    ("PID (tuned on the training return)", "ends at success"),
)
SCENARIOS = ("baseline", "s1", "s2", "s3", "s4", "s5", "s6")


def _rows():
    rows = []
    for c, (name, horizon) in enumerate(CONTROLLERS):
        for s, scenario in enumerate(SCENARIOS):
            rows.append(
                {
                    "controller": name,
                    "scenario": scenario,
                    "horizon": horizon,
                    "episodes": 500,
                    "rmse_mean": 0.1 + 0.01 * c,
                    "rmse_std": 0.01,
                    "rmse_step_mean": 0.2 + 0.01 * c + 0.001 * s,
                    "rmse_step_std": 0.02,
                    "norm_return_mean": 0.5 + 0.01 * c + 0.001 * s,
                    "norm_return_std": 0.123,
                    "success_rate": 0.25 * (c % 5),
                    "time_to_success_mean": math.nan if c == 0 else 100.0 + c + s,
                }
            )
    return rows


def test_one_line_per_scenario_and_controller_within_the_width():
    rows = _rows()
    assert max(len(line) for line in table_markdown(rows).splitlines()) > 400
    lines = table_terminal(rows).splitlines()
    assert max(len(line) for line in lines) <= TERMINAL_WIDTH
    assert lines[0].split()[:2] == ["scenario", "controller"]
    assert len(lines) == 1 + len(CONTROLLERS) * len(SCENARIOS)
    # grouped by scenario, the controllers in their order within each
    assert [line.split()[0] for line in lines[1:]] == [
        sc for sc in SCENARIOS for _ in CONTROLLERS
    ]
    first = lines[1 : 1 + len(CONTROLLERS)]
    assert first[0].startswith("baseline  SAC+BIER ")
    assert "0.500 +- 0.123" in first[0] and first[0].endswith(" -")  # no success
    assert first[1].split() == (
        "baseline untrained 0.510 +- 0.123 0.210 0.250 101 steps".split()
    )
    # a label cut to fit keeps its horizon
    assert first[-1].split()[:2] == ["baseline", "PID"]
    assert "...[ends at success]" in first[-1].replace(" [", "[")


def test_a_long_label_is_cut_not_wrapped():
    rows = _rows()
    long = "a controller whose label is far too long for any terminal at all " * 2
    for r in rows:
        if r["controller"] == "PID":
            r["controller"] = long
    lines = table_terminal(rows).splitlines()
    assert max(len(line) for line in lines) <= TERMINAL_WIDTH
    cut = [line for line in lines if "a controller whose" in line]
    assert len(cut) == len(SCENARIOS) and all("..." in line for line in cut)
    assert all(line.rstrip().endswith("steps") for line in cut)  # the figures stay
    assert len(table_terminal(rows, width=140).splitlines()[1]) <= 140


def test_width_is_checked():
    with pytest.raises(ValueError, match="width must be an integer >= 60"):
        table_terminal(_rows(), width=10)


def _quality_rows():
    rows = _rows()
    for i, r in enumerate(rows):
        r.update(
            effort_force_mean=200.0 + i,
            effort_moment_mean=150.4,
            thruster_power_mean=0.3271,
            wrench_rate_force_max=600.6 if r["controller"] == "PID" else 40.0,
            wrench_rate_moment_max=math.nan if i == 0 else 12.0,
            frequency_score_mean=0.5449,
        )
    return rows


def test_control_quality_block_follows_when_every_row_has_it():
    rows = _quality_rows()
    lines = table_terminal(rows).splitlines()
    assert max(len(line) for line in lines) <= TERMINAL_WIDTH
    n = len(CONTROLLERS) * len(SCENARIOS)
    assert lines[n + 1] == "" and lines[n + 2].startswith("control quality")
    block = lines[n + 3 :]
    assert block[0].split()[:2] == ["scenario", "controller"]
    assert "|dW| F (N)" in block[0] and "freq." in block[0]
    assert len(block) == 1 + n
    # the first row of the block is the first row: baseline, SAC+BIER
    assert block[1].split()[-6:] == ["200", "150", "0.327", "40", "-", "0.54"]
    pid = [line for line in block if line.split()[1:3] == ["PID", str(line.split()[2])]]
    pid = [line for line in pid if line.split()[2].isdigit()]  # not "PID (tuned ..."
    assert len(pid) == len(SCENARIOS) and all(" 601 " in line for line in pid)
    md = table_markdown(rows).splitlines()
    assert r"PID max \|dW\| F (N)" in md[0] and "SAC+BIER freq. score" in md[0]
    assert md[2].count("|") == md[0].replace("\\|", "").count("|")  # pipes escaped
    # one row without the columns (an older run): neither table shows them
    del rows[3]["frequency_score_mean"]
    assert "control quality" not in table_terminal(rows)
    assert "freq. score" not in table_markdown(rows)
