"""The headroom experiment (experiments/headroom.py): its adaptive pole schedules and a
tiny end-to-end run."""

import json
import math

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from experiments import headroom
from torchrl_bier.envs import fixed_pid_poles, make_uuv_env, run_episodes

SCHEDULES = headroom.SCHEDULES
A = torch.full((18,), 0.1)
B = torch.full((18,), 1.0)


def _td(**fields):
    n = len(next(iter(fields.values())))
    return TensorDict({k: torch.as_tensor(v) for k, v in fields.items()}, [n])


# ------------------------------------------------------------- (a) A == B == PID is the fixed PID
@pytest.mark.parametrize("schedule", SCHEDULES)
@pytest.mark.parametrize("param", [1, 0.05, 7])
def test_equal_sets_reproduce_the_fixed_pid(schedule, param):
    pid = fixed_pid_poles()
    env = make_uuv_env(
        "train", num_envs=3, seed=5, terminate_on_success=False, max_episode_steps=25
    )
    env.set_seed(5)
    ref = run_episodes(env, pid)
    env.set_seed(5)
    param = param if schedule == "time_switched" else min(param, 1.0)
    out = run_episodes(env, headroom.ScheduleController(schedule, pid, pid, param))
    assert set(out) == set(ref)
    for key in ref:
        # bitwise equal; NaN where both have it (the steady-state window of the
        # control-quality metrics starts after these 25 steps)
        torch.testing.assert_close(
            out[key], ref[key], rtol=0, atol=0, equal_nan=True, msg=key
        )


def test_the_search_vector_of_the_pid_decodes_to_the_pid():
    pid = fixed_pid_poles().double().numpy()
    for schedule in SCHEDULES:
        x = np.concatenate(
            [np.log(pid), np.log(pid), [headroom.param_bounds(schedule)[1]]]
        )
        c = headroom.controller_from(schedule, x)
        assert torch.equal(c.a, fixed_pid_poles()) and torch.equal(
            c.b, fixed_pid_poles()
        )


# --------------------------------------------------------------------------- (b) the time switch
def test_time_switch_uses_a_strictly_before_t():
    c = headroom.ScheduleController("time_switched", A, B, 5)
    td = c(_td(step_count=[[0], [4], [5], [6], [499]], e_l2=torch.zeros(5, 1)))
    expected = torch.stack([A, A, B, B, B])
    assert torch.equal(td["action"], expected)


def test_time_switch_in_the_env_follows_the_step_count():
    env = make_uuv_env(
        "train", num_envs=2, seed=0, terminate_on_success=False, max_episode_steps=12
    )
    c = headroom.ScheduleController("time_switched", A, B, 4)
    seen = []

    def policy(td):
        td = c(td)
        seen.append((td["step_count"].clone(), td["action"].clone()))
        return td

    run_episodes(env, policy)
    assert [int(s[0, 0]) for s, _ in seen] == list(range(12))
    for step, action in seen:
        assert torch.equal(action, (A if int(step[0, 0]) < 4 else B).expand(2, 18))


def test_per_row_parameters_with_repeat():
    # two rows (T = 2 and T = 10), each serving two envs, as in the DE objective
    c = headroom.ScheduleController(
        "time_switched", torch.stack([A, A]), torch.stack([B, B]), [2, 10], repeat=2
    )
    td = c(_td(step_count=[[3], [3], [3], [3]], e_l2=torch.zeros(4, 1)))
    assert torch.equal(td["action"], torch.stack([B, B, A, A]))
    assert headroom.decode_param("time_switched", [0.4, 1.6, 299.7, 500]).tolist() == [
        1,
        2,
        300,
        300,
    ]


# ---------------------------------------------------------------- (c) the e_L2 schedules, by hand
def test_error_switch_uses_a_above_the_threshold_and_b_at_or_below():
    c = headroom.ScheduleController("error_switched", A, B, 0.25)
    td = c(
        _td(
            e_l2=[[0.9], [0.2501], [0.25], [0.1], [0.0]],
            step_count=torch.zeros(5, 1, dtype=torch.long),
        )
    )
    assert torch.equal(td["action"], torch.stack([A, A, B, B, B]))
    assert c.mean_weight_a() == pytest.approx(0.4)


def test_smooth_schedule_interpolates_log_tau_with_e_over_e_plus_e0():
    a = torch.linspace(0.05, 3.0, 18)
    b = torch.full((18,), 0.5)
    c = headroom.ScheduleController("smooth", a, b, 0.1)
    e = [0.0, 0.1, 0.3, 10.0]
    td = c(_td(e_l2=[[v] for v in e], step_count=torch.zeros(4, 1, dtype=torch.long)))
    for row, ev in zip(td["action"], e, strict=True):
        s = ev / (ev + 0.1)  # 0, 1/2, 3/4, ~0.99
        expected = [
            math.exp(math.log(bj) + (math.log(aj) - math.log(bj)) * s)
            for aj, bj in zip(a.tolist(), b.tolist(), strict=True)
        ]
        assert row.tolist() == pytest.approx(expected, rel=1e-5)
    assert torch.equal(td["action"][0], b)  # e = 0: exactly B
    # e = e0: the geometric mean of A and B
    assert td["action"][1].tolist() == pytest.approx((a * b).sqrt().tolist(), rel=1e-5)


def test_invalid_controllers_are_refused():
    with pytest.raises(ValueError, match="schedule"):
        headroom.ScheduleController("nope", A, B, 1)
    with pytest.raises(ValueError, match="lie in"):
        headroom.ScheduleController("smooth", torch.full((18,), 5.0), B, 0.1)
    with pytest.raises(ValueError, match="shape"):
        headroom.ScheduleController("smooth", torch.ones(6), B, 0.1)


# ------------------------------------------------------------------------- (d) the --quick run
def test_quick_run_writes_the_json_and_the_table(tmp_path, capsys):
    record = headroom.main(
        [
            "--quick",
            "--out-dir",
            str(tmp_path),
            "--schedules",
            "time_switched,error_switched,smooth",
        ]
    )
    rec = json.loads((tmp_path / "headroom.json").read_text())
    md = (tmp_path / "headroom.md").read_text()
    assert (
        rec["controllers"].keys()
        == {"fixed_pid", *SCHEDULES}
        == record["controllers"].keys()
    )
    for key in (
        "budget",
        "settings",
        "date",
        "command",
        "machine",
        "cpu_time_s",
        "wall_time_s",
        "schedules",
    ):
        assert key in rec
    assert rec["settings"]["max_steps"] == 20 and rec["settings"]["scenarios"] == list(
        headroom.SCENARIOS
    )
    assert rec["controllers"]["fixed_pid"]["parameters"]["poles"] == pytest.approx(
        fixed_pid_poles().tolist(), abs=1e-6
    )
    for name in SCHEDULES:
        c = rec["controllers"][name]
        assert len(c["parameters"]["poles_a"]) == len(c["parameters"]["poles_b"]) == 18
        tr = c["train"]
        for key in (
            "norm_return",
            "minus_pid",
            "success_rate",
            "rmse_mean",
            "rmse_step_mean",
        ):
            assert key in tr
        lo, hi = tr["minus_pid"]["ci95"]
        assert lo <= tr["minus_pid"]["mean"] <= hi
        assert [s["structure"] for s in c["tuning"]["stages"]] == ["triple", "full"]
        assert set(c["scenarios"]) == set(headroom.SCENARIOS)
        assert "minus_pid" in c["scenarios"]["s6"]
        assert f"| {name} |" in md
    assert (
        "| controller | parameters | train norm. return [95% CI] | minus PID [95% CI] |"
        in md
    )
    assert not list(tmp_path.glob("*.tmp"))  # atomic writes leave no temporary file
    assert "summary:" in capsys.readouterr().out


def test_schedules_flag_takes_a_subset(tmp_path):
    rec = headroom.main(
        [
            "--quick",
            "--out-dir",
            str(tmp_path),
            "--schedules",
            "smooth",
            "--no-scenarios",
        ]
    )
    assert list(rec["controllers"]) == ["fixed_pid", "smooth"]
    assert rec["settings"]["scenarios"] == []
    with pytest.raises(SystemExit):
        headroom.main(["--quick", "--out-dir", str(tmp_path), "--schedules", "bogus"])


def test_docstring_examples():
    import doctest

    result = doctest.testmod(
        headroom, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE
    )
    assert result.attempted > 0 and result.failed == 0
