"""BIER and CER buffers filled by TorchRL collectors with real worker processes.

Every frame the workers collect must reach the one buffer the main process samples from
(torchrl_bier.sharing, docs/design-notes.md#sharing). The tests record, in the main
process, every batch the storage receives and the order it receives them in, then check
the buffer against the naive reference of BIER's rules (tests/storages/naive_bier.py)
fed with those rows in that order, the trajectories rebuilt from the rows' own tags
(:class:`tests.collector_envs.TaggedEnv`), not from the collector's ids.

The workers are forked (TorchRL spawns them by default: a spawned worker imports torch
and TorchRL again, about a minute on a loaded two-core machine); one test checks the
copy rebuilt from the pickled state that ``spawn`` sends, in a forked child.
"""

from __future__ import annotations

import dataclasses
import functools
import multiprocessing
import os
import pickle
import time

import pytest
import torch
from tensordict import TensorDict
from torchrl.collectors import Collector, MultiAsyncCollector, MultiSyncCollector

from tests.collector_envs import TaggedEnv
from tests.storages.naive_bier import NaiveBIER
from torchrl_bier import sharing
from torchrl_bier.replay_buffers import BIERReplayBuffer, CERReplayBuffer
from torchrl_bier.sharing import ForwardedWriteError, _pack, _unpack

STRIDE = 2
WINDOW = 40


@pytest.fixture
def fork_workers():
    """Makes TorchRL fork its workers (it reads the global start method), then restores it."""
    previous = multiprocessing.get_start_method(allow_none=True)
    multiprocessing.set_start_method("fork", force=True)
    yield
    multiprocessing.set_start_method(previous, force=True)


def _envs(*, crash_after=None):
    return [
        functools.partial(TaggedEnv, worker=0, episode_length=7),
        functools.partial(
            TaggedEnv, worker=1, episode_length=5, crash_after=crash_after
        ),
    ]


def _bier(**kwargs):
    return BIERReplayBuffer(
        sequential_capacity=10_000,
        optimistic_capacity=10_000,
        stride=STRIDE,
        reward_window=WINDOW,
        batch_size=32,
        **kwargs,
    )


def _record_writes(rb):
    """Every batch the main process's BIER storage receives, in order (cloned)."""
    batches = []
    storage = rb.storage
    write = storage.write_transitions

    def recording(data):
        batches.append(data.clone())
        return write(data)

    storage.write_transitions = recording
    return batches


def _rows(batches):
    """The recorded rows as dicts, in the storage's time order (flat batches here)."""
    rows = []
    for data in batches:
        assert data.ndim == 1  # unbatched envs: each worker batch is [frames]
        obs = data["observation"].tolist()
        reward = data["next", "reward"].reshape(-1).tolist()
        for (worker, episode, t, frame), r in zip(obs, reward, strict=True):
            rows.append(
                {
                    "id": (int(worker), int(frame)),
                    "key": (int(worker), int(episode)),
                    "reward": r,
                    "t": int(t),
                }
            )
    return rows


def _check_against_reference(rb, batches):
    """B1 and B2 hold exactly what the naive rules keep from the recorded rows, in order."""
    rows = _rows(batches)
    naive = NaiveBIER(cap1=10_000, cap2=10_000, stride=STRIDE, window=WINDOW)
    for row in rows:
        naive.feed(row)
    storage = rb.storage

    def ids(memory):
        obs = memory.read_in_order()["observation"]
        return [(int(w), int(f)) for w, _, _, f in obs.tolist()]

    assert ids(storage.sequential) == list(naive.b1)
    assert ids(storage.optimistic) == list(naive.b2)
    assert len(rb) == len(naive.b1) + len(naive.b2)
    # B1's links: each stored row points to the previous stored row of its own trajectory
    numbers, previous = storage.trajectory_links()
    key_of = {row["id"]: row["key"] for row in rows}
    keys = [
        key_of[i] for i in ids(storage.sequential)
    ]  # slot order == write order here
    last_slot, number_of = {}, {}
    for slot, key in enumerate(keys):
        assert int(previous[slot]) == last_slot.get(key, -1)
        assert number_of.setdefault(key, int(numbers[slot])) == int(numbers[slot])
        last_slot[key] = slot
    assert len(set(number_of.values())) == len(number_of)  # one number per trajectory
    return rows


def _frames_by_worker(rows):
    frames = {}
    for worker, frame in (row["id"] for row in rows):
        frames.setdefault(worker, []).append(frame)
    return {w: sorted(f) for w, f in frames.items()}


@pytest.mark.parametrize("collector_cls", [MultiSyncCollector, MultiAsyncCollector])
def test_bier_multiprocess_collector_keeps_every_frame(fork_workers, collector_cls):
    rb = _bier()
    collector = collector_cls(
        _envs(), policy=None, frames_per_batch=40, total_frames=400, replay_buffer=rb
    )
    batches = _record_writes(rb)
    try:
        for _ in collector:
            pass
    finally:
        collector.shutdown()
    rows = _check_against_reference(rb, batches)
    frames = _frames_by_worker(rows)
    # every frame of every worker reached the main buffer exactly once
    for worker, got in frames.items():
        assert got == list(range(len(got))), worker
    assert sum(len(f) for f in frames.values()) == len(rows) >= 400
    assert set(frames) == {0, 1}
    assert rb.write_count == len(rows)
    assert [pid for pid, _ in rb.forwarded_writes] and all(
        pid != os.getpid() for pid, _ in rb.forwarded_writes
    )
    if collector_cls is MultiSyncCollector:
        # iteration i of both workers enters before iteration i + 1 (20 frames each)
        first_frames = [int(b["observation"][0, 3]) for b in batches]
        assert [f // 20 for f in first_frames] == [i // 2 for i in range(len(batches))]
    sample = rb.sample()
    assert sample["observation"].shape == (32, 4)
    assert set(sample["memory"].tolist()) == {0, 1}


def test_cer_multiprocess_collector_holds_every_frame(fork_workers):
    rb = CERReplayBuffer(capacity=10_000, batch_size=16)
    collector = MultiSyncCollector(
        _envs(), policy=None, frames_per_batch=40, total_frames=200, replay_buffer=rb
    )
    try:
        for _ in collector:
            pass
    finally:
        collector.shutdown()
    assert len(rb) == rb.write_count == 200
    frames = _frames_by_worker(
        [{"id": (int(o[0]), int(o[3]))} for o in rb.storage[:]["observation"].tolist()]
    )
    assert frames == {0: list(range(100)), 1: list(range(100))}
    # CER's sampler heard of the last extend in the main process: its rows are forced in
    newest = rb.sampler.forced_rows()
    assert newest.numel() > 0 and bool((newest < len(rb)).all())
    assert rb.sample()["observation"].shape == (16, 4)


def test_single_process_collector_unchanged():
    rb = _bier()
    collector = Collector(
        TaggedEnv(worker=0, episode_length=7),
        policy=None,
        frames_per_batch=30,
        total_frames=90,
        replay_buffer=rb,
    )
    batches = _record_writes(rb)
    for _ in collector:
        pass
    collector.shutdown()
    rows = _check_against_reference(rb, batches)
    assert [row["id"][1] for row in rows] == list(range(90))
    assert rb.forwarded_writes == [] and rb.is_owner


def test_killed_worker_loses_only_its_unfinished_batch(fork_workers):
    rb = _bier()
    # worker 1 exits abruptly at its 50th step: it delivered two batches of 20 frames
    collector = MultiSyncCollector(
        _envs(crash_after=50),
        policy=None,
        frames_per_batch=40,
        total_frames=400,
        replay_buffer=rb,
    )
    batches = _record_writes(rb)
    # the collector reports the dead worker: "At least one process failed" (RuntimeError),
    # or ValueError when TorchRL's check closes the survivor before SIGTERM has ended it
    with pytest.raises((RuntimeError, ValueError), match="process"):
        try:
            for _ in collector:
                pass
        finally:
            collector.shutdown(raise_on_error=False)
    rows = _check_against_reference(rb, batches)
    frames = _frames_by_worker(rows)
    assert frames[1] == list(
        range(40)
    )  # everything it delivered, nothing of its 3rd batch
    assert frames[0] in (list(range(40)), list(range(60)))  # the survivor's batches too
    assert rb.sample()["observation"].shape == (32, 4)


def _child_writes(rb, results, payload):
    """Runs in a forked child: a copy of ``rb`` rebuilt from its pickled state (what ``spawn``
    sends, ``__getstate__`` / ``__setstate__``) writes ``payload``."""
    copy = type(rb).__new__(type(rb))
    copy.__setstate__(rb.__getstate__())
    try:
        index = copy.extend(payload)
        results.put(("ok", copy.is_owner, copy.write_count, len(copy), index.tolist()))
    except Exception as err:  # reported to the test
        results.put(("error", type(err).__name__, str(err)))
    try:
        copy.sample()
    except RuntimeError as err:
        results.put(("sample", str(err)))


def _run_child(rb, payload):
    ctx = multiprocessing.get_context("fork")
    results = ctx.Queue()
    proc = ctx.Process(target=_child_writes, args=(rb, results, payload))
    proc.start()
    first, second = results.get(timeout=60), results.get(timeout=60)
    proc.join(timeout=60)
    assert proc.exitcode == 0
    return first, second


def _batch(rewards, traj=True):
    n = len(rewards)
    data = TensorDict(
        {
            "observation": torch.arange(n, dtype=torch.float32).unsqueeze(-1),
            ("next", "reward"): torch.tensor(rewards).unsqueeze(-1),
            ("next", "done"): torch.zeros(n, 1, dtype=torch.bool),
        },
        [n],
    )
    if traj:
        data["collector", "traj_ids"] = torch.zeros(n, dtype=torch.long)
    return data


def test_pickled_copy_forwards_and_refuses_loudly():
    rb = _bier().share()
    # a pickled copy in another process writes through the owner
    (status, is_owner, count, length, index), (_, msg) = _run_child(
        rb, _batch([1.0, 0.0, 2.0, 3.0])
    )
    assert (status, is_owner, count, length) == ("ok", False, 4, 5)
    assert index == [0, -1, 1, 10_000 + 2]  # B1 rows 0, 1; B2 admits 1.0, 2.0, 3.0
    assert len(rb.storage.sequential) == 2 and len(rb.storage.optimistic) == 3
    assert "owned by pid" in msg and "Call rb.sample in the owner" in msg
    # an owner-side error comes back to the writer; nothing of the batch is stored
    (status, name, msg), _ = _run_child(rb, _batch([1.0, float("nan")]))
    assert (status, name) == ("error", "ForwardedWriteError")
    assert "failed in the owner" in msg and "non-finite reward" in msg
    assert "nothing was stored" in msg  # BIER's own check, before any state changes
    # without the collectors' trajectory ids, the writer refuses before sending
    (status, name, msg), _ = _run_child(rb, _batch([1.0], traj=False))
    assert (status, name) == ("error", "ValueError") and "traj_ids" in msg
    assert len(rb) == 5 and rb.write_count == 4
    assert [rows for _, rows in rb.forwarded_writes] == [4]
    # a copy unpickled on another machine raises at once
    state = rb.__getstate__()
    state["_owner"] = dataclasses.replace(state["_owner"], host="elsewhere")
    with pytest.raises(RuntimeError, match="host 'elsewhere'"):
        BIERReplayBuffer.__new__(BIERReplayBuffer).__setstate__(state)
    rb.share(False)
    assert rb.is_owner


def test_closed_owner_refuses_writes():
    rb = CERReplayBuffer(capacity=10, batch_size=2).share()
    state = rb.__getstate__()
    rb.share(False)
    copy = CERReplayBuffer.__new__(CERReplayBuffer)
    copy.__setstate__(state)
    copy._owner = dataclasses.replace(copy._owner, pid=-1)  # seen from another process
    with pytest.raises(ForwardedWriteError, match="no longer accepts writes"):
        copy.extend(TensorDict({"x": torch.arange(3)}, [3]))


def test_packed_batches_round_trip():
    data = _batch([1.0, 2.0, 3.0])
    data["nested", "flag"] = torch.tensor([True, False, True])
    packed = _pack(data)
    assert type(packed).__name__ == "_PackedTensorDict"
    out = _unpack(pickle.loads(pickle.dumps(packed)))
    assert out.batch_size == data.batch_size
    assert set(out.keys(True, True)) == set(data.keys(True, True))
    assert all(
        torch.equal(out.get(k), data.get(k)) and out.get(k).dtype == data.get(k).dtype
        for k in data.keys(True, True)
    )
    out["observation"] += 1  # a writable copy
    # a dtype NumPy lacks travels as the TensorDict itself
    data["half"] = torch.zeros(3, dtype=torch.bfloat16)
    assert _pack(data) is data


def _write_batches(rb, sizes):
    for n in sizes:
        rb.extend(TensorDict({"x": torch.arange(n)}, [n]))


def test_the_owner_keeps_nothing_without_bound(monkeypatch):
    """The owner keeps the last FORWARDED_WRITES_KEPT forwarded batches, and forgets the
    connection of a writer that exited."""
    monkeypatch.setattr(sharing, "FORWARDED_WRITES_KEPT", 2)
    rb = CERReplayBuffer(capacity=100, batch_size=2).share()
    ctx = multiprocessing.get_context("fork")
    for sizes in ((3, 4, 5), (6,)):
        proc = ctx.Process(target=_write_batches, args=(rb, sizes))
        proc.start()
        proc.join(timeout=60)
        assert proc.exitcode == 0
    # all four batches were stored; the record holds the last two, in order
    assert len(rb) == rb.write_count == 18
    assert [rows for _, rows in rb.forwarded_writes] == [5, 6]
    server = rb._server
    for _ in range(200):  # the serving threads see the writers' EOF
        with server._lock:
            if not server._connections:
                break
        time.sleep(0.01)
    assert server._connections == []
    rb.share(False)


def test_an_unknown_request_is_an_error_reply():
    rb = CERReplayBuffer(capacity=10, batch_size=2).share()
    status, text = rb._server._apply("pop", os.getpid(), None)
    assert status == "error" and "unknown request 'pop'" in text
    assert rb._server._apply("len", os.getpid(), None) == ("ok", 0)
    assert rb.forwarded_writes == []  # a read is not a write
    rb.share(False)
