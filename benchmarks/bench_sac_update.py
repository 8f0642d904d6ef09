"""Updates per second of one SAC update at the UUV sizes, against a plain-PyTorch update, one thread.

Rows (same batch, same sizes: obs 126, action 18, batch 256, 2 x 256 LayerNorm + LeakyReLU):

* ``stock``  - TorchRL's ``SACLoss`` (v1: V + target V + 2 Q + actor) driven by ``SACAgent`` with
  ``fast_loss=False`` and no shuffling: the stock loss, the same optimisers and target update.
* ``ours``   - ``make_sac_agent(...).update`` as the trainer calls it (``FastSACLoss``, batch shuffling on:
  a permuted copy of the rows the loss reads).
* ``ours-noshuffle`` - the same without the row permutation.
* ``ours-fullQ`` (v1 only) - ``full_batch_critics=True`` (every Q network on the whole batch, the
  paper's Eq. (13)), no shuffle: what a paper-configured run calls.
* ``plain``  - ``benchmarks/plain_sac.py``: the same mathematics in plain PyTorch (CleanRL style).
* ``plain-fullQ`` (v1 only) - plain with both Q networks trained on the whole batch (more work);
  the plain reference of ``ours-fullQ``.

Ratios: ``x plain`` columns divide ``plain``'s time by the variant's; ``x ref`` divides the time of
the variant's own plain reference (same mathematics: ``plain-fullQ`` for ``ours-fullQ``, ``plain``
for the others) by the variant's.

Every variant cycles through a pool of 8 distinct batches (as in training, no batch stays
cache-resident). Every variant is timed ``--iters`` updates per repeat; repeats are interleaved (variant order
rotates) so that the load of other processes on the machine hits all variants alike; figures are
medians over repeats and ratios are taken against ``plain`` of the same run. The compute floor is
the matmul FLOPs of one plain update (counted at the ATen level, forward and backward) divided by the best measured
throughput of a 256 x 256 x 256 fp32 matmul in the same run. Besides wall-clock medians, the table
gives the thread's CPU time (``time.thread_time``) per update, median and best: on a machine
shared with other busy processes, CPU time is less disturbed by descheduling than wall time.

Run: ``OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_sac_update.py [--repeats 15 --iters 20]``
(``--markdown PATH`` also writes the table).
"""
from __future__ import annotations

import argparse
import datetime
import os
import platform
import statistics
import sys
import time
import warnings

import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from plain_sac import PlainSAC  # noqa: E402

from tensordict import TensorDict  # noqa: E402
from torchrl.data import Bounded  # noqa: E402

from torchrl_bier.agents.sac import SACAgentConfig, make_sac_agent  # noqa: E402

OBS, ACT, BATCH = 126, 18, 256
POOL = 8  # distinct batches cycled through (8 x 276 kB: larger than a core's L2 cache)
LOW, HIGH = 0.025, 3.338


def make_batch(n: int = BATCH, seed: int = 0) -> TensorDict:
    g = torch.Generator().manual_seed(seed)
    return TensorDict(
        {
            "observation": torch.randn(n, OBS, generator=g),
            "action": LOW + (HIGH - LOW) * torch.rand(n, ACT, generator=g),
            "next": {
                "observation": torch.randn(n, OBS, generator=g),
                "reward": 40 * torch.rand(n, 1, generator=g),
                "done": torch.rand(n, 1, generator=g) < 0.02,
                "terminated": torch.rand(n, 1, generator=g) < 0.02,
            },
        },
        [n],
    )


def variants(version: str):
    spec = Bounded(low=LOW, high=HIGH, shape=(ACT,))
    if version == "v1":
        cfg = SACAgentConfig.paper_v1()
        plain_kw = {}
    else:
        cfg = SACAgentConfig.original_sac_v2()
        plain_kw = dict(layer_norm=False, activation=torch.nn.ReLU, critic_weight_decay=0.0)
    # a pool of distinct batches, cycled, so that no variant runs on a cache-resident batch
    # (in training every batch is freshly sampled)
    pool = [make_batch(seed=i) for i in range(POOL)]
    tensors = [
        (td["observation"], td["action"], td["next", "reward"], td["next", "observation"], td["next", "terminated"])
        for td in pool
    ]

    def cycling(fn, items):
        state = {"i": 0}

        def call():
            state["i"] = (state["i"] + 1) % len(items)
            return fn(items[state["i"]])

        return call

    out = {}
    stock = make_sac_agent(observation_spec_or_dim=OBS, action_spec=spec, config=cfg.replace(fast_loss=False, shuffle_batch=False), seed=0)
    out["stock"] = cycling(stock.update, pool)
    ours = make_sac_agent(observation_spec_or_dim=OBS, action_spec=spec, config=cfg, seed=0)
    out["ours"] = cycling(ours.update, pool)
    ours_ns = make_sac_agent(observation_spec_or_dim=OBS, action_spec=spec, config=cfg.replace(shuffle_batch=False), seed=0)
    out["ours-noshuffle"] = cycling(ours_ns.update, pool)
    if version == "v1":
        ours_full = make_sac_agent(observation_spec_or_dim=OBS, action_spec=spec,
                                   config=cfg.replace(full_batch_critics=True, shuffle_batch=False), seed=0)
        out["ours-fullQ"] = cycling(ours_full.update, pool)
    low, high = torch.full((ACT,), LOW), torch.full((ACT,), HIGH)
    plain = PlainSAC(obs_dim=OBS, action_dim=ACT, low=low, high=high, version=version, **plain_kw)
    out["plain"] = cycling(lambda t: plain.update(*t), tensors)
    if version == "v1":
        plain_full = PlainSAC(obs_dim=OBS, action_dim=ACT, low=low, high=high, version=version, q_full_batch=True)
        out["plain-fullQ"] = cycling(lambda t: plain_full.update(*t), tensors)
    flops = {name: matmul_flops(out[name]) for name in ("plain", "ours", "stock")}
    if version == "v1":
        flops.update({name: matmul_flops(out[name]) for name in ("plain-fullQ", "ours-fullQ")})
    return out, flops


def matmul_flops(fn) -> int:
    """Matmul FLOPs (forward and backward) of one call of ``fn``, counted at the ATen level.

    (``torch.utils.flop_counter.FlopCounterMode`` counts the same products, but its module tracker
    cannot walk TensorDict modules.)
    """
    from torch.utils._python_dispatch import TorchDispatchMode

    aten = torch.ops.aten
    total = [0]

    class _Count(TorchDispatchMode):
        def __torch_dispatch__(self, func, types, args=(), kwargs=None):
            packet = func.overloadpacket
            if packet in (aten.mm, aten.bmm):
                a, b = args[0], args[1]
                total[0] += 2 * a.numel() * b.shape[-1]
            elif packet in (aten.addmm, aten.baddbmm):
                a, b = args[1], args[2]
                total[0] += 2 * a.numel() * b.shape[-1]
            return func(*args, **(kwargs or {}))

    with _Count():
        fn()
    return total[0]


def matmul_gflops(reps: int = 200) -> float:
    a, b = torch.randn(256, 256), torch.randn(256, 256)
    for _ in range(20):
        a @ b
    t = time.perf_counter()
    for _ in range(reps):
        a @ b
    return 2 * 256**3 * reps / (time.perf_counter() - t) / 1e9


REFERENCE = {"ours-fullQ": "plain-fullQ", "plain-fullQ": "plain-fullQ"}
"""The plain variant computing the same mathematics as each variant (``plain`` when not listed)."""


def run(version: str, repeats: int, iters: int, warmup: int):
    fns, flops = variants(version)
    names = list(fns)
    for name in names:
        for _ in range(warmup):
            fns[name]()
    times = {name: [] for name in names}
    cpu = {name: [] for name in names}
    gflops = []
    for r in range(repeats):
        order = names[r % len(names):] + names[: r % len(names)]
        gflops.append(matmul_gflops())
        for name in order:
            t, c = time.perf_counter(), time.thread_time()
            for _ in range(iters):
                fns[name]()
            times[name].append((time.perf_counter() - t) / iters * 1e3)
            cpu[name].append((time.thread_time() - c) / iters * 1e3)
    med = {name: statistics.median(v) for name, v in times.items()}
    cpu_med = {name: statistics.median(v) for name, v in cpu.items()}
    cpu_min = {name: min(v) for name, v in cpu.items()}
    gf = max(gflops)  # the least disturbed measurement of the machine's matmul throughput
    floor_ms = flops["plain"] / (gf * 1e9) * 1e3
    rows = []
    for name in names:
        ref = REFERENCE.get(name, "plain")
        rows.append((version, name, med[name], 1e3 / med[name], med["plain"] / med[name],
                     cpu_med[name], cpu_med["plain"] / cpu_med[name], cpu_min["plain"] / cpu_min[name],
                     ref, cpu_med[ref] / cpu_med[name]))
    return rows, gf, flops, floor_ms


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--iters", type=int, default=20)
    parser.add_argument("--warmup", type=int, default=10)
    parser.add_argument("--versions", default="v1,v2")
    parser.add_argument("--markdown", default=None, help="also write the table to this file")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    torch.manual_seed(0)
    warnings.filterwarnings("ignore")
    lines = [
        f"date: {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M UTC}; machine: {platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} cores (shared), torch {torch.__version__}, threads {torch.get_num_threads()}",
        f"command: OMP_NUM_THREADS=1 python benchmarks/bench_sac_update.py --repeats {args.repeats} --iters {args.iters} --versions {args.versions}",
        "",
        "| version | variant | wall ms/update (median) | updates/s | x plain (wall, median) | CPU ms/update (median) | x plain (CPU, median) | x plain (CPU, best) | x ref (CPU, median) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    footer = []
    for version in args.versions.split(","):
        rows, gf, flops, floor_ms = run(version, args.repeats, args.iters, args.warmup)
        for v, name, ms, ups, ratio, cms, cratio, bratio, ref, rratio in rows:
            lines.append(f"| {v} | {name} | {ms:.2f} | {ups:.1f} | {ratio:.2f} | {cms:.2f} | {cratio:.2f} | {bratio:.2f} | "
                         f"{rratio:.2f} ({ref}) |")
        footer.append(
            f"{version}: matmul FLOPs per update: " + ", ".join(f"{k} {v / 1e6:.0f}" for k, v in flops.items()) + " MFLOP; "
            f"256x256x256 matmul {gf:.1f} GFLOP/s (best of the run) -> compute floor {floor_ms:.2f} ms/update "
            f"({1e3 / floor_ms:.0f} updates/s)"
        )
    text = "\n".join(lines + [""] + footer)
    print(text)
    if args.markdown:
        with open(args.markdown, "w") as f:
            f.write(text + "\n")


if __name__ == "__main__":
    main()
