"""experiments.shipped_vs_pid's table: every reference with its paired difference and the
steady-state |dW| beside each return; the smooth PID's columns only once it is tuned."""

from experiments import shipped_vs_pid


def _row(keys):
    row = {"scenario": "s3", "policy": 0.91, "policy_dw_force": 652.4}
    row["policy_dw_moment"] = 41.0
    for i, k in enumerate(keys):
        row |= {k: 0.9 + 0.001 * i, f"minus_{k}": 0.01, f"{k}_dw_force": 700.0 + i}
        row |= {f"minus_{k}_low": 0.005, f"minus_{k}_high": 0.015}
        row |= {f"{k}_dw_moment": 30.0}
    return row


def test_table_has_the_references_of_the_rows_and_the_dw_columns():
    for keys in (["pid", "simulator_pid"], ["pid", "smooth_pid", "simulator_pid"]):
        lines = shipped_vs_pid.table_lines("uuv-bier", [_row(keys)])
        head, sep, body = lines
        cells = [c.strip() for c in body.strip("|").split("|")]
        assert len(cells) == 3 + 3 * len(keys) == sep.count("|") - 1
        assert cells[:3] == ["s3", "0.9100", "652 / 41"]
        assert ("smooth PID max" in head) == ("smooth_pid" in keys)
        assert cells[3:6] == ["0.9000", "700 / 30", "+0.0100 [+0.0050, +0.0150]"]
        assert head.replace("\\|", "").count("|") == sep.count("|")


def test_the_smooth_pid_is_a_reference_only_once_tuned(monkeypatch):
    monkeypatch.setattr(shipped_vs_pid, "has_fixed_pid", lambda objective: False)
    refs = shipped_vs_pid.references()
    assert list(refs) == ["pid", "train_current_pid", "simulator_pid"]
    monkeypatch.setattr(shipped_vs_pid, "has_fixed_pid", lambda objective: True)
    monkeypatch.setattr(
        shipped_vs_pid, "fixed_pid_poles", lambda objective="full_horizon": objective
    )
    refs = shipped_vs_pid.references()
    assert list(refs) == ["pid", "train_current_pid", "smooth_pid", "simulator_pid"]
    assert refs["train_current_pid"] == "train_current"
    assert refs["smooth_pid"] == "smooth_robust"  # the tables' smooth PID


def test_the_envelope_is_the_better_fixed_pid_per_scenario_on_the_same_episodes(
    monkeypatch,
):
    import torch

    # per scenario and controller a fixed vector of returns: the tuned PID wins s1, the
    # train-current PID wins s6
    returns = {
        ("policy", "s1"): [0.93, 0.95],
        ("pid", "s1"): [0.92, 0.94],
        ("train_current_pid", "s1"): [0.90, 0.91],
        ("policy", "s6"): [0.80, 0.84],
        ("pid", "s6"): [0.70, 0.72],
        ("train_current_pid", "s6"): [0.82, 0.84],
    }

    def fake_scores(controller, scenario, episodes, seed):
        r = torch.tensor(returns[(controller, scenario)], dtype=torch.float64)
        return {"returns": r, "dw_force": 1.0, "dw_moment": 2.0}

    monkeypatch.setattr(shipped_vs_pid, "_scores", fake_scores)
    monkeypatch.setattr(
        shipped_vs_pid,
        "references",
        lambda: {"pid": "pid", "train_current_pid": "train_current_pid"},
    )
    monkeypatch.setattr(
        shipped_vs_pid, "paired_ci", lambda d: (float(d.min()), float(d.max()))
    )
    rows = shipped_vs_pid.compare(
        "x", episodes=2, seed=0, policy="policy", scenarios=("s1", "s6")
    )
    s1, s6 = rows
    assert s1["envelope_of"] == "tuned" and s6["envelope_of"] == "train-current"
    assert abs(s1["minus_envelope"] - 0.01) < 1e-12
    assert abs(s6["minus_envelope"] - (-0.01)) < 1e-12
    assert s6["minus_envelope_low"] == s6["minus_train_current_pid_low"]
    lines = shipped_vs_pid.table_lines("x", rows)
    # the envelope's columns come last
    assert lines[0].index("best fixed PID") > lines[0].index("train-current PID")
    assert "(train-current)" in lines[3]
    verdict = shipped_vs_pid.goal_verdict(rows)
    assert (
        verdict.startswith("goal not met") and "s6" in verdict and "s1" not in verdict
    )
