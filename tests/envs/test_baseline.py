"""The shipped fixed-pole PIDs: valid data with its provenance, both records load, and the
full-horizon one controls the vehicle better than untuned and than the best constant pole sets."""

import pytest
import torch

from torchrl_bier.envs import (
    PIDConfig,
    fixed_pid_metadata,
    fixed_pid_poles,
    make_uuv_env,
    run_episodes,
)
from torchrl_bier.envs.baseline import FIXED_PID_FILES

PROVENANCE = (
    "objective",
    "optimiser",
    "budget",
    "seed",
    "score",
    "date",
    "command",
    "constant_pole_comparison",
)


@pytest.mark.parametrize("objective", sorted(FIXED_PID_FILES))
def test_poles_and_metadata(objective):
    poles = fixed_pid_poles(objective=objective)
    assert poles.shape == (18,) and poles.dtype == torch.float32
    assert fixed_pid_poles(torch.float64, objective=objective).dtype == torch.float64
    assert bool(((poles >= PIDConfig.tau_min) & (poles <= PIDConfig.tau_max)).all())
    meta = fixed_pid_metadata(objective)
    for key in PROVENANCE:
        assert key in meta
    assert (
        meta["objective"] == objective and "differential_evolution" in meta["optimiser"]
    )
    assert 0.0 < meta["score"]["norm_return_mean"] <= 1.0
    comparison = meta["constant_pole_comparison"]
    assert comparison["beats_every_constant"]
    key = comparison["objective_key"]
    tuned = next(r for r in comparison["rows"] if r["controller"] == "tuned")
    constants = [
        r for r in comparison["rows"] if r["controller"].startswith("constant")
    ]
    assert len(constants) == 9 and all(tuned[key] > r[key] for r in constants)


def test_default_record_is_the_full_horizon_one_and_bad_objective_raises():
    torch.testing.assert_close(
        fixed_pid_poles(), fixed_pid_poles(objective="full_horizon")
    )
    assert (
        fixed_pid_metadata()["previous"]["poles"] != fixed_pid_metadata()["poles"]
    )  # kept for reference
    with pytest.raises(ValueError, match="objective"):
        fixed_pid_poles(objective="terminating")


def test_tuned_poles_beat_untuned_ones_on_fresh_training_episodes():
    k = 24  # episodes per controller, all three controllers in one batched run
    env = make_uuv_env("train", num_envs=3 * k, seed=123)
    candidates = torch.stack(
        [
            fixed_pid_poles(),
            torch.full((18,), PIDConfig.tau_max),
            torch.full((18,), PIDConfig.tau_min),
        ]
    )
    out = run_episodes(env, candidates.repeat_interleave(k, dim=0))
    tuned, slow, fast = out["norm_return"].reshape(3, k).mean(-1).tolist()
    assert tuned > slow + 0.1
    assert tuned > fast + 0.1
    # consistent with the score recorded at tuning time (other episodes: loose tolerance)
    assert tuned == pytest.approx(
        fixed_pid_metadata()["score"]["norm_return_mean"], abs=0.03
    )


def test_full_horizon_pid_beats_the_best_constants_on_the_same_fresh_episodes():
    env = make_uuv_env("train", num_envs=32, seed=321, terminate_on_success=False)
    scores = {}
    for name, poles in (
        ("tuned", fixed_pid_poles()),
        ("0.3", torch.full((18,), 0.3)),
        ("0.5", torch.full((18,), 0.5)),
        ("1", torch.full((18,), 1.0)),
    ):
        env.set_seed(321)  # common random numbers
        scores[name] = float(run_episodes(env, poles)["norm_return"].mean())
    assert all(scores["tuned"] > v for k, v in scores.items() if k != "tuned"), scores
