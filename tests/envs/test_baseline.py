"""The shipped fixed-pole PID: valid data with its provenance, and it controls the vehicle far better
than an untuned pole set on the training distribution."""
import pytest
import torch

from torchrl_bier.envs import PIDConfig, evaluate_controller, fixed_pid_metadata, fixed_pid_poles


def test_poles_and_metadata():
    poles = fixed_pid_poles()
    assert poles.shape == (18,) and poles.dtype == torch.float32
    assert fixed_pid_poles(torch.float64).dtype == torch.float64
    assert bool(((poles >= PIDConfig.tau_min) & (poles <= PIDConfig.tau_max)).all())
    meta = fixed_pid_metadata()
    for key in ("optimiser", "budget", "seed", "score", "date", "command"):
        assert key in meta
    assert "differential_evolution" in meta["optimiser"]
    assert 0.0 < meta["score"]["norm_return_mean"] <= 1.0


def test_tuned_poles_beat_untuned_ones_on_fresh_training_episodes():
    kw = dict(scenario="train", num_episodes=32, seed=123)
    tuned = evaluate_controller(fixed_pid_poles(), **kw)
    slow = evaluate_controller(torch.full((18,), PIDConfig.tau_max), **kw)
    fast = evaluate_controller(torch.full((18,), PIDConfig.tau_min), **kw)
    assert tuned["norm_return_mean"] > slow["norm_return_mean"] + 0.1
    assert tuned["norm_return_mean"] > fast["norm_return_mean"] + 0.1
    # consistent with the score recorded at tuning time (different episodes: loose tolerance)
    assert tuned["norm_return_mean"] == pytest.approx(fixed_pid_metadata()["score"]["norm_return_mean"], abs=0.08)
