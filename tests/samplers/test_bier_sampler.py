"""BIERSampler: split, memory ids, and the law of every recency rule (fixed seeds)."""

import numpy as np
import pytest
import torch
from scipy import stats
from tensordict import TensorDict
from torchrl.data import TensorDictReplayBuffer

from torchrl_bier.samplers import BIERSampler
from torchrl_bier.storages import BIERStorage
from torchrl_bier.writers import BIERWriter

P_MIN = 1e-3  # a correct sampler fails one of these tests with probability ~1e-3


def filled(n1: int, n2: int, *, cap1: int = None, sampler=None, seed: int = 0):
    """A buffer whose B1 holds n1 rows (stride 1) and B2 n2 rows (rewards increase: all
    admitted)."""
    cap1 = cap1 or n1
    storage = BIERStorage(
        sequential_capacity=cap1,
        optimistic_capacity=max(n2, 1),
        stride=1,
        reward_window=10,
        memories="both" if n2 else "sequential",
    )
    rb = TensorDictReplayBuffer(
        storage=storage, sampler=sampler or BIERSampler(), writer=BIERWriter()
    )
    rb.set_rng(torch.Generator().manual_seed(seed))
    total = max(n1, n2)
    # rows: B1 keeps all (stride 1, FIFO beyond cap1); B2 keeps the last n2 (increasing rewards)
    rb.extend(
        TensorDict(
            {
                "id": torch.arange(total),
                ("next", "reward"): torch.arange(total, dtype=torch.float32).unsqueeze(
                    -1
                ),
            },
            [total],
        )
    )
    return rb


def ages_of(rb, batch) -> torch.Tensor:
    seq = rb.storage.sequential
    b1 = batch["memory"] == 0
    return (seq.cursor - 1 - batch["index"][b1]) % seq.capacity


def draw(rb, batch_size, repeats):
    return torch.cat([rb.sample(batch_size)["index"] for _ in range(repeats)])


def test_split_memory_ids_and_shuffle():
    rb = filled(1000, 200, sampler=BIERSampler(recency="uniform"))
    batch = rb.sample(256)
    assert batch.shape == (256,)
    mem = batch["memory"]
    assert int((mem == 1).sum()) == 128 and int((mem == 0).sum()) == 128
    cap1 = rb.storage.sequential.capacity
    assert torch.equal(mem == 1, batch["index"] >= cap1)
    # the ids come back from the right memory: B2 holds the last 200 rows
    assert bool((batch["id"][mem == 1] >= 800).all())
    # rows are shuffled: the memories are interleaved, not two blocks
    changes = int((mem[1:] != mem[:-1]).sum())
    assert changes > 64
    # a configurable split
    rb.sampler.optimistic_fraction = 0.25
    assert int((rb.sample(256)["memory"] == 1).sum()) == 64


def test_b1_fills_in_while_b2_holds_too_few():
    rb = filled(1000, 0)
    storage = rb.storage
    assert rb.sampler.split(256, 1000, 3) == (253, 3)
    assert rb.sampler.split(256, 0, 50) == (0, 256)
    assert int((rb.sample(256)["memory"] == 0).sum()) == 256
    # B2 only: the whole batch from B2
    only2 = BIERStorage(
        sequential_capacity=10, optimistic_capacity=100, memories="optimistic"
    )
    rb2 = TensorDictReplayBuffer(
        storage=only2, sampler=BIERSampler(), writer=BIERWriter()
    )
    rb2.extend(TensorDict({("next", "reward"): torch.arange(50.0).unsqueeze(-1)}, [50]))
    assert int((rb2.sample(64)["memory"] == 1).sum()) == 64
    assert len(storage.sequential) == 1000


def test_b2_is_uniform():
    rb = filled(2000, 300, sampler=BIERSampler(recency="uniform"))
    cap1 = rb.storage.sequential.capacity
    idx = draw(rb, 512, 40)
    b2 = (idx[idx >= cap1] - cap1).numpy()
    counts = np.bincount(b2, minlength=300)
    assert len(b2) == 40 * 256
    assert stats.chisquare(counts).pvalue > P_MIN


def test_uniform_recency_is_uniform_over_b1():
    rb = filled(5000, 0, sampler=BIERSampler(recency="uniform"))
    ages = ((rb.storage.sequential.cursor - 1 - draw(rb, 1000, 20)) % 5000).numpy()
    counts = np.bincount(ages // 250, minlength=20)
    assert stats.chisquare(counts).pvalue > P_MIN


@pytest.mark.parametrize("progress", [0.0, 0.5, 1.0])
def test_ere_is_uniform_over_its_window(progress):
    n, c_min, eta = 20_000, 100, 0.996
    sampler = BIERSampler(recency="ere", ere_c_min=c_min, ere_eta=eta)
    sampler.set_progress(progress)
    rb = filled(n, 0, sampler=sampler)
    window = max(int(n * eta ** (progress * 1000)), c_min)
    assert sampler.ere_window(n) == min(window, n)
    ages = ((rb.storage.sequential.cursor - 1 - draw(rb, 1000, 20)) % n).numpy()
    assert ages.max() < window
    counts = np.bincount(ages * 10 // window, minlength=10)
    assert stats.chisquare(counts).pvalue > P_MIN
    assert ages.max() >= 0.95 * window


def test_ere_counts_updates_between_extends():
    sampler = BIERSampler(recency="ere", ere_c_min=10)
    rb = filled(10_000, 0, sampler=sampler)
    data = TensorDict(
        {"id": torch.zeros(1, dtype=torch.long), ("next", "reward"): torch.zeros(1, 1)},
        [1],
    )
    for _ in range(4):  # a period of 4 updates
        rb.sample(8)
    rb.extend(data.clone())
    windows = []
    for _ in range(4):
        rb.sample(8)
        windows.append(sampler.ere_window(len(rb.storage.sequential)))
    n = len(rb.storage.sequential)
    assert windows == [max(int(n * 0.996 ** (k * 1000 / 4)), 10) for k in (1, 2, 3, 4)]


def test_exponential_matches_truncated_geometric():
    n, half_life = 4000, 300.0
    rb = filled(
        n,
        0,
        sampler=BIERSampler(recency="exponential", exponential_half_life=half_life),
    )
    ages = ((rb.storage.sequential.cursor - 1 - draw(rb, 1000, 30)) % n).numpy()
    pmf = 2.0 ** (-np.arange(n) / half_life)
    pmf /= pmf.sum()
    edges = np.array([0, 50, 100, 200, 300, 450, 600, 800, 1000, 1300, 1700, n])
    expected = np.array(
        [pmf[a:b].sum() for a, b in zip(edges[:-1], edges[1:], strict=True)]
    ) * len(ages)
    observed = np.histogram(ages, bins=edges)[0]
    assert stats.chisquare(observed, expected).pvalue > P_MIN
    # median of the law: about one half-life
    assert abs(np.median(ages) - half_life) < 0.05 * half_life


def test_slices_are_contiguous_recent_runs():
    n, length, window = 5000, 8, 1200
    sampler = BIERSampler(
        recency="slices", slice_len=length, slice_window=window, shuffle=False
    )
    rb = filled(n, 0, sampler=sampler)
    starts = []
    for _ in range(30):
        batch = rb.sample(256)
        ids = batch["id"].view(-1, length)
        assert bool(
            (ids.diff(dim=1) == 1).all()
        )  # successive transitions, oldest first
        ages = (n - 1 - ids).numpy()
        assert ages.max() < window
        starts.append(ages[:, 0])
    starts = np.concatenate(starts)
    counts = np.bincount(
        (starts - (length - 1)) * 12 // (window - length + 1), minlength=12
    )
    assert stats.chisquare(counts).pvalue > P_MIN


def test_b1_ring_ages_follow_the_cursor():
    # B1 wrapped around: ages are counted from the newest row, not from slot 0
    rb = filled(
        3000,
        0,
        cap1=1000,
        sampler=BIERSampler(recency="exponential", exponential_half_life=50.0),
    )
    batch = rb.sample(2000)
    assert float(batch["id"].float().median()) > 2900
    assert int(batch["id"].max()) == 2999


def test_rng_reproducibility_and_bad_input():
    a, b = filled(500, 50, seed=3), filled(500, 50, seed=3)
    assert torch.equal(a.sample(64)["index"], b.sample(64)["index"])
    for kwargs, name in [
        (dict(optimistic_fraction=1.5), "optimistic_fraction"),
        (dict(recency="lifo"), "recency"),
        (dict(ere_eta=0.0), "ere_eta"),
        (dict(ere_c_min=0), "ere_c_min"),
        (dict(exponential_half_life=-1.0), "exponential_half_life"),
        (dict(slice_len=0), "slice_len"),
        (dict(slice_window=0), "slice_window"),
    ]:
        with pytest.raises(ValueError, match=name):
            BIERSampler(**kwargs)
    with pytest.raises(ValueError, match="fraction"):
        BIERSampler().set_progress(2.0)
    empty = TensorDictReplayBuffer(
        storage=BIERStorage(sequential_capacity=10),
        sampler=BIERSampler(),
        writer=BIERWriter(),
    )
    with pytest.raises(RuntimeError, match="empty"):
        empty.sample(4)
    with pytest.raises(ValueError, match="batch_size"):
        a.sample(0)


def test_slices_are_shuffled_by_default():
    rb = filled(
        5000, 0, sampler=BIERSampler(recency="slices", slice_len=8, slice_window=1000)
    )
    ids = rb.sample(256)["id"]
    # in a shuffled batch few neighbours are successive transitions (runs would give 7 of 8)
    assert int((ids.diff() == 1).sum()) < 32
