"""The loss breakdown per phase and DoF (``experiments.loss_breakdown``)."""

import math

import pytest
import torch

from experiments import loss_breakdown as lb
from torchrl_bier.envs import fixed_pid_poles


def test_phase_masks_against_a_naive_loop():
    jump = torch.tensor([-1, 150, 450])
    masks = lb.phase_masks(jump, 500)
    for n, j in enumerate(jump.tolist()):
        for t in range(500):
            assert masks["all"][n, t]
            assert bool(masks["transient"][n, t]) == (t < 100)
            assert bool(masks["steady"][n, t]) == (t >= 200)
            after = j >= 0 and j <= t < j + 100
            assert bool(masks["after-change"][n, t]) == after


def test_phase_mean_is_the_mean_over_the_masked_steps():
    x = torch.arange(12.0).reshape(2, 6)
    mask = torch.tensor([[1, 1, 0, 0, 0, 0], [0, 0, 0, 0, 0, 0]], dtype=torch.bool)
    out = lb._phase_mean(x, mask)
    assert out[0] == 0.5 and math.isnan(out[1])
    e = torch.ones(2, 6, 3) * torch.tensor([1.0, 2.0, 3.0])
    torch.testing.assert_close(
        lb._phase_mean(e, mask)[0], torch.tensor([1.0, 2.0, 3.0], dtype=torch.float64)
    )


@pytest.fixture(scope="module")
def rows_of_the_pid_itself():
    lb.TABLE_SCENARIOS = ("baseline", "s6")  # keep it short
    try:
        return lb.breakdown("pid", fixed_pid_poles(), episodes=3, seed=0)
    finally:
        from torchrl_bier.envs.scenarios import TABLE_SCENARIOS

        lb.TABLE_SCENARIOS = TABLE_SCENARIOS


def test_the_tuned_pid_against_itself_loses_nothing(rows_of_the_pid_itself):
    rows = rows_of_the_pid_itself
    assert {(r["scenario"], r["phase"]) for r in rows} == {
        ("baseline", "all"),
        ("baseline", "transient"),
        ("baseline", "steady"),
        ("s6", "all"),
        ("s6", "transient"),
        ("s6", "steady"),
        ("s6", "after-change"),  # S6's current jumps; the baseline's does not
    }
    for r in rows:
        assert r["minus_tuned"] == 0.0
        assert all(r[f"d_abs_error_{d}"] == 0.0 for d in lb.DOFS)
        # against the better of the two PIDs, the tuned one is never ahead on "all"
        if r["phase"] == "all":
            assert r["minus_best_fixed"] <= 0.0


def test_write_gives_the_table_and_the_csv(
    rows_of_the_pid_itself, tmp_path, monkeypatch
):
    monkeypatch.setattr(lb, "OUT", tmp_path)
    table = lb.write("pid", rows_of_the_pid_itself, episodes=3, seed=0)
    assert table.count("\n") == len(rows_of_the_pid_itself) + 1
    assert (tmp_path / "pid.csv").read_text().count("\n") == len(
        rows_of_the_pid_itself
    ) + 1
    assert "after-change" in (tmp_path / "pid.md").read_text()
