"""Updates per second of one SAC update at the UUV sizes, against a plain-PyTorch
update, one thread.

Cases (``--versions``): ``v1`` (the paper's agent at the UUV sizes: obs 126, action 18,
batch 256, 2 x 256 LayerNorm + LeakyReLU), ``v2`` (``SACAgentConfig.original_sac_v2()``:
2 x 256 ReLU, Q targets, learned alpha, at the UUV sizes) and ``v2-hopper`` (the same v2
agent at Hopper-v5's sizes: obs 11, action 3). Rows (same batches for every row):

* ``stock``  - TorchRL's ``SACLoss`` (v1: V + target V + 2 Q + actor) driven by ``SACAgent`` with
  ``fast_loss=False`` and no shuffling: the stock loss, the same optimisers and target update.
* ``ours``   - ``make_sac_agent(...).update`` as the trainer calls it (``FastSACLoss``,
  batch shuffling on:
  a permuted copy of the rows the loss reads).
* ``ours-noshuffle`` - the same without the row permutation.
* ``ours-fullQ`` (v1 only) - ``full_batch_critics=True`` (every Q network on the whole batch, the
  paper's Eq. (13)), no shuffle: what a paper-configured run calls.
* ``plain``  - ``benchmarks/plain_sac.py``: the same mathematics in plain PyTorch (CleanRL style).
* ``ours-bf16`` - ``precision="bf16"`` (bf16 matmuls, fp32 master weights; for v1 on top of
  ``ours-fullQ``, for v2 on top of ``ours``).
* ``plain-fullQ`` (v1 only) - plain with both Q networks trained on the whole batch (more work);
  the plain reference of ``ours-fullQ`` and of v1's ``ours-bf16``.
* ``plain-autocast`` - plain (``plain-fullQ`` for v1) with its losses under
  ``torch.autocast("cpu", dtype=torch.bfloat16)``: what naive autocast gives (its Q
  values, LayerNorm and output layers run in bf16 too, unlike ``ours-bf16``).

Ratios: ``x plain`` columns divide ``plain``'s time by the variant's; ``x ref`` divides
the time of the variant's own plain reference (same mathematics, in fp32:
``plain-fullQ`` for v1's ``ours-fullQ`` and ``ours-bf16``, ``plain`` for the others) by
the variant's.

Every variant cycles through a pool of 8 distinct batches (as in training, no batch
stays cache-resident). Every variant is timed ``--iters`` updates per repeat; repeats
are interleaved (variant order rotates) so that the load of other processes on the
machine hits all variants alike; figures are medians over repeats and ratios are taken
against ``plain`` of the same run. The compute floor is the matmul FLOPs of one plain
update (counted at the ATen level, forward and backward) divided by the best measured
throughput of a 256 x 256 x 256 fp32 matmul in the same run. Besides wall-clock medians,
the table gives the thread's CPU time (``time.thread_time``) per update, median and
best: on a machine shared with other busy processes, CPU time is less disturbed by
descheduling than wall time.

Run: ``OMP_NUM_THREADS=1 .venv/bin/python -m benchmarks.bench_sac_update [--repeats 15 --iters 20]``
(``--markdown PATH`` also writes the table).
"""

from __future__ import annotations

import sys

if not __package__:  # run as a file: the imports below need the package
    sys.exit(
        "run it as a module, from the repository root: python -m benchmarks.bench_sac_update"
    )

import argparse
import datetime
import os
import platform
import statistics
import time
import warnings

import torch
from tensordict import TensorDict
from torchrl.data import Bounded

from benchmarks.plain_sac import PlainSAC
from torchrl_bier.agents.sac import SACAgentConfig, make_sac_agent

BATCH = 256
POOL = 8  # distinct batches cycled through (8 x 276 kB: larger than a core's L2 cache)
CASES = {
    # case: (version, observation dim, action dim, action low, action high)
    "v1": ("v1", 126, 18, 0.025, 3.338),  # the paper's UUV sizes
    "v2": ("v2", 126, 18, 0.025, 3.338),  # the MuJoCo v2 agent at the UUV sizes
    "v2-hopper": ("v2", 11, 3, -1.0, 1.0),  # the MuJoCo v2 agent at Hopper-v5's sizes
}
OBS, ACT = CASES["v1"][1:3]
LOW, HIGH = CASES["v1"][3:]


def make_batch(
    n: int = BATCH,
    seed: int = 0,
    *,
    obs: int = OBS,
    act: int = ACT,
    low: float = LOW,
    high: float = HIGH,
) -> TensorDict:
    g = torch.Generator().manual_seed(seed)
    return TensorDict(
        {
            "observation": torch.randn(n, obs, generator=g),
            "action": low + (high - low) * torch.rand(n, act, generator=g),
            "next": {
                "observation": torch.randn(n, obs, generator=g),
                "reward": 40 * torch.rand(n, 1, generator=g),
                "done": torch.rand(n, 1, generator=g) < 0.02,
                "terminated": torch.rand(n, 1, generator=g) < 0.02,
            },
        },
        [n],
    )


def variants(case: str, compiled: bool = False):
    """``({name: one-update callable}, {name: matmul FLOPs}, {name: plain reference
    name})`` for a case.

    ``compiled`` adds ``ours-compiled`` / ``ours-compiled-bf16`` (``SACAgentConfig.compile``, on
    top of ``ours-fullQ`` for v1 and ``ours`` for v2) and ``stock-compiled``.
    """
    version, obs, act, low, high = CASES[case]
    spec = Bounded(low=low, high=high, shape=(act,))
    if version == "v1":
        cfg = SACAgentConfig.paper_v1()
        plain_kw = {}
    else:
        cfg = SACAgentConfig.original_sac_v2()
        plain_kw = dict(
            layer_norm=False, activation=torch.nn.ReLU, critic_weight_decay=0.0
        )
    # a pool of distinct batches, cycled, so that no variant runs on a cache-resident batch
    # (in training every batch is freshly sampled)
    pool = [
        make_batch(seed=i, obs=obs, act=act, low=low, high=high) for i in range(POOL)
    ]
    tensors = [
        (
            td["observation"],
            td["action"],
            td["next", "reward"],
            td["next", "observation"],
            td["next", "terminated"],
        )
        for td in pool
    ]

    def cycling(fn, items):
        state = {"i": 0}

        def call():
            state["i"] = (state["i"] + 1) % len(items)
            return fn(items[state["i"]])

        return call

    def agent(config):
        return make_sac_agent(
            observation_spec_or_dim=obs, action_spec=spec, config=config, seed=0
        )

    out, refs = {}, {}
    out["stock"] = cycling(
        agent(cfg.replace(fast_loss=False, shuffle_batch=False)).update, pool
    )
    out["ours"] = cycling(agent(cfg).update, pool)
    if case != "v2-hopper":
        out["ours-noshuffle"] = cycling(
            agent(cfg.replace(shuffle_batch=False)).update, pool
        )
    if version == "v1":
        full = cfg.replace(full_batch_critics=True, shuffle_batch=False)
        out["ours-fullQ"] = cycling(agent(full).update, pool)
        out["ours-bf16"] = cycling(agent(full.replace(precision="bf16")).update, pool)
        refs.update(
            {
                "ours-fullQ": "plain-fullQ",
                "ours-bf16": "plain-fullQ",
                "plain-fullQ": "plain-fullQ",
            }
        )
    else:
        out["ours-bf16"] = cycling(agent(cfg.replace(precision="bf16")).update, pool)
    same_flops = {}
    if compiled:
        base = full if version == "v1" else cfg
        base_name = "ours-fullQ" if version == "v1" else "ours"
        for name, config in (
            ("ours-compiled", base.replace(compile=True)),
            ("ours-compiled-bf16", base.replace(compile=True, precision="bf16")),
            (
                "stock-compiled",
                cfg.replace(fast_loss=False, shuffle_batch=False, compile=True),
            ),
        ):
            # every compiled variant gets its own pool: a compiled graph guards on the keys of
            # its input, and the eager variants write "td_error" into theirs
            own = [td.clone() for td in pool]
            out[name] = cycling(agent(config).update, own)
            same_flops[name] = "stock" if name.startswith("stock") else base_name
            refs[name] = refs.get(base_name, "plain")
    lo, hi = torch.full((act,), low), torch.full((act,), high)
    plain = PlainSAC(
        obs_dim=obs, action_dim=act, low=lo, high=hi, version=version, **plain_kw
    )
    out["plain"] = cycling(lambda t: plain.update(*t), tensors)
    if version == "v1":
        plain_full = PlainSAC(
            obs_dim=obs,
            action_dim=act,
            low=lo,
            high=hi,
            version=version,
            q_full_batch=True,
        )
        out["plain-fullQ"] = cycling(lambda t: plain_full.update(*t), tensors)
    # plain (full-batch Q for v1) with its losses under torch.autocast(bf16): the naive
    # bf16 reference point
    plain_ac = PlainSAC(
        obs_dim=obs,
        action_dim=act,
        low=lo,
        high=hi,
        version=version,
        autocast=True,
        **(dict(q_full_batch=True) if version == "v1" else plain_kw),
    )
    out["plain-autocast"] = cycling(lambda t: plain_ac.update(*t), tensors)
    refs["plain-autocast"] = "plain-fullQ" if version == "v1" else "plain"
    flops = {
        name: matmul_flops(fn) for name, fn in out.items() if name not in same_flops
    }
    shapes = matmul_shapes(out["ours-fullQ" if version == "v1" else "ours"])
    flops.update({name: flops[src] for name, src in same_flops.items()})
    return out, flops, {name: refs.get(name, "plain") for name in out}, shapes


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


def matmul_shapes(fn) -> list[tuple[str, tuple[int, ...], tuple[int, ...]]]:
    """The (op, A shape, B shape) of every matmul one call of ``fn`` runs, forward and backward."""
    from torch.utils._python_dispatch import TorchDispatchMode

    aten = torch.ops.aten
    seen = []

    class _Record(TorchDispatchMode):
        def __torch_dispatch__(self, func, types, args=(), kwargs=None):
            packet = func.overloadpacket
            if packet in (aten.mm, aten.bmm):
                seen.append(("mm", tuple(args[0].shape), tuple(args[1].shape)))
            elif packet in (aten.addmm, aten.baddbmm):
                seen.append(("mm", tuple(args[1].shape), tuple(args[2].shape)))
            return func(*args, **(kwargs or {}))

    with _Record():
        fn()
    return seen


def matmul_floor_ms(shapes, dtype: torch.dtype, reps: int = 20) -> float:
    """Time of the update's matmuls alone, replayed at their own shapes in ``dtype``
    (best of ``reps``).

    The floor of an update on this core: every other op (elementwise, LayerNorm, the optimiser)
    costs extra. Operands are fresh tensors, so no operand stays cache-resident across products
    any more than in the update itself.
    """
    operands = [
        (torch.randn(a, dtype=dtype), torch.randn(b, dtype=dtype)) for _, a, b in shapes
    ]
    best = float("inf")
    for _ in range(reps):
        t = time.perf_counter()
        for x, y in operands:
            torch.matmul(x, y)
        best = min(best, time.perf_counter() - t)
    return best * 1e3


def matmul_gflops(reps: int = 200) -> float:
    a, b = torch.randn(256, 256), torch.randn(256, 256)
    for _ in range(20):
        a @ b
    t = time.perf_counter()
    for _ in range(reps):
        a @ b
    return 2 * 256**3 * reps / (time.perf_counter() - t) / 1e9


def run(version: str, repeats: int, iters: int, warmup: int, compiled: bool = False):
    fns, flops, refs, shapes = variants(version, compiled)
    names = list(fns)
    for name in names:
        for _ in range(warmup):
            fns[name]()
    times = {name: [] for name in names}
    cpu = {name: [] for name in names}
    gflops, floors = [], {"fp32": [], "bf16": []}
    for r in range(repeats):
        order = names[r % len(names) :] + names[: r % len(names)]
        gflops.append(matmul_gflops())
        floors["fp32"].append(matmul_floor_ms(shapes, torch.float32, reps=5))
        floors["bf16"].append(matmul_floor_ms(shapes, torch.bfloat16, reps=5))
        for name in order:
            t, c = time.perf_counter(), time.thread_time()
            for _ in range(iters):
                fns[name]()
            times[name].append((time.perf_counter() - t) / iters * 1e3)
            cpu[name].append((time.thread_time() - c) / iters * 1e3)
    med = {name: statistics.median(v) for name, v in times.items()}
    cpu_med = {name: statistics.median(v) for name, v in cpu.items()}
    cpu_min = {name: min(v) for name, v in cpu.items()}
    # the least disturbed measurement of the machine's matmul throughput
    gf = max(gflops)
    floor_ms = flops["plain"] / (gf * 1e9) * 1e3
    rows = []
    for name in names:
        ref = refs[name]
        rows.append(
            (
                version,
                name,
                med[name],
                1e3 / med[name],
                med["plain"] / med[name],
                cpu_med[name],
                cpu_med["plain"] / cpu_med[name],
                cpu_min["plain"] / cpu_min[name],
                ref,
                cpu_med[ref] / cpu_med[name],
            )
        )
    floor = {k: min(v) for k, v in floors.items()}
    achieved = {
        name: floor["bf16" if "bf16" in name else "fp32"] / cpu_min[name]
        for name in names
        if name.startswith("ours")
    }
    return rows, gf, flops, floor_ms, floor, achieved, len(shapes)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--iters", type=int, default=20)
    parser.add_argument("--warmup", type=int, default=10)
    parser.add_argument(
        "--versions", default="v1,v2,v2-hopper", help=f"cases among {tuple(CASES)}"
    )
    parser.add_argument(
        "--markdown", default=None, help="also write the table to this file"
    )
    parser.add_argument(
        "--compiled",
        action="store_true",
        help="add the compiled variants (SACAgentConfig.compile; ~1-2 min of compilation)",
    )
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    torch.manual_seed(0)
    warnings.filterwarnings("ignore")
    lines = [
        f"date: {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M UTC}; "
        f"machine: {platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} cores (shared), torch {torch.__version__}, threads "
        f"{torch.get_num_threads()}",
        "command: OMP_NUM_THREADS=1 python -m benchmarks.bench_sac_update --repeats "
        f"{args.repeats} --iters {args.iters} --versions {args.versions}"
        + (" --compiled" if args.compiled else ""),
        "",
        "| version | variant | wall ms/update (median) | updates/s "
        "| x plain (wall, median) | CPU ms/update (median) | x plain (CPU, median) "
        "| x plain (CPU, best) | x ref (CPU, median) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    footer = []
    for version in args.versions.split(","):
        rows, gf, flops, floor_ms, floor, achieved, n_mm = run(
            version, args.repeats, args.iters, args.warmup, args.compiled
        )
        for v, name, ms, ups, ratio, cms, cratio, bratio, ref, rratio in rows:
            lines.append(
                f"| {v} | {name} | {ms:.2f} | {ups:.1f} | {ratio:.2f} | {cms:.2f} | "
                f"{cratio:.2f} | {bratio:.2f} | "
                f"{rratio:.2f} ({ref}) |"
            )
        footer.append(
            f"{version}: matmul FLOPs per update: "
            + ", ".join(f"{k} {v / 1e6:.0f}" for k, v in flops.items())
            + " MFLOP; "
            f"256x256x256 matmul {gf:.1f} GFLOP/s (best of the run) -> compute floor "
            f"{floor_ms:.2f} ms/update "
            f"({1e3 / floor_ms:.0f} updates/s)"
        )
        footer.append(
            f"{version}: floor at the update's own {n_mm} matmul shapes (replayed, best): "
            f"fp32 {floor['fp32']:.2f} ms, bf16 {floor['bf16']:.2f} ms; floor / achieved "
            "(CPU, best; bf16 rows against the bf16 floor): "
            + ", ".join(f"{k} {v:.2f}" for k, v in achieved.items())
        )
    text = "\n".join(lines + [""] + footer)
    print(text)
    if args.markdown:
        with open(args.markdown, "w") as f:
            f.write(text + "\n")


if __name__ == "__main__":
    main()
