"""The shipped fixed-pole PID: valid data with its provenance, and it controls the vehicle far better
than an untuned pole set on the training distribution."""
import pytest
import torch

from torchrl_bier.envs import PIDConfig, fixed_pid_metadata, fixed_pid_poles, make_uuv_env, run_episodes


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
    k = 24  # episodes per controller, all three controllers in one batched run
    env = make_uuv_env("train", num_envs=3 * k, seed=123)
    candidates = torch.stack([fixed_pid_poles(), torch.full((18,), PIDConfig.tau_max),
                              torch.full((18,), PIDConfig.tau_min)])
    out = run_episodes(env, candidates.repeat_interleave(k, dim=0))
    tuned, slow, fast = out["norm_return"].reshape(3, k).mean(-1).tolist()
    assert tuned > slow + 0.1
    assert tuned > fast + 0.1
    # consistent with the score recorded at tuning time (other episodes: loose tolerance)
    assert tuned == pytest.approx(fixed_pid_metadata()["score"]["norm_return_mean"], abs=0.06)
