"""B1's trajectory sequences (``recency="sequences"``) against a naive reference.

The reference keeps, for every trajectory, the ids of its rows that B1 stores (every
``stride``-th step), and which of them are still in B1's ring. A correct run is a piece of one
trajectory's stored rows, successive, ending at the run's newest row.
"""

import random
import zlib
from collections import defaultdict, deque

import pytest
import torch
from scipy import stats
from tensordict import TensorDict
from torchrl.data import TensorDictReplayBuffer

from torchrl_bier.samplers import BIERSampler
from torchrl_bier.samplers.recency import (
    exponential_age_pmf,
    sample_ages_exponential,
    sample_trajectory_runs,
)
from torchrl_bier.storages import BIERStorage
from torchrl_bier.writers import BIERWriter

P_MIN = 1e-3


class Reference:
    """Naive B1: a FIFO of stored ids, and each trajectory's stored ids in order."""

    def __init__(self, cap: int, stride: int):
        self.b1 = deque(maxlen=cap)
        self.stride = stride
        self.count = defaultdict(int)
        self.stored = defaultdict(list)  # trajectory -> stored ids, oldest first
        self.traj_of = {}

    def feed(self, row_id: int, traj) -> None:
        if self.count[traj] % self.stride == 0:
            self.b1.append(row_id)
            self.stored[traj].append(row_id)
            self.traj_of[row_id] = traj
        self.count[traj] += 1

    def expected_run(self, newest: int, length: int) -> list[int]:
        """The ``length`` stored rows of ``newest``'s trajectory ending at it, still in B1."""
        rows = self.stored[self.traj_of[newest]]
        i = rows.index(newest)
        live = set(self.b1)
        run = [newest]
        j = i - 1
        while len(run) < length and j >= 0 and rows[j] in live:
            run.insert(0, rows[j])
            j -= 1
        return run


class VehicleStream:
    """``num_envs`` vehicles stepping together, episodes ending at random (partial resets)."""

    def __init__(self, num_envs: int, seed: int, p_done: float = 0.03):
        self.rng = random.Random(seed)
        self.num_envs = num_envs
        self.p_done = p_done
        self.next_id = 0
        self.traj = list(range(num_envs))  # collector-like ids
        self.next_traj = num_envs
        self.segment = 0  # bumps at a resume: new collector, ids restart

    def chunk(self, steps: int, ref: Reference, with_traj: bool) -> TensorDict:
        ids = torch.zeros(self.num_envs, steps, dtype=torch.long)
        traj = torch.zeros(self.num_envs, steps, dtype=torch.long)
        done = torch.zeros(self.num_envs, steps, 1, dtype=torch.bool)
        for t in range(steps):
            for e in range(self.num_envs):
                ids[e, t] = self.next_id
                traj[e, t] = self.traj[e]
                ref.feed(self.next_id, (self.segment, self.traj[e]))
                self.next_id += 1
                if self.rng.random() < self.p_done:
                    done[e, t] = True
                    self.traj[e] = self.next_traj
                    self.next_traj += 1
        td = TensorDict(
            {
                "id": ids,
                ("next", "reward"): torch.randn(self.num_envs, steps, 1),
                ("next", "done"): done,
            },
            [self.num_envs, steps],
        )
        if with_traj:
            td["collector", "traj_ids"] = traj
        return td

    def restart(self) -> None:
        """A new collector: every episode restarts and the trajectory ids start again at 0."""
        self.segment += 1
        self.traj = list(range(self.num_envs))
        self.next_traj = self.num_envs


def make_buffer(
    cap: int, stride: int, length: int, cap2: int = 16, **sampler_kwargs
) -> TensorDictReplayBuffer:
    storage = BIERStorage(
        sequential_capacity=cap,
        optimistic_capacity=cap2,
        stride=stride,
        reward_window=50,
    )
    sampler = BIERSampler(
        recency="sequences", sequence_length=length, shuffle=False, **sampler_kwargs
    )
    rb = TensorDictReplayBuffer(storage=storage, sampler=sampler, writer=BIERWriter())
    rb.set_rng(torch.Generator().manual_seed(0))
    return rb


def draw_runs(rb, num: int, length: int, seed: int, half_life: float = 200.0):
    storage = rb.storage
    n = len(storage.sequential)
    g = torch.Generator().manual_seed(seed)
    numbers, previous = storage.trajectory_links()
    slots, runs = sample_trajectory_runs(
        num,
        n=n,
        cursor=storage.sequential.cursor,
        capacity=storage.sequential.capacity,
        numbers=numbers,
        previous=previous,
        length=length,
        sample_ages=lambda k: sample_ages_exponential(
            k, n, half_life=half_life, generator=g
        ),
    )
    ids = storage.get(slots)["id"]
    return slots, runs, ids


def check_runs(
    ref: Reference, runs: torch.Tensor, ids: torch.Tensor, length: int
) -> int:
    """Every run is the expected piece of one trajectory; the last one may be cut (oldest kept)."""
    live = set(ref.b1)
    assert (
        set(ids.tolist()) <= live
    )  # only rows B1 holds now: none unwritten, none overwritten
    groups = defaultdict(list)
    for r, i in zip(runs.tolist(), ids.tolist(), strict=True):
        groups[r].append(i)
    last = max(groups)
    short = 0
    for r, rows in groups.items():
        if r == last:
            seq = ref.stored[ref.traj_of[rows[0]]]
            i = seq.index(rows[0])
            assert rows == seq[i : i + len(rows)]
            continue
        expected = ref.expected_run(rows[-1], length)
        assert rows == expected
        short += len(rows) < length
    return short


@pytest.mark.parametrize(
    "num_envs,with_traj", [(1, False), (1, True), (6, False), (6, True)]
)
@pytest.mark.parametrize("stride", [1, 2])
def test_runs_follow_one_trajectory(num_envs, with_traj, stride):
    seed = zlib.crc32(f"{num_envs}-{with_traj}-{stride}".encode())
    rng = random.Random(seed)
    cap, length = 400, 6
    rb = make_buffer(cap, stride, length)
    ref = Reference(cap, stride)
    stream = VehicleStream(num_envs, seed)
    for _ in range(30):  # several extends, the ring wraps, episodes end at random
        rb.extend(stream.chunk(rng.randint(1, 40), ref, with_traj))
        assert rb.storage.sequential.read_in_order()["id"].tolist() == list(ref.b1)
        _, runs, ids = draw_runs(rb, 256, length, seed=rng.randint(0, 10**6))
        check_runs(ref, runs, ids, length)


def test_sampler_batch_is_the_runs_and_exact_size():
    rb = make_buffer(500, 2, 8, cap2=300)
    ref = Reference(500, 2)
    stream = VehicleStream(4, seed=3, p_done=0.05)
    for _ in range(10):
        rb.extend(stream.chunk(50, ref, with_traj=True))
    gen_state = rb._rng.get_state()
    batch = rb.sample(256)
    assert batch.shape == (256,)
    b1 = batch["memory"] == 0
    assert int(b1.sum()) == 128
    # the sampler's B1 rows are the pure function's runs, drawn with the same generator
    storage = rb.storage
    n = len(storage.sequential)
    g = torch.Generator()
    g.set_state(gen_state)
    numbers, previous = storage.trajectory_links()
    slots, runs = sample_trajectory_runs(
        128,
        n=n,
        cursor=storage.sequential.cursor,
        capacity=storage.sequential.capacity,
        numbers=numbers,
        previous=previous,
        length=8,
        sample_ages=lambda k: sample_ages_exponential(
            k, n, half_life=rb.sampler.exponential_half_life, generator=g
        ),
    )
    assert torch.equal(batch["index"][b1], slots)
    short = check_runs(ref, runs, storage.get(slots)["id"], 8)
    assert short <= 16  # runs cut by a trajectory start are few with 5 % resets


def test_partly_filled_memory_and_short_trajectories():
    # 30 rows in a memory of 1000, trajectories of 1 to 4 steps: runs are short, the batch is exact
    rb = make_buffer(1000, 1, 8)
    ref = Reference(1000, 1)
    stream = VehicleStream(3, seed=4, p_done=0.4)
    rb.extend(stream.chunk(10, ref, with_traj=False))
    assert len(rb.storage.sequential) == 30
    for seed in range(20):
        slots, runs, ids = draw_runs(rb, 256, 8, seed=seed, half_life=10.0)
        assert slots.numel() == 256 and bool((slots < 30).all())
        check_runs(ref, runs, ids, 8)
    batch = rb.sample(256)
    assert batch.shape == (256,) and set(
        batch["id"][batch["memory"] == 0].tolist()
    ) <= set(ref.b1)


def test_one_long_trajectory_across_the_ring():
    # a single trajectory longer than the ring: runs never reach rows that were overwritten
    rb = make_buffer(50, 2, 10)
    ref = Reference(50, 2)
    stream = VehicleStream(1, seed=5, p_done=0.0)
    for _ in range(7):
        rb.extend(stream.chunk(37, ref, with_traj=False))
        for seed in range(5):
            _, runs, ids = draw_runs(rb, 64, 10, seed=seed, half_life=20.0)
            check_runs(ref, runs, ids, 10)


@pytest.mark.parametrize("weighting", ["exponential", "window"])
def test_newest_row_ages_follow_the_weighting(weighting):
    n, half_life, window = 3000, 400.0, 700
    rb = make_buffer(
        n,
        1,
        4,
        sequence_weighting=weighting,
        exponential_half_life=half_life,
        sequence_window=window,
    )
    ref = Reference(n, 1)
    stream = VehicleStream(
        3, seed=6, p_done=0.0
    )  # no trajectory starts near the ages drawn
    rb.extend(stream.chunk(n // 3, ref, with_traj=True))
    storage = rb.storage
    seq = storage.sequential
    ages = []
    for _ in range(60):
        index = rb.sample(256)["index"]
        b1 = index[index < seq.capacity]
        # without shuffle the runs are blocks of 4 (all trajectories are long): the 4th
        # row is the newest
        newest = b1.view(-1, 4)[:, -1]
        ages.append((seq.cursor - 1 - newest) % seq.capacity)
    ages = torch.cat(ages)
    if weighting == "exponential":
        pmf = exponential_age_pmf(n, half_life=half_life)
    else:
        pmf = torch.zeros(n, dtype=torch.float64)
        pmf[:window] = 1.0 / window
    # 20 bins of (nearly) equal probability
    cdf = pmf.cumsum(0)
    edges = torch.searchsorted(cdf, torch.linspace(0, 1, 21)[1:-1].double())
    bins = torch.bucketize(ages, edges, right=True)
    observed = torch.bincount(bins, minlength=20).double()
    probs = torch.tensor(
        [
            float(pmf[lo:hi].sum())
            for lo, hi in zip([0, *edges.tolist()], [*edges.tolist(), n], strict=True)
        ],
        dtype=torch.float64,
    )
    # scipy checks that both sums agree to 1e-8: the pmf's sum, exactly 1 only up to rounding
    expected = probs / probs.sum() * ages.numel()
    assert int(observed.sum()) == ages.numel()
    assert stats.chisquare(observed.numpy(), expected.numpy()).pvalue > P_MIN
    if weighting == "window":
        assert int(ages.max()) < window


def test_resume_mid_trajectory_restarts_the_phase(tmp_path):
    """Checkpoint with open trajectories at an odd phase, restore, new collector (ids from 0)."""
    stride, cap = 3, 300
    rb = make_buffer(cap, stride, 5)
    ref = Reference(cap, stride)
    stream = VehicleStream(4, seed=7, p_done=0.02)
    for _ in range(3):
        rb.extend(
            stream.chunk(13, ref, with_traj=True)
        )  # 39 steps: most phases are odd
    rb.dumps(tmp_path / "rb")
    restored = make_buffer(cap, stride, 5)
    restored.loads(tmp_path / "rb")
    restored.storage.end_trajectories()  # what the trainer does on resume
    stream.restart()
    for _ in range(4):
        restored.extend(stream.chunk(11, ref, with_traj=True))
    assert restored.storage.sequential.read_in_order()["id"].tolist() == list(ref.b1)
    # runs never join a trajectory from before the resume with one after it
    _, runs, ids = draw_runs(restored, 512, 5, seed=1, half_life=100.0)
    check_runs(ref, runs, ids, 5)


def test_without_end_trajectories_an_old_id_would_continue():
    # the failure the call prevents: the same collector id after a resume continues the old phase
    rb = make_buffer(100, 2, 4)
    td = TensorDict(
        {
            "id": torch.arange(3),
            ("next", "reward"): torch.zeros(3, 1),
            ("collector", "traj_ids"): torch.zeros(3, dtype=torch.long),
        },
        [3],
    )
    rb.extend(td)  # positions 0, 1, 2 of trajectory 0: kept 0 and 2, phase 1 now
    again = td.clone()
    again["id"] = torch.arange(3, 6)
    continued = make_buffer(100, 2, 4)
    continued.load_state_dict(rb.state_dict())
    continued.extend(
        again.clone()
    )  # positions 3, 4, 5 of the old trajectory: only 4 kept
    assert continued.storage.sequential.read_in_order()["id"].tolist() == [0, 2, 4]
    fresh = make_buffer(100, 2, 4)
    fresh.load_state_dict(rb.state_dict())
    fresh.storage.end_trajectories()
    fresh.extend(again.clone())  # positions 0, 1, 2 of a new trajectory: 0 and 2 kept
    assert fresh.storage.sequential.read_in_order()["id"].tolist() == [0, 2, 3, 5]
    numbers, _ = fresh.storage.trajectory_links()
    assert numbers[:4].tolist() == [0, 0, 1, 1]  # the new trajectory got a new number


def test_links_survive_state_dict_round_trip(tmp_path):
    rb = make_buffer(200, 2, 6)
    ref = Reference(200, 2)
    stream = VehicleStream(3, seed=8)
    for _ in range(5):
        rb.extend(stream.chunk(30, ref, with_traj=False))
    other = make_buffer(200, 2, 6)
    other.load_state_dict(rb.state_dict())
    third = make_buffer(200, 2, 6)
    rb.dumps(tmp_path / "x")
    third.loads(tmp_path / "x")
    for a, b in zip(
        rb.storage.trajectory_links(), other.storage.trajectory_links(), strict=True
    ):
        assert torch.equal(a, b)
    for a, b in zip(
        rb.storage.trajectory_links(), third.storage.trajectory_links(), strict=True
    ):
        assert torch.equal(a, b)
    # and the same stream continues identically from each copy
    more = stream.chunk(20, ref, with_traj=False)
    expected = rb.extend(more.clone())
    assert torch.equal(other.extend(more.clone()), expected)
    assert torch.equal(third.extend(more.clone()), expected)
    for a, b in zip(
        rb.storage.trajectory_links(), third.storage.trajectory_links(), strict=True
    ):
        assert torch.equal(a, b)


def _naive_runs(num, *, n, cursor, capacity, numbers, previous, length, ages_iter):
    """One run at a time, one link at a time: the definition of ``sample_trajectory_runs``."""
    newest = cursor - 1
    slots, runs, run_id = [], [], 0
    while len(slots) < num:
        count = -(-(num - len(slots)) // length)
        for age in ages_iter(count).tolist():
            cur = (newest - age) % capacity
            run, cur_age = [cur], age
            while len(run) < length:
                p = int(previous[cur])
                p_age = (newest - p) % capacity
                if p < 0 or not (cur_age < p_age < n) or numbers[p] != numbers[run[0]]:
                    break
                run.append(p)
                cur, cur_age = p, p_age
            for slot in reversed(run):
                slots.append(slot)
                runs.append(run_id)
            run_id += 1
    return slots[:num], runs[:num]


@pytest.mark.parametrize("seed", range(8))
def test_vectorised_walk_equals_one_link_at_a_time(seed):
    g = torch.Generator().manual_seed(seed)
    capacity = 64
    if seed % 2:
        # arbitrary tables: links to anywhere (stale, unwritten, -1), numbers shared at random
        numbers = torch.randint(0, 3, (capacity,), generator=g)
        previous = torch.randint(-1, capacity, (capacity,), generator=g)
        n = int(torch.randint(capacity // 4, capacity + 1, (1,), generator=g))
        cursor = int(torch.randint(0, capacity, (1,), generator=g))
    else:
        # a ring written by interleaved trajectories of uneven rates, wrapped around several
        # times: a sparse trajectory's links outlive the rows they point to
        numbers = torch.zeros(capacity, dtype=torch.int64)
        previous = torch.full((capacity,), -1, dtype=torch.int64)
        rates = torch.tensor([0.7, 0.25, 0.05])
        last = {}
        written = int(torch.randint(capacity // 2, 5 * capacity, (1,), generator=g))
        for t in range(written):
            slot = t % capacity
            traj = int(torch.multinomial(rates, 1, generator=g)) + 10 * (t // 150)
            numbers[slot] = traj
            previous[slot] = last.get(traj, -1)
            last[traj] = slot
        n, cursor = min(written, capacity), written % capacity
    pool = torch.randint(0, n, (400,), generator=g)

    def ages_from(pool):
        state = {"i": 0}

        def take(k):
            out = pool[state["i"] : state["i"] + k]
            state["i"] += k
            return out

        return take

    for length, num in ((1, 7), (4, 33), (16, 256)):
        kw = dict(n=n, cursor=cursor, capacity=capacity, numbers=numbers)
        slots, runs = sample_trajectory_runs(
            num, previous=previous, length=length, sample_ages=ages_from(pool), **kw
        )
        want_slots, want_runs = _naive_runs(
            num, previous=previous, length=length, ages_iter=ages_from(pool), **kw
        )
        assert slots.tolist() == want_slots
        assert runs.tolist() == want_runs
