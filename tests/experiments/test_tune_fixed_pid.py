"""The smooth fixed-PID option of experiments.tune_fixed_pid: the penalty against a naive
reference, the member scores DE sees, and a tiny tuning run that writes its record."""

import json

import pytest
import torch

from experiments import tune_fixed_pid
from experiments.tune_fixed_pid import (
    member_scores,
    smooth_bounds,
    smoothness_penalty,
    worst_mean,
)


def _naive_penalty(rate, bounds, lam):
    return lam * sum(max(0.0, r / b - 1.0) for r, b in zip(rate, bounds, strict=True))


def test_penalty_against_a_naive_sum_and_zero_within_the_bounds():
    bounds = smooth_bounds(50.0, 20.0)
    assert bounds.tolist() == [50.0, 50.0, 50.0, 20.0, 20.0, 20.0]
    g = torch.Generator().manual_seed(0)
    rate = 100 * torch.rand(5, 6, generator=g, dtype=torch.float64)
    got = smoothness_penalty(rate, bounds, 0.7)
    for i in range(5):
        want = _naive_penalty(rate[i].tolist(), bounds.tolist(), 0.7)
        assert float(got[i]) == pytest.approx(want, rel=1e-12)
    assert float(smoothness_penalty(bounds, bounds, 5.0)) == 0.0
    with pytest.raises(ValueError, match="bounds must be > 0"):
        smooth_bounds(0.0, 50.0)


def test_member_scores_subtract_the_penalty_of_each_member_s_mean_rate():
    args = tune_fixed_pid.build_parser().parse_args(["--smooth"])
    # 2 members x 3 episodes, member-major; member 0 is within the bounds on the mean
    # although one of its episodes is not
    rate = torch.zeros(6, 6, dtype=torch.float64)
    rate[:3, 0] = torch.tensor([10.0, 20.0, 90.0])  # mean 40 N: within 50 N
    rate[3:, 3] = torch.tensor([100.0, 100.0, 100.0])  # mean 100 N m: twice 50 N m
    out = {"norm_return": torch.full((6,), 0.9), "wrench_rate": rate}
    scores = member_scores(out, args, 2).reshape(2, 3).mean(-1)
    assert scores.tolist() == pytest.approx([0.9, 0.9 - 1.0])
    plain = tune_fixed_pid.build_parser().parse_args([])
    assert member_scores(out, plain, 2).tolist() == pytest.approx([0.9] * 6)


def test_worst_mean_against_a_naive_sort_per_dof():
    g = torch.Generator().manual_seed(1)
    rate = 100 * torch.rand(3, 10, 6, generator=g, dtype=torch.float64)
    for fraction, k in ((1.0, 10), (0.2, 2), (0.25, 3), (0.01, 1)):
        got = worst_mean(rate, fraction)
        assert got.shape == (3, 6)
        for m in range(3):
            for d in range(6):
                column = sorted(rate[m, :, d].tolist(), reverse=True)
                assert float(got[m, d]) == pytest.approx(sum(column[:k]) / k)
    assert torch.allclose(worst_mean(rate, 1.0), rate.mean(-2))
    for bad in (0.0, 1.5, -0.1):
        with pytest.raises(ValueError, match="fraction must be in"):
            worst_mean(rate, bad)


def test_smooth_worst_penalises_the_worst_episodes_not_the_mean():
    # member 0 is within 50 N on the mean (40 N) but its worst third is at 90 N
    rate = torch.zeros(6, 6, dtype=torch.float64)
    rate[:3, 0] = torch.tensor([10.0, 20.0, 90.0])
    out = {"norm_return": torch.full((6,), 0.9), "wrench_rate": rate}
    mean_args = tune_fixed_pid.build_parser().parse_args(["--smooth"])
    tail_args = tune_fixed_pid.build_parser().parse_args(
        ["--smooth", "--smooth-worst", "0.3"]
    )
    on_mean = member_scores(out, mean_args, 2).reshape(2, 3).mean(-1)
    on_tail = member_scores(out, tail_args, 2).reshape(2, 3).mean(-1)
    assert on_mean.tolist() == pytest.approx([0.9, 0.9])
    assert on_tail.tolist() == pytest.approx([0.9 - (90.0 / 50.0 - 1.0), 0.9])
    with pytest.raises(SystemExit):
        tune_fixed_pid.main(["--smooth", "--smooth-worst", "0"])


def test_smooth_needs_the_full_horizon_objective():
    with pytest.raises(SystemExit):
        tune_fixed_pid.main(["--smooth", "--objective", "training_return"])


def test_a_tiny_smooth_tuning_writes_a_separate_record(tmp_path, capsys):
    out = tmp_path / "fixed_pid_poles_smooth.json"
    record = tune_fixed_pid.main(
        [
            "--smooth",
            "--episodes=1",
            "--popsize=1",
            "--maxiter=1",
            "--refine-maxiter=0",
            "--final-episodes=2",
            "--finalists=1",
            "--time-budget=1",
            f"--out={out}",
        ]
    )
    saved = json.loads(out.read_text())
    assert saved["poles"] == record["poles"] and len(saved["poles"]) == 18
    assert saved["objective"] == "smooth"
    constraint = saved["smoothness_constraint"]
    assert constraint["bound_force_n"] == 50.0 and constraint["window_steps"] == [
        200,
        500,
    ]
    score = saved["score"]
    rate = [
        score[f"wrench_rate_{d}_mean"] for d in ("u", "v", "w", "phi", "theta", "psi")
    ]
    # --smooth-worst 1 (the default): the worst-episodes mean is the plain mean
    assert constraint["worst_fraction"] == 1.0
    assert rate == pytest.approx(
        [
            score[f"wrench_rate_{d}_worst"]
            for d in ("u", "v", "w", "phi", "theta", "psi")
        ]
    )
    assert constraint["meets_bound"] == all(r <= 50.0 for r in rate)
    pen = _naive_penalty(rate, [50.0] * 6, 1.0)
    assert score["smooth_objective"] == pytest.approx(score["norm_return_mean"] - pen)
    assert saved["constant_pole_comparison"]["objective_key"] == "smooth_objective"
    assert "max steady-state" in capsys.readouterr().out
