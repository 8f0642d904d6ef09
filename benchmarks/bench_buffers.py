"""Replay-buffer speed: extend(1000 collector rows) and sample(256), against TorchRL's stock buffer.

Buffers: TorchRL's ``TensorDictReplayBuffer(LazyTensorStorage, RandomSampler)`` ("stock"),
CER, BIER with each recency rule, and TorchRL's ``PrioritizedSampler`` (PER), each filled
to 1e5 and 1e6 stored rows of the UUV task's shapes (observation 126, action 18). Each
buffer is measured in blocks interleaved with blocks of the stock buffer (same run, same
load), and the table reports medians and each median's ratio to the stock median.
Memory is the storage's bytes per stored row (BIER: both memories, the admission state
included; PER: its sum and min trees included).

Usage::

    OMP_NUM_THREADS=1 python -m benchmarks.bench_buffers              # 1e5 and 1e6 rows
    OMP_NUM_THREADS=1 python -m benchmarks.bench_buffers --sizes 100000 --blocks 5
"""

from __future__ import annotations

import argparse
import gc
import statistics
import time

import torch
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, RandomSampler, TensorDictReplayBuffer

from torchrl_bier.replay_buffers import (
    BIERReplayBuffer,
    CERReplayBuffer,
    make_replay_buffer,
)

OBS, ACT, ROWS, BATCH, EPISODE = 126, 18, 1000, 256, 500


def collector_rows(seed: int) -> TensorDict:
    """1000 flat rows shaped like a TorchRL collector's output for the UUV task."""
    g = torch.Generator().manual_seed(seed)
    done = torch.zeros(ROWS, 1, dtype=torch.bool)
    done[EPISODE - 1 :: EPISODE] = True
    return TensorDict(
        {
            "observation": torch.randn(ROWS, OBS, generator=g),
            "action": torch.rand(ROWS, ACT, generator=g),
            "done": torch.zeros(ROWS, 1, dtype=torch.bool),
            "terminated": torch.zeros(ROWS, 1, dtype=torch.bool),
            "truncated": torch.zeros(ROWS, 1, dtype=torch.bool),
            ("collector", "traj_ids"): torch.arange(ROWS) // EPISODE + seed * 10,
            ("next", "observation"): torch.randn(ROWS, OBS, generator=g),
            ("next", "reward"): 40 * torch.rand(ROWS, 1, generator=g),
            ("next", "done"): done,
            ("next", "terminated"): torch.zeros(ROWS, 1, dtype=torch.bool),
            ("next", "truncated"): done.clone(),
        },
        [ROWS],
    )


def make(name: str, size: int) -> TensorDictReplayBuffer:
    if name == "stock":
        return TensorDictReplayBuffer(
            storage=LazyTensorStorage(size), sampler=RandomSampler(), batch_size=BATCH
        )
    if name == "cer":
        return CERReplayBuffer(capacity=size, batch_size=BATCH)
    if name == "per":
        return make_replay_buffer("per", capacity=size, batch_size=BATCH)
    return BIERReplayBuffer(
        sequential_capacity=size, recency=name.split("-", 1)[1], batch_size=BATCH
    )


def stored(rb) -> int:
    storage = rb.storage
    if hasattr(storage, "sequential"):
        return len(storage.sequential)
    return len(storage)


def fill(rb, size: int, batches: list[TensorDict]) -> None:
    i = 0
    while stored(rb) < size:
        rb.extend(batches[i % len(batches)])
        i += 1


def bytes_per_row(rb) -> float:
    storage = rb.storage
    total = storage._storage.bytes()
    if hasattr(storage, "sequential"):
        state = storage._admission_state()
        total += sum(
            v.numel() * v.element_size()
            for v in state.values()
            if isinstance(v, torch.Tensor)
        )
    sampler = rb.sampler
    for tree in ("_sum_tree", "_min_tree"):
        if hasattr(sampler, tree):
            # float32 or float64 segment trees over the capacity (C++ objects: counted
            # from their size)
            total += (
                2
                * storage.max_size
                * (8 if "64" in type(getattr(sampler, tree)).__name__ else 4)
            )
    return total / len(storage)


def time_calls(fn, calls: int) -> list[float]:
    out = []
    for _ in range(calls):
        t0 = time.perf_counter()
        fn()
        out.append((time.perf_counter() - t0) * 1e6)
    return out


def measure(rb, batches, calls: int) -> tuple[list[float], list[float]]:
    ext = time_calls(lambda: rb.extend(batches[0]), calls)
    smp = time_calls(lambda: rb.sample(BATCH), calls)
    return ext, smp


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[100_000, 1_000_000])
    parser.add_argument(
        "--blocks", type=int, default=7, help="interleaved blocks per buffer"
    )
    parser.add_argument("--calls", type=int, default=40, help="calls per block")
    parser.add_argument(
        "--buffers",
        nargs="+",
        default=[
            "cer",
            "bier-sequences",
            "bier-ere",
            "bier-exponential",
            "bier-slices",
            "bier-uniform",
            "per",
        ],
    )
    args = parser.parse_args()
    torch.set_num_threads(1)
    batches = [collector_rows(seed) for seed in range(4)]
    print(
        f"torch {torch.__version__}, threads {torch.get_num_threads()}, extend of "
        f"{ROWS} rows, sample({BATCH})"
    )
    header = (
        f"{'rows':>9} {'buffer':<18} {'extend us':>10} {'x stock':>8} "
        f"{'sample us':>10} {'x stock':>8} {'B/row':>7} {'x stock':>8}"
    )
    print(header)
    for size in args.sizes:
        stock = make("stock", size)
        fill(stock, size, batches)
        stock_mem = bytes_per_row(stock)
        stock_ext_all, stock_smp_all = [], []
        rows = []
        for name in args.buffers:
            rb = make(name, size)
            fill(rb, size, batches)
            ext_all, smp_all, s_ext, s_smp = [], [], [], []
            for _ in range(args.blocks):
                e, s = measure(stock, batches, args.calls)
                s_ext += e
                s_smp += s
                e, s = measure(rb, batches, args.calls)
                ext_all += e
                smp_all += s
            stock_ext_all += s_ext
            stock_smp_all += s_smp
            rows.append(
                (
                    name,
                    statistics.median(ext_all),
                    statistics.median(s_ext),
                    statistics.median(smp_all),
                    statistics.median(s_smp),
                    bytes_per_row(rb),
                )
            )
            del rb
            gc.collect()
        se, ss = statistics.median(stock_ext_all), statistics.median(stock_smp_all)
        print(
            f"{size:>9} {'stock':<18} {se:>10.0f} {1.0:>8.2f} {ss:>10.0f} {1.0:>8.2f} "
            f"{stock_mem:>7.0f} {1.0:>8.2f}"
        )
        for name, e, e_ref, s, s_ref, mem in rows:
            # ratios against the stock blocks interleaved with this buffer's blocks
            print(
                f"{size:>9} {name:<18} {e:>10.0f} {e / e_ref:>8.2f} {s:>10.0f} "
                f"{s / s_ref:>8.2f} {mem:>7.0f} {mem / stock_mem:>8.2f}"
            )
        del stock
        gc.collect()


if __name__ == "__main__":
    main()
