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
    assert list(shipped_vs_pid.references()) == ["pid", "simulator_pid"]
    monkeypatch.setattr(shipped_vs_pid, "has_fixed_pid", lambda objective: True)
    monkeypatch.setattr(
        shipped_vs_pid, "fixed_pid_poles", lambda objective="full_horizon": objective
    )
    refs = shipped_vs_pid.references()
    assert list(refs) == ["pid", "smooth_pid", "simulator_pid"]
    assert refs["smooth_pid"] == "smooth"
