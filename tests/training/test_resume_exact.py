"""Resume is exact for the learner: the whole state after a checkpoint round trip, a real SIGKILL,
and every sampler reading only written rows of a partly filled memory."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest
import torch
from tensordict import TensorDict

from tests.training.helpers import kill_after, train_until_killed
from torchrl_bier.replay_buffers import make_replay_buffer
from torchrl_bier.samplers.bier import RECENCY_RULES
from torchrl_bier.training import Trainer, apply_overrides, get_preset

SMALL = [
    "agent.num_cells=32,32",
    "progress=false",
    "agent.batch_size=32",
    "eval_every_frames=0",
    "buffer.capacity=4000",
    "buffer.optimistic_capacity=500",
    "buffer.reward_window=400",
]


def _assert_same(a, b, path="state"):
    """Deep equality of nested state (tensors bit for bit)."""
    if isinstance(a, torch.Tensor):
        assert (
            isinstance(b, torch.Tensor) and a.dtype == b.dtype and a.shape == b.shape
        ), path
        # bit for bit; NaN equals NaN (a lazy storage's rows not written yet)
        torch.testing.assert_close(a, b, rtol=0, atol=0, equal_nan=True, msg=path)
    elif isinstance(a, dict):
        assert set(a) == set(b), (path, set(a) ^ set(b))
        for k in a:
            _assert_same(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _assert_same(x, y, f"{path}[{i}]")
    elif isinstance(a, float) and a != a:  # NaN (e.g. no distance measured yet)
        assert isinstance(b, float) and b != b, (path, a, b)
    else:
        assert a == b, (path, a, b)


@pytest.mark.parametrize(
    "preset,kind", [("uuv-quick", "bier"), ("uuv-quick", "cer"), ("uuv-paper", "bier")]
)
def test_resume_restores_the_whole_learner_state(tmp_path, preset, kind):
    extra = ["compile_env=false"] if preset == "uuv-paper" else []
    cfg = apply_overrides(
        get_preset(preset),
        [
            f"log_dir={tmp_path}",
            "num_envs=2",
            "total_frames=600",
            "frames_per_batch=100",
            "init_random_frames=100",
            "utd_ratio=0.3",
            "checkpoint_every_updates=1",
            f"buffer.kind={kind}",
            "run_name=r",
            *SMALL,
            *extra,
        ],
    )
    # saved after the updates of batch 4, then killed
    first = Trainer(cfg, on_iteration=kill_after(4))
    train_until_killed(first)
    resumed = Trainer(cfg, resume=True)
    if (
        kind == "bier"
    ):  # by design a resume ends B1's open trajectories (the collector is new)
        assert resumed.buffer.storage.admission.traj_table["key"].numel() == 0
        first.buffer.storage.end_trajectories()
    a, b = first.state_dict(), resumed.state_dict()
    # networks, targets, temperature, Adam moments, shuffling generator, buffer (rows,
    # admission state,
    # sampler state), buffer generator, exploration (parameter noise for uuv-paper),
    # global RNGs, counters
    tracker_a, tracker_b = a.pop("tracker"), b.pop("tracker")
    _assert_same(a, b)
    if preset == "uuv-paper":
        assert resumed.noise is not None and a["noise"] is not None
    # the envs restart fresh episodes on resume by design: only the in-flight episode sums differ
    assert tracker_a["episodes"] == tracker_b["episodes"]
    # the same next samples
    state = first.buffer_rng.get_state()
    expected = [first.buffer.sample()["observation"] for _ in range(3)]
    resumed.buffer_rng.set_state(state)
    got = [resumed.buffer.sample()["observation"] for _ in range(3)]
    for x, y in zip(expected, got, strict=True):
        assert torch.equal(x, y)


def test_sigkill_then_resume_finishes_the_run(tmp_path):
    run = tmp_path / "k"
    args = [
        sys.executable,
        "-m",
        "torchrl_bier.cli",
        "train",
        "--preset",
        "uuv-quick",
        f"log_dir={tmp_path}",
        "run_name=k",
        "num_envs=2",
        "total_frames=4000",
        "frames_per_batch=100",
        "init_random_frames=100",
        "utd_ratio=0.2",
        "checkpoint_every_updates=20",
        *SMALL,
    ]
    env = dict(os.environ, OMP_NUM_THREADS="1")
    proc = subprocess.Popen(
        args, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    try:
        deadline = time.time() + 120
        while not (run / "checkpoint.pt").is_file():
            assert proc.poll() is None, "the run ended before its first checkpoint"
            assert time.time() < deadline, "no checkpoint within 120 s"
            time.sleep(0.2)
        time.sleep(0.5)  # let it run on past the checkpoint, into a later batch
        assert proc.poll() is None, "the run finished before it could be killed"
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == -signal.SIGKILL
    assert not (run / "summary.json").exists()
    resumed = subprocess.run(
        [*args, "--resume"], env=env, capture_output=True, text=True, timeout=300
    )
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    summary = json.loads((run / "summary.json").read_text())
    assert summary["frames"] == 4000
    steps = [
        int(float(r.split(",")[0]))
        for r in (run / "logs" / "scalars" / "train" / "buffer_size.csv")
        .read_text()
        .split()
    ]
    assert (
        steps == sorted(set(steps)) and steps[-1] == 4000
    )  # no duplicated or lost batches in the log
    assert (run / "resumes.jsonl").is_file()


def _partly_filled(kind, recency=None):
    kwargs = (
        {"recency": recency, "optimistic_capacity": 50, "reward_window": 20}
        if recency
        else {}
    )
    rb = make_replay_buffer(kind, capacity=10_000, batch_size=64, **kwargs)
    rb.set_rng(torch.Generator().manual_seed(0))
    n = 37  # far fewer rows than the capacity, fewer than the batch
    rb.extend(
        TensorDict(
            {
                "id": torch.arange(n).view(1, n),
                ("next", "reward"): torch.randn(1, n, 1),
                ("next", "done"): torch.zeros(1, n, 1, dtype=torch.bool),
            },
            [1, n],
        )
    )
    return rb


@pytest.mark.parametrize("recency", RECENCY_RULES)
@pytest.mark.parametrize("kind", ["bier", "b1"])
def test_every_bier_rule_samples_only_written_rows(kind, recency):
    rb = _partly_filled(kind, recency)
    storage = rb.storage
    written = set(storage.sequential.read_in_order()["id"].tolist()) | set(
        storage.optimistic.read_in_order()["id"].tolist()
        if len(storage.optimistic)
        else []
    )
    for _ in range(50):
        batch = rb.sample()
        assert batch.shape == (64,)
        b1 = batch["index"][batch["memory"] == 0]
        assert bool((b1 < len(storage.sequential)).all())
        assert set(batch["id"].tolist()) <= written


@pytest.mark.parametrize("kind", ["cer", "uniform", "per"])
def test_single_memory_buffers_sample_only_written_rows(kind):
    rb = _partly_filled(kind)
    for _ in range(50):
        batch = rb.sample()
        assert (
            batch.shape == (64,)
            and bool((batch["id"] < 37).all())
            and bool((batch["id"] >= 0).all())
        )
