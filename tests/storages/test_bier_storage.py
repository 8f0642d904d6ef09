"""BIERStorage against the naive reference, row for row, plus its views and errors."""

import math
import random
import zlib

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from tensordict import TensorDict
from torchrl.data import TensorDictReplayBuffer

from tests.storages.naive_bier import NaiveBIER
from torchrl_bier.storages import BIERStorage
from torchrl_bier.writers import BIERWriter

CAP1, CAP2, WINDOW = 60, 9, 13


class Stream:
    """``num_envs`` environments stepping together; episodes end at random."""

    def __init__(self, num_envs: int, seed: int, tie_rewards: bool):
        self.rng = random.Random(seed)
        self.num_envs = num_envs
        self.tie_rewards = tie_rewards
        self.next_id = 0
        self.next_traj = num_envs
        self.traj = list(range(num_envs))
        self.episode = [0] * num_envs
        self.first = [True] * num_envs

    def step(self) -> list[dict]:
        rows = []
        for e in range(self.num_envs):
            reward = (
                float(self.rng.randint(0, 3))
                if self.tie_rewards
                else self.rng.gauss(0.0, 1.0)
            )
            done = self.rng.random() < 0.12
            rows.append(
                dict(
                    id=self.next_id,
                    reward=reward,
                    done=done,
                    traj=self.traj[e],
                    env=e,
                    episode=self.episode[e],
                    is_init=self.first[e],
                )
            )
            self.next_id += 1
            self.first[e] = done
            if done:
                self.traj[e] = self.next_traj
                self.next_traj += 1
                self.episode[e] += 1
        return rows

    def chunk(self, steps: int) -> list[list[dict]]:
        """``steps`` time steps: chunk[t][e]."""
        return [self.step() for _ in range(steps)]


def to_td(rows_et: list[list[dict]], with_traj: bool, with_init: bool) -> TensorDict:
    """rows_et[e][t] -> TensorDict [E, T]."""

    def field(name, dtype):
        return torch.tensor(
            [[r[name] for r in env_rows] for env_rows in rows_et], dtype=dtype
        )

    td = TensorDict(
        {
            "id": field("id", torch.long),
            "obs": field("id", torch.float32).unsqueeze(-1).expand(-1, -1, 4).clone(),
            ("next", "reward"): field("reward", torch.float32).unsqueeze(-1),
            ("next", "done"): field("done", torch.bool).unsqueeze(-1),
        },
        batch_size=[len(rows_et), len(rows_et[0])],
    )
    if with_traj:
        td["collector", "traj_ids"] = field("traj", torch.long)
    if with_init:
        td["is_init"] = field("is_init", torch.bool).unsqueeze(-1)
    return td


def make_rb(stride: int) -> TensorDictReplayBuffer:
    storage = BIERStorage(
        sequential_capacity=CAP1,
        optimistic_capacity=CAP2,
        stride=stride,
        reward_window=WINDOW,
    )
    return TensorDictReplayBuffer(storage=storage, writer=BIERWriter())


def check_against(rb, naive, td, index, in_b1, in_b2):
    storage = rb.storage
    assert storage.sequential.read_in_order()["id"].tolist() == list(naive.b1)
    if len(naive.b2):
        assert storage.optimistic.read_in_order()["id"].tolist() == list(naive.b2)
    assert len(storage.optimistic) == len(naive.b2)
    ids = td["id"].reshape(-1)
    index = index.reshape(-1)
    stored = index >= 0
    # every stored row is where the index says, and is the right transition
    assert torch.equal(storage.get(index[stored])["id"], ids[stored])
    expected = torch.tensor([a or b for a, b in zip(in_b1, in_b2, strict=True)])
    # rows overwritten inside their own batch report -1; all others are stored iff kept
    overwritten = ~torch.tensor([i in naive.b1 or i in naive.b2 for i in ids.tolist()])
    assert torch.equal(stored, expected & ~overwritten)


@pytest.mark.parametrize(
    "layout", ["env_time", "env_time_traj", "flat_traj", "flat_single"]
)
@pytest.mark.parametrize("stride", [2, 3])
def test_admission_matches_naive_reference(layout, stride):
    num_envs = 1 if layout == "flat_single" else 3
    seed = (
        zlib.crc32(f"{layout}-{stride}".encode()) % 1000
    )  # stable across processes (hash() is salted)
    stream = Stream(num_envs, seed=seed, tie_rewards=stride == 2)
    rng = random.Random(seed + 1)
    rb = make_rb(stride)
    naive = NaiveBIER(cap1=CAP1, cap2=CAP2, stride=stride, window=WINDOW)
    for _ in range(25):
        steps = rng.randint(1, 12)
        chunk = stream.chunk(steps)  # chunk[t][e]
        rows_et = [[chunk[t][e] for t in range(steps)] for e in range(num_envs)]
        if layout == "env_time":
            td = to_td(rows_et, with_traj=False, with_init=rng.random() < 0.5)
            order = [
                chunk[t][e] for t in range(steps) for e in range(num_envs)
            ]  # time-major
            key = lambda r: (r["env"], r["episode"])  # noqa: E731
        elif layout == "env_time_traj":
            td = to_td(rows_et, with_traj=True, with_init=False)
            order = [chunk[t][e] for t in range(steps) for e in range(num_envs)]
            key = lambda r: r["traj"]  # noqa: E731
        else:
            td = to_td(
                rows_et, with_traj=layout == "flat_traj", with_init=False
            ).reshape(-1)
            order = [r for env_rows in rows_et for r in env_rows]  # flat: row order
            key = (
                (lambda r: r["traj"])
                if layout == "flat_traj"
                else (lambda r: r["episode"])
            )
        decisions = {}
        for r in order:
            decisions[r["id"]] = naive.feed(
                dict(id=r["id"], reward=r["reward"], key=key(r))
            )
        index = rb.extend(td)
        assert index.shape == td.shape
        flat_ids = td["id"].reshape(-1).tolist()
        check_against(
            rb,
            naive,
            td,
            index,
            [decisions[i][0] for i in flat_ids],
            [decisions[i][1] for i in flat_ids],
        )


def test_flat_stream_restarts_on_done_and_is_init():
    storage = BIERStorage(sequential_capacity=100, optimistic_capacity=10, stride=2)
    rb = TensorDictReplayBuffer(storage=storage, writer=BIERWriter())
    done = torch.zeros(9, 1, dtype=torch.bool)
    done[2] = True  # rows 0..2 form one trajectory, row 3 starts the next
    init = torch.zeros(9, 1, dtype=torch.bool)
    init[6] = True
    td = TensorDict(
        {
            "id": torch.arange(9),
            ("next", "reward"): torch.zeros(9, 1),
            ("next", "done"): done,
            "is_init": init,
        },
        [9],
    )
    rb.extend(td)
    assert storage.sequential[:]["id"].tolist() == [0, 2, 3, 5, 6, 8]
    # the phase carries over to the next extend: row 9 is position 3 of the trajectory starting at 6
    rb.extend(
        TensorDict(
            {"id": torch.tensor([9, 10]), ("next", "reward"): torch.zeros(2, 1)}, [2]
        )
    )
    assert storage.sequential[:]["id"].tolist() == [0, 2, 3, 5, 6, 8, 10]


def test_ablations_and_views():
    data = TensorDict(
        {"id": torch.arange(20), ("next", "reward"): torch.arange(20.0).unsqueeze(-1)},
        [20],
    )
    only1 = BIERStorage(
        sequential_capacity=50, optimistic_capacity=5, memories="sequential"
    )
    only2 = BIERStorage(
        sequential_capacity=50, optimistic_capacity=5, memories="optimistic"
    )
    for storage in (only1, only2):
        TensorDictReplayBuffer(storage=storage, writer=BIERWriter()).extend(
            data.clone()
        )
    assert len(only1.sequential) == 10 and len(only1.optimistic) == 0
    assert len(only2.sequential) == 0 and len(only2.optimistic) == 5
    # increasing rewards are all admitted; FIFO keeps the last five
    assert only2.optimistic.read_in_order()["id"].tolist() == [15, 16, 17, 18, 19]
    assert only2.optimistic[0]["id"].item() == 15
    assert len(only1) == 10 and len(only2) == 5
    with pytest.raises(RuntimeError, match="read-only"):
        only1.sequential.set(0, data[0])
    with pytest.raises(IndexError):
        only1.sequential.get(10)


def test_bad_input():
    for kwargs, name in [
        (dict(sequential_capacity=0), "sequential_capacity"),
        (dict(optimistic_capacity=-1), "optimistic_capacity"),
        (dict(stride=0), "stride"),
        (dict(reward_window=0), "reward_window"),
        (dict(memories="b3"), "memories"),
        (dict(nonfinite_rewards="ignore"), "nonfinite_rewards"),
    ]:
        with pytest.raises(ValueError, match=name):
            BIERStorage(**kwargs)
    # a wrong type is a TypeError (TorchRL's convention), naming the argument
    for kwargs, name in [
        (dict(sequential_capacity=2.5), "sequential_capacity"),
        (dict(stride=True), "stride"),
        (dict(reward_key=3), "reward_key"),
    ]:
        with pytest.raises(TypeError, match=name):
            BIERStorage(**kwargs)
    rb = make_rb(2)
    with pytest.raises(ValueError, match="reward_key"):
        rb.extend(TensorDict({"obs": torch.zeros(3, 2)}, [3]))
    # the default TorchRL writer is refused with a message naming BIERWriter
    with pytest.raises(RuntimeError, match="BIERWriter"):
        TensorDictReplayBuffer(storage=BIERStorage(sequential_capacity=5)).extend(
            TensorDict({("next", "reward"): torch.zeros(3, 1)}, [3])
        )
    rb.extend(TensorDict({("next", "reward"): torch.zeros(2, 4, 1)}, [2, 4]))
    with pytest.raises(ValueError, match="environments"):
        rb.extend(TensorDict({("next", "reward"): torch.zeros(3, 4, 1)}, [3, 4]))


@pytest.mark.parametrize("with_traj", [False, True])
def test_memories_do_not_depend_on_how_the_stream_is_cut(with_traj):
    stream = Stream(4, seed=11, tie_rewards=True)
    chunk = stream.chunk(120)
    rows_et = [[chunk[t][e] for t in range(120)] for e in range(4)]
    whole = to_td(rows_et, with_traj=with_traj, with_init=False)
    contents = []
    for cuts in ([120], [1] * 120, [7, 50, 3, 1, 59]):
        rb = make_rb(2)
        t = 0
        for size in cuts:
            rb.extend(whole[:, t : t + size].clone())
            t += size
        contents.append(
            (
                rb.storage.sequential.read_in_order()["id"].tolist(),
                rb.storage.optimistic.read_in_order()["id"].tolist(),
            )
        )
    assert contents[0] == contents[1] == contents[2]


@settings(max_examples=40, deadline=None)
@given(
    rewards=st.lists(
        st.one_of(
            st.sampled_from([0.0, 1.0, 0.5, -2.0]),
            st.floats(-50, 50, allow_nan=False, width=32),
        ),
        min_size=1,
        max_size=120,
    ),
    cuts=st.lists(st.integers(1, 40), min_size=1, max_size=20),
    dones=st.lists(st.booleans(), min_size=120, max_size=120),
    stride=st.integers(1, 4),
    window=st.integers(1, 30),
)
def test_flat_stream_matches_naive_reference_property(
    rewards, cuts, dones, stride, window
):
    n = len(rewards)
    storage = BIERStorage(
        sequential_capacity=25,
        optimistic_capacity=6,
        stride=stride,
        reward_window=window,
    )
    rb = TensorDictReplayBuffer(storage=storage, writer=BIERWriter())
    naive = NaiveBIER(cap1=25, cap2=6, stride=stride, window=window)
    episode = 0
    for i in range(n):
        naive.feed(
            dict(
                id=i,
                reward=float(torch.tensor(rewards[i], dtype=torch.float32)),
                key=episode,
            )
        )
        episode += dones[i]
    td = TensorDict(
        {
            "id": torch.arange(n),
            ("next", "reward"): torch.tensor(rewards).unsqueeze(-1),
            ("next", "done"): torch.tensor(dones[:n]).unsqueeze(-1),
        },
        [n],
    )
    start, k = 0, 0
    while start < n:
        size = cuts[k % len(cuts)]
        rb.extend(td[start : start + size].clone())
        start += size
        k += 1
    assert storage.sequential.read_in_order()["id"].tolist() == list(naive.b1)
    assert storage.optimistic.read_in_order()["id"].tolist() == list(naive.b2)


def test_slices_read_stored_rows_only():
    storage = BIERStorage(
        sequential_capacity=50, optimistic_capacity=10, stride=2, reward_window=5
    )
    rb = TensorDictReplayBuffer(storage=storage, writer=BIERWriter())
    rb.extend(
        TensorDict(
            {
                "id": torch.arange(8),
                ("next", "reward"): torch.arange(8.0).unsqueeze(-1),
            },
            [8],
        )
    )
    # B1 keeps 0, 2, 4, 6; B2 admits all eight (increasing rewards)
    assert storage[:]["id"].tolist() == [0, 2, 4, 6] + list(range(8))
    assert len(storage[:]) == len(storage) == len(rb) == 12
    assert storage[1:3]["id"].tolist() == [2, 4]
    assert storage.get(torch.tensor([50, 1]))["id"].tolist() == [0, 2]


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_a_non_finite_reward_is_refused_and_changes_nothing(bad):
    rb = make_rb(2)
    stream = Stream(3, seed=11, tie_rewards=False)
    rb.extend(
        to_td(
            [[r for r in col] for col in zip(*stream.chunk(20), strict=True)],
            with_traj=True,
            with_init=False,
        )
    )
    storage = rb.storage
    before = storage._admission_state()
    rows_before = storage.get(storage.stored_rows())["id"].clone()
    td = to_td(
        [[r for r in col] for col in zip(*stream.chunk(5), strict=True)],
        with_traj=True,
        with_init=False,
    )
    td["next", "reward"][1, 3] = bad
    with pytest.raises(ValueError, match=r"non-finite reward.*\(1, 3\)"):
        rb.extend(td)
    after = storage._admission_state()
    for (
        key,
        value,
    ) in before.items():  # nothing moved: cursors, phases, B2's window, links
        if isinstance(value, torch.Tensor):
            assert torch.equal(value, after[key]), key
        elif isinstance(value, dict):
            assert all(torch.equal(v, after[key][k]) for k, v in value.items()), key
        else:
            assert value == after[key], key
    assert torch.equal(storage.get(storage.stored_rows())["id"], rows_before)
    assert rb.write_count == 60
    # B2's running mean is still finite and still admits (one NaN would have disabled it for good)
    assert math.isfinite(storage.admission.reward_sum)
    good = td.clone()
    good["next", "reward"][1, 3] = 100.0
    index = rb.extend(good)
    assert bool((index.reshape(-1) >= 0).any())


def test_dropped_non_finite_rewards_keep_the_phase_and_the_mean():
    """nonfinite_rewards='drop' against the naive reference fed the stream without those rows
    (B2's window) and with them for the stride phase."""
    storage = BIERStorage(
        sequential_capacity=CAP1,
        optimistic_capacity=CAP2,
        stride=2,
        reward_window=WINDOW,
        nonfinite_rewards="drop",
    )
    rb = TensorDictReplayBuffer(storage=storage, writer=BIERWriter())
    naive = NaiveBIER(cap1=CAP1, cap2=CAP2, stride=2, window=WINDOW)
    stream = Stream(1, seed=12, tie_rewards=False)
    rng = random.Random(13)
    for _ in range(15):
        chunk = stream.chunk(rng.randint(1, 10))
        rows = [c[0] for c in chunk]
        td = to_td([rows], with_traj=False, with_init=False).reshape(-1)
        for i, r in enumerate(rows):
            if rng.random() < 0.2:
                td["next", "reward"][i] = float("nan")
                # the naive reference: the row counts for the phase of its trajectory, nothing else
                c = naive.count.get(r["episode"], 0)
                naive.count[r["episode"]] = c + 1
            else:
                naive.feed(dict(id=r["id"], reward=r["reward"], key=r["episode"]))
        rb.extend(td)
        assert storage.sequential.read_in_order()["id"].tolist() == list(naive.b1)
        assert storage.optimistic.read_in_order()["id"].tolist() == list(naive.b2)
        assert math.isfinite(storage.admission.reward_sum)
