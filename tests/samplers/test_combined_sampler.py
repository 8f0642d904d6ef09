"""CombinedSampler (CER): the newest rows are always in the batch, the rest is uniform."""
import numpy as np
import pytest
import torch
from scipy import stats
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

from torchrl_bier.samplers import CombinedSampler
from torchrl_bier.writers import FlatteningWriter


def make_rb(capacity=1000, seed=0):
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(capacity), sampler=CombinedSampler(), writer=FlatteningWriter())
    rb.set_rng(torch.Generator().manual_seed(seed))
    return rb


def test_newest_always_in_batch_flat():
    rb = make_rb()
    start = 0
    for size in (10, 1, 37, 5):
        rb.extend(TensorDict({"id": torch.arange(start, start + size)}, [size]))
        start += size
        for _ in range(20):
            batch = rb.sample(16)
            assert batch.shape == (16,)
            assert int((batch["id"] == start - 1).sum()) >= 1


def test_newest_of_each_env_and_time_order():
    rb = make_rb()
    ids = torch.arange(3 * 4).view(3, 4)  # 3 envs, 4 steps
    index = rb.extend(TensorDict({"id": ids}, [3, 4]))
    assert index.shape == (3, 4)
    # stored time-major: step t of all envs before step t + 1
    assert rb.storage[:]["id"].tolist() == ids.t().reshape(-1).tolist()
    assert torch.equal(rb.sampler.newest, index[:, -1])
    for _ in range(50):
        got = set(rb.sample(8)["id"].tolist())
        assert {3, 7, 11} <= got


def test_rest_of_batch_is_uniform():
    rb = make_rb(capacity=500, seed=1)
    rb.extend(TensorDict({"id": torch.arange(500)}, [500]))
    draws = torch.cat([rb.sample(64)["id"] for _ in range(200)]).numpy()
    assert (draws == 499).sum() >= 200
    rest = draws[draws != 499]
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
