"""CombinedSampler (CER): the new steps enter the batches in time order, the rest is uniform."""

import numpy as np
import pytest
import torch
from scipy import stats
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

from torchrl_bier.samplers import CombinedSampler
from torchrl_bier.samplers.combined import forced_steps
from torchrl_bier.writers import FlatteningWriter


def make_rb(capacity=1000, seed=0):
    rb = TensorDictReplayBuffer(
        storage=LazyTensorStorage(capacity),
        sampler=CombinedSampler(),
        writer=FlatteningWriter(),
    )
    rb.set_rng(torch.Generator().manual_seed(seed))
    return rb


def forced_order(rb, ids_by_step, num_samples, batch_size=16):
    """For each new step (list of ids), the samples whose batch holds all its ids."""
    hits = [[] for _ in ids_by_step]
    for k in range(num_samples):
        got = set(rb.sample(batch_size)["id"].tolist())
        for t, ids in enumerate(ids_by_step):
            if set(ids) <= got:
                hits[t].append(k)
    return hits


@pytest.mark.parametrize(
    "steps,period", [(40, 40), (40, 20), (40, 100), (40, 7), (1, 5)]
)
def test_new_steps_enter_in_time_order_flat(steps, period):
    rb = make_rb(capacity=100_000)
    rb.extend(
        TensorDict({"id": torch.arange(50_000)}, [50_000])
    )  # old data: random hits are rare
    rb.extend(TensorDict({"id": torch.arange(50_000, 50_000 + steps)}, [steps]))
    rb.sampler.set_period(period)
    ids = [[50_000 + t] for t in range(steps)]
    hits = forced_order(rb, ids, period, batch_size=max(16, -(-steps // period)))
    for t in range(steps):
        # every new transition is in the samples k with floor(k T / K) <= t < floor((k + 1) T / K)
        expected = [
            k for k in range(period) if t in range(*forced_steps(k, steps, period))
        ]
        assert expected, "every step is forced at least once"
        assert set(expected) <= set(hits[t])
        assert (
            len(hits[t]) <= len(expected) + 2
        )  # no other sample holds it (up to rare uniform hits)


def test_all_envs_of_a_step_together_and_defaults_without_set_period():
    rb = make_rb(capacity=100_000)
    rb.extend(TensorDict({"id": torch.arange(60_000)}, [60_000]))
    ids = torch.arange(60_000, 60_000 + 3 * 10).view(3, 10)  # 3 envs, 10 steps
    index = rb.extend(TensorDict({"id": ids}, [3, 10]))
    assert index.shape == (3, 10)
    # stored time-major: step t of all envs before step t + 1
    assert rb.storage[60_000:60_030]["id"].tolist() == ids.t().reshape(-1).tolist()
    # no set_period: K = T in the first period... but this is the second extend with 0 samples
    # in between, so K = T too
    assert rb.sampler.period == 10
    hits = forced_order(rb, [ids[:, t].tolist() for t in range(10)], 10)
    for t in range(10):
        assert t in hits[t]
    # 13 samples came after that extend: the next period's default K is 13, and samples wrap around
    for _ in range(3):
        rb.sample(16)
    more = torch.arange(70_000, 70_000 + 3 * 26).view(3, 26)
    rb.extend(TensorDict({"id": more}, [3, 26]))
    assert rb.sampler.period == 13
    hits = forced_order(rb, [more[:, t].tolist() for t in range(26)], 26)
    for t in range(26):
        assert (
            t // 2 in hits[t] and 13 + t // 2 in hits[t]
        )  # two steps per sample, then again


def test_old_newest_row_only_behaviour_is_gone():
    rb = make_rb(capacity=100_000)
    rb.extend(TensorDict({"id": torch.arange(50_000)}, [50_000]))
    rb.extend(TensorDict({"id": torch.arange(50_000, 50_500)}, [500]))
    rb.sampler.set_period(250)
    batches = [set(rb.sample(16)["id"].tolist()) for _ in range(250)]
    holding_last = sum(50_499 in b for b in batches)
    assert holding_last <= 3  # forced once (the last sample), not into every batch
    assert all(any(i in b for b in batches) for i in range(50_000, 50_500))


def test_forced_rows_capped_at_batch_size():
    rb = make_rb(capacity=10_000)
    rb.extend(TensorDict({"id": torch.arange(8 * 50).view(8, 50)}, [8, 50]))
    rb.sampler.set_period(5)  # 10 steps x 8 envs = 80 forced rows per sample
    batch = rb.sample(32)
    assert batch.shape == (32,) and len(set(batch["id"].tolist())) == 32


def test_state_round_trip_continues_the_period(tmp_path):
    rb = make_rb(capacity=1000)
    rb.extend(TensorDict({"id": torch.arange(300).view(3, 100)}, [3, 100]))
    rb.sampler.set_period(40)
    for _ in range(7):
        rb.sample(8)
    other = make_rb(capacity=1000)
    other.load_state_dict(rb.state_dict())
    third = make_rb(capacity=1000)
    rb.dumps(tmp_path / "rb")
    third.loads(tmp_path / "rb")
    for copy in (other, third):
        assert copy.sampler.samples_since_extend == 7 and copy.sampler.period == 40
        assert torch.equal(copy.sampler.forced_rows(), rb.sampler.forced_rows())


def test_rest_of_batch_is_uniform():
    rb = make_rb(capacity=500, seed=1)
    rb.extend(TensorDict({"id": torch.arange(500)}, [500]))
    rb.sampler.set_period(
        200
    )  # 200 samples over 500 new steps: 2 or 3 forced rows per batch
    draws = torch.cat([rb.sample(64)["id"] for _ in range(200)]).numpy()
    rest = draws.reshape(200, 64)
    # drop the forced rows of each batch (rows [floor(k T / K), floor((k + 1) T / K)))
    forced = [forced_steps(k, 500, 200) for k in range(200)]
    keep = []
    for k, (lo, hi) in enumerate(forced):
        row = list(rest[k])
        for f in range(lo, hi):
            row.remove(f)
        keep.extend(row)
    rest = np.array(keep)
    counts = np.bincount(rest // 50, minlength=10)[:10]
    expected = np.full(10, 50.0)
    expected[-1] = 49.0
    expected *= len(rest) / expected.sum()
    assert stats.chisquare(counts, expected).pvalue > 1e-3


def test_bad_input():
    rb = make_rb()
    with pytest.raises(RuntimeError, match="empty"):
        rb.sample(4)
    rb.extend(TensorDict({"id": torch.arange(5)}, [5]))
    with pytest.raises(ValueError, match="batch_size"):
        rb.sample(0)
