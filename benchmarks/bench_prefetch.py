"""``prefetch``: what it buys in a training loop, and what TorchRL's own does to CER.

Speed: a loop of ``extend(1000 rows)`` then 250 iterations of ``sample(256)`` + an update
(forward and backward of a 256x256 MLP critic on the UUV task's shapes, about the
cost of one SAC update here), for BIER and CER with ``prefetch`` None, 1 and 2
(:mod:`torchrl_bier.prefetch`), in blocks interleaved with blocks of ``prefetch=None``
(same run, same load). The table reports the median time per iteration and its ratio to
``prefetch=None``. The batch is drawn in a second thread while the update runs, so the
gain is at most the sampling time, and only where a second core is free.

Coverage: CER's promise (every new step in one of the ``K`` batches after an ``extend``,
``K`` announced by ``set_period``) with ``CERReplayBuffer(prefetch=n)`` and with TorchRL's
own ``prefetch=n`` on the same storage, sampler and writer: the share of new steps that
reached no batch of their period (batches of 8, 1000 new steps over 250 batches).

Usage::

    OMP_NUM_THREADS=1 python -m benchmarks.bench_prefetch
    OMP_NUM_THREADS=1 python -m benchmarks.bench_prefetch --blocks 3 --periods 4
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch
from tensordict import TensorDict
from torch import nn
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

from torchrl_bier.replay_buffers import BIERReplayBuffer, CERReplayBuffer
from torchrl_bier.samplers import CombinedSampler
from torchrl_bier.writers import FlatteningWriter

OBS, ACT, ROWS, BATCH, UPDATES = 126, 18, 1000, 256, 250


def rows(seed: int, start: int = 0) -> TensorDict:
    g = torch.Generator().manual_seed(seed)
    done = torch.zeros(ROWS, 1, dtype=torch.bool)
    done[499::500] = True
    return TensorDict(
        {
            "id": torch.arange(start, start + ROWS),
            "observation": torch.randn(ROWS, OBS, generator=g),
            "action": torch.rand(ROWS, ACT, generator=g),
            ("collector", "traj_ids"): torch.arange(ROWS) // 500 + seed * 10,
            ("next", "observation"): torch.randn(ROWS, OBS, generator=g),
            ("next", "reward"): torch.rand(ROWS, 1, generator=g),
            ("next", "done"): done,
        },
        [ROWS],
    )


def make(kind: str, prefetch):
    gen = torch.Generator().manual_seed(0)
    if kind == "bier":
        return BIERReplayBuffer(
            sequential_capacity=200_000,
            reward_window=5_000,
            batch_size=BATCH,
            generator=gen,
            prefetch=prefetch,
        )
    return CERReplayBuffer(
        capacity=200_000, batch_size=BATCH, generator=gen, prefetch=prefetch
    )


def critic_update():
    net = nn.Sequential(
        nn.Linear(OBS + ACT, 256), nn.ReLU(), nn.Linear(256, 256), nn.ReLU()
    )
    net.append(nn.Linear(256, 1))
    opt = torch.optim.Adam(net.parameters(), lr=1e-4)

    def update(batch):
        x = torch.cat([batch["observation"], batch["action"]], -1)
        loss = (net(x) - batch["next", "reward"]).pow(2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()

    return update


def block(rb, update, period: int) -> float:
    """Seconds per iteration over one period (extend, then UPDATES sample + update)."""
    rb.extend(rows(period, start=period * ROWS))
    rb.sampler.set_period(UPDATES)
    t0 = time.perf_counter()
    for _ in range(UPDATES):
        update(rb.sample())
    return (time.perf_counter() - t0) / UPDATES


def speed(blocks: int, fill: int) -> None:
    update = critic_update()
    print(f"{'buffer':<6} {'prefetch':>8} {'ms/iteration':>13} {'vs None':>8}")
    for kind in ("bier", "cer"):
        buffers = {prefetch: make(kind, prefetch) for prefetch in (None, 1, 2)}
        for rb in buffers.values():
            for i in range(fill):
                rb.extend(rows(i, start=i * ROWS))
        times = {prefetch: [] for prefetch in buffers}
        period = fill
        for _ in range(blocks):
            for prefetch in (None, 1, None, 2):
                times[prefetch].append(block(buffers[prefetch], update, period))
                period += 1
        base = statistics.median(times[None])
        for prefetch, values in times.items():
            med = statistics.median(values)
            print(
                f"{kind:<6} {prefetch!s:>8} {med * 1e3:>13.2f} {med / base:>8.2f}",
                flush=True,
            )
        for rb in buffers.values():
            rb.shutdown()


def coverage(periods: int, prefetch: int) -> None:
    """Share of new steps in no batch of their period (batches of 8 over 20,000 older
    rows, so that uniform draws rarely hit a new row by chance)."""
    size, period = 8, ROWS // 4

    def missed(rb) -> float:
        for i in range(20):
            rb.extend(rows(i, start=i * ROWS))
        lost = total = 0
        for p in range(20, 20 + periods):
            data = rows(p, start=p * ROWS)
            rb.extend(data)
            rb.sampler.set_period(period)
            seen = set()
            for _ in range(period):
                seen.update(rb.sample()["id"].tolist())
                time.sleep(0.0005)  # the update: the thread draws meanwhile
            new = set(data["id"].tolist())
            lost += len(new - seen)
            total += len(new)
        rb.shutdown()
        return lost / total

    ours = CERReplayBuffer(capacity=100_000, batch_size=size, prefetch=prefetch)
    stock = TensorDictReplayBuffer(
        storage=LazyTensorStorage(100_000),
        sampler=CombinedSampler(),
        writer=FlatteningWriter(),
        batch_size=size,
        prefetch=prefetch,
    )
    print(
        f"CER, prefetch={prefetch}: new steps in no batch of their period: "
        f"CERReplayBuffer {missed(ours):.2%}, TorchRL's prefetch {missed(stock):.2%}",
        flush=True,
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--blocks", type=int, default=5)
    parser.add_argument("--fill", type=int, default=50, help="extends of 1000 rows")
    parser.add_argument("--periods", type=int, default=4)
    args = parser.parse_args()
    torch.set_num_threads(1)
    for prefetch in (1, 2):
        coverage(args.periods, prefetch)
    speed(args.blocks, args.fill)


if __name__ == "__main__":
    main()
