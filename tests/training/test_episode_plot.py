"""One evaluation episode, step by step (``episode_traces``), and its picture (``plot_episode``,
``torchrl-bier plot episode``)."""

import struct

import numpy as np
import pytest

from torchrl_bier import cli
from torchrl_bier.envs.baseline import fixed_pid_poles
from torchrl_bier.envs.metrics import evaluate_controller
from torchrl_bier.envs.pid import PIDConfig
from torchrl_bier.envs.simulator_pid import simulator_pid_controller
from torchrl_bier.training.evaluation import episode_traces, policy_controller
from torchrl_bier.training.plots import plot_episode
from torchrl_bier.training.policies import load_shipped_policy


def _png_size(path):
    with open(path, "rb") as f:
        head = f.read(24)
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", head[16:24])


def test_the_trace_is_episode_index_of_the_evaluation():
    out = evaluate_controller(fixed_pid_poles(), scenario="s3", num_episodes=3, seed=5)
    tr = episode_traces(
        {"PID": fixed_pid_poles()}, scenario="s3", seed=5, num_episodes=3, index=2
    )["PID"]
    assert tr["errors"].shape == (500, 6) and tr["wrench"].shape == (500, 6)
    assert tr["norm_return"] == pytest.approx(float(out["norm_return"][2]), rel=1e-6)
    assert tr["time_to_success"] == int(out["time_to_success"][2])
    np.testing.assert_allclose(
        tr["e_l2"], np.linalg.norm(tr["errors"], axis=1), rtol=1e-5
    )
    # a fixed PID applies its poles at every step
    np.testing.assert_allclose(
        tr["poles"], np.broadcast_to(fixed_pid_poles().numpy(), (500, 18)), rtol=1e-6
    )
    assert tr["dt"] == 0.05 and tr["success_threshold"] == 0.05


def test_a_learned_policy_s_poles_are_read_back_in_seconds():
    actor, cfg, _ = load_shipped_policy("uuv-bier")
    assert cfg.normalize_observation  # the poles come back through the inverse map
    tr = episode_traces(
        {"learned": policy_controller(actor, cfg)}, scenario="s1", max_steps=15
    )["learned"]
    poles = tr["poles"]
    assert poles.shape == (15, 18)
    lo, hi = PIDConfig.tau_min, PIDConfig.tau_max
    assert (poles >= lo - 1e-6).all() and (poles <= hi + 1e-6).all()
    assert np.ptp(poles, axis=0).max() > 1e-3  # the policy moves its poles
    with pytest.raises(ValueError, match="index must be an integer <= 0"):
        episode_traces({"PID": fixed_pid_poles()}, num_episodes=1, index=1)


def test_plot_episode_draws_every_controller_also_without_poles(tmp_path):
    traces = episode_traces(
        {"PID": fixed_pid_poles(), "simulator PID": simulator_pid_controller()},
        scenario="s4",
        max_steps=30,
    )
    assert traces["simulator PID"]["poles"] is None
    assert traces["simulator PID"]["wrench"].shape == (30, 6)
    assert not np.allclose(traces["PID"]["wrench"], traces["simulator PID"]["wrench"])
    out = plot_episode(traces, str(tmp_path / "sub" / "ep.png"), title="t")
    assert _png_size(out) == (1600, 1500)
    with pytest.raises(ValueError, match="at least one controller"):
        plot_episode({}, str(tmp_path / "none.png"))


def test_cli_plot_episode_writes_the_png(tmp_path, capsys):
    out = tmp_path / "episode.png"
    argv = ["plot", "episode", "--fixed-pid", "--scenario", "s1", "--out", str(out)]
    assert cli.main(argv) == 0
    assert f"plot written to {out}" in capsys.readouterr().out
    assert _png_size(out) == (1600, 1500)
