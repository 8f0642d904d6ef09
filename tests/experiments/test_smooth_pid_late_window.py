"""experiments.smooth_pid --late-window: the late window starts after S6's last jump has had
2.5 s to settle, and the table names each window."""

from experiments import smooth_pid
from torchrl_bier.envs.scenarios import SCENARIOS


def test_the_late_window_starts_50_steps_after_s6s_last_jump():
    first, last = SCENARIOS["s6"].jump_step
    assert smooth_pid.LATE_WINDOW[0] >= last + 50
    assert smooth_pid.LATE_WINDOW[1] == 500
    assert SCENARIOS["s5"].jump_step is None  # S5: S6 without the jump


def test_the_late_window_table_has_one_row_per_scenario_controller_and_window(
    tmp_path, monkeypatch
):
    monkeypatch.setattr(smooth_pid, "OUT", tmp_path)
    rows = [
        {
            "scenario": "s6",
            "controller": "c",
            "window": w,
            "dw_force_max": f,
            "dw_moment_max": 2.0,
        }
        for w, f in (("200-500", 161.0), ("450-500", 194.7))
    ]
    text = smooth_pid.write_late_window(rows)
    assert "| s6 | c | 200-500 | 161 | 2 |" in text
    assert "| s6 | c | 450-500 | 195 | 2 |" in text
    assert (tmp_path / "late-window.md").read_text().count("| s6 |") == 2
