"""The control-quality columns and the smooth fixed PID on the command line (evaluate)."""

import csv

import pytest
import torch

from torchrl_bier import cli
from torchrl_bier.envs import baseline
from torchrl_bier.envs.metrics import CONTROL_QUALITY_METRICS
from torchrl_bier.training.config import ConfigError
from torchrl_bier.training.controllers import SMOOTH_PID_LABEL


def test_evaluate_writes_the_control_quality_columns(tmp_path, capsys):
    argv = ["evaluate", "--fixed-pid", "--scenarios", "s1", "--episodes", "2"]
    assert cli.main([*argv, "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out.splitlines()
    head = out.index("") + 2
    assert "effort F (N)" in out[head] and "|dW| F (N)" in out[head]
    assert out[head + 1].split()[:2] == ["s1", "PID"]
    with open(tmp_path / "table1.csv") as f:
        (row,) = list(csv.DictReader(f))
    for key in CONTROL_QUALITY_METRICS:
        assert float(row[key]) >= 0.0
    rates = [float(row[f"wrench_rate_{d}_mean"]) for d in ("u", "v", "w")]
    assert float(row["wrench_rate_force_max"]) == pytest.approx(max(rates))
    figures = out[head + 1].split()[2:]
    assert figures[0] == f"{float(row['effort_force_mean']):.0f}"
    assert figures[3] == f"{float(row['wrench_rate_force_max']):.0f}"
    assert r"PID max \|dW\| F (N)" in (tmp_path / "table1.md").read_text()


def test_smooth_pid_without_its_record_is_a_clear_error(monkeypatch, capsys):
    monkeypatch.setattr(
        baseline,
        "OPTIONAL_FIXED_PID_FILES",
        {baseline.SMOOTH_PID_OBJECTIVE: "no_such_record.json"},
    )
    assert not baseline.has_fixed_pid(baseline.SMOOTH_PID_OBJECTIVE)
    with pytest.raises(FileNotFoundError, match="tune_fixed_pid --smooth"):
        baseline.fixed_pid_poles(objective=baseline.SMOOTH_PID_OBJECTIVE)
    args = cli.build_parser().parse_args(["evaluate", "--smooth-pid"])
    with pytest.raises(
        ConfigError, match="--smooth-pid: no_such_record.json is missing"
    ):
        cli._controllers(args, command="evaluate")
    assert cli.main(["evaluate", "--smooth-pid", "--episodes", "1"]) == 2
    assert "experiments.tune_fixed_pid --smooth" in capsys.readouterr().err


def test_smooth_pid_reads_its_record_when_it_is_there(monkeypatch):
    # stand-in record: the shipped full-horizon one under the smooth name
    monkeypatch.setattr(
        baseline,
        "OPTIONAL_FIXED_PID_FILES",
        {baseline.SMOOTH_PID_OBJECTIVE: "fixed_pid_poles.json"},
    )
    assert baseline.has_fixed_pid(baseline.SMOOTH_PID_OBJECTIVE)
    args = cli.build_parser().parse_args(["evaluate", "--smooth-pid", "--fixed-pid"])
    controllers = cli._controllers(args, command="evaluate")
    assert list(controllers) == ["PID", SMOOTH_PID_LABEL]
    torch.testing.assert_close(
        controllers[SMOOTH_PID_LABEL], baseline.fixed_pid_poles()
    )
