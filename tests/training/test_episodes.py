"""EpisodeTracker against a naive per-environment reference."""

import math

import torch
from tensordict import TensorDict

from torchrl_bier.training.episodes import EpisodeTracker


def _naive(reward, done, err, c2):
    """Reference: walk each env's stream step by step in plain Python."""
    out = []
    for i in range(reward.shape[0]):
        ret, sq, norm, n = 0.0, 0.0, 0.0, 0
        for t in range(reward.shape[1]):
            ret += float(reward[i, t])
            e = float(err[i, t])
            sq += e * e
            norm += math.exp(-((c2 * e) ** 2))
            n += 1
            if bool(done[i, t]):
                out.append((i, t, ret, n, math.sqrt(sq / n), norm / n))
                ret, sq, norm, n = 0.0, 0.0, 0.0, 0
    return out


def test_tracker_matches_naive_reference_across_batches():
    g = torch.Generator().manual_seed(0)
    n_env, steps = 5, 120
    reward = torch.rand(n_env, steps, generator=g)
    err = torch.rand(n_env, steps, generator=g) * 0.3
    done = torch.rand(n_env, steps, generator=g) < 0.05
    ref = _naive(reward, done, err, 10.0)
    tracker = EpisodeTracker(
        num_envs=n_env, error_key="e_l2", error_scale=10.0, success_key=None
    )
    got = []
    for lo in range(0, steps, 17):  # batches that cut episodes anywhere
        hi = min(lo + 17, steps)
        td = TensorDict(
            {
                "next": {
                    "reward": reward[:, lo:hi, None],
                    "done": done[:, lo:hi, None],
                    "e_l2": err[:, lo:hi, None],
                }
            },
            batch_size=[n_env, hi - lo],
        )
        got += tracker.update(td)
    # Order: both are per finishing step; compare as sets keyed by (return, length).
    ref_sorted = sorted(
        (round(r[2], 9), r[3], round(r[4], 9), round(r[5], 9)) for r in ref
    )
    got_sorted = sorted(
        (
            round(e["return"], 9),
            e["length"],
            round(e["rmse"], 9),
            round(e["norm_return"], 9),
        )
        for e in got
    )
    assert got_sorted == ref_sorted
    assert tracker.episodes == len(ref)
    assert [e["episode"] for e in got] == list(range(1, len(ref) + 1))


def test_tracker_state_dict_round_trip_continues_identically():
    g = torch.Generator().manual_seed(1)
    td = TensorDict(
        {
            "next": {
                "reward": torch.rand(2, 30, 1, generator=g),
                "done": torch.rand(2, 30, 1, generator=g) < 0.1,
            }
        },
        batch_size=[2, 30],
    )
    a = EpisodeTracker(num_envs=2, error_key=None, success_key=None)
    a.update(td[:, :10])
    b = EpisodeTracker(num_envs=2, error_key=None, success_key=None)
    b.load_state_dict(a.state_dict())
    assert a.update(td[:, 10:]) == b.update(td[:, 10:])


def test_tracker_rejects_wrong_env_count():
    import pytest

    tracker = EpisodeTracker(num_envs=3, error_key=None, success_key=None)
    td = TensorDict(
        {
            "next": {
                "reward": torch.zeros(2, 4, 1),
                "done": torch.zeros(2, 4, 1, dtype=torch.bool),
            }
        },
        batch_size=[2, 4],
    )
    with pytest.raises(ValueError, match="3 environments"):
        tracker.update(td)
    with pytest.raises(ValueError, match="num_envs"):
        EpisodeTracker(num_envs=0)
