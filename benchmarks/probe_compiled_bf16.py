"""Probe (not a package feature): how much would fusing the casts buy? ``torch.compile``
on the plain update.

The eager ``precision="bf16"`` update gains little on one CPU core because every bf16 matmul
sits between fp32 ops (LayerNorm, the output layers) and each fp32 <-> bf16 cast is a separate
pass over the activations (docs/benchmarks/sac_update.md). This probe compiles the *plain*
full-batch SAC v1 losses of ``plain_sac.py`` (forward and backward, with Inductor, which fuses
casts and elementwise ops into its own kernels) in fp32 and under bf16 autocast, and times them
against the eager fp32 plain update, interleaved, at the UUV sizes. Compilation takes about a
minute per mode on the 2-core VM; the optimiser steps and the Polyak step stay eager.

Run: ``OMP_NUM_THREADS=1 .venv/bin/python -m benchmarks.probe_compiled_bf16 [--repeats 10]``
"""

from __future__ import annotations

import sys

if not __package__:  # run as a file: the imports below need the package
    sys.exit(
        "run it as a module, from the repository root: python -m benchmarks.probe_compiled_bf16"
    )

import argparse
import statistics
import time
import warnings

import torch

from benchmarks.plain_sac import PlainSAC

OBS, ACT, BATCH = 126, 18, 256


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--iters", type=int, default=10)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    warnings.filterwarnings("ignore")
    low, high = torch.full((ACT,), 0.025), torch.full((ACT,), 3.338)
    pool = []
    for seed in range(8):
        g = torch.Generator().manual_seed(seed)
        pool.append(
            (
                torch.randn(BATCH, OBS, generator=g),
                low + (high - low) * torch.rand(BATCH, ACT, generator=g),
                40 * torch.rand(BATCH, 1, generator=g),
                torch.randn(BATCH, OBS, generator=g),
                torch.rand(BATCH, 1, generator=g) < 0.02,
            )
        )
    runs = {}
    eager = PlainSAC(obs_dim=OBS, action_dim=ACT, low=low, high=high, q_full_batch=True)
    runs["eager fp32 (plain-fullQ)"] = lambda i: eager.update(*pool[i % 8])
    compile_s = {}
    for mode in ("fp32", "bf16"):
        sac = PlainSAC(
            obs_dim=OBS, action_dim=ACT, low=low, high=high, q_full_batch=True
        )

        def total(*t, sac=sac, mode=mode):
            if mode == "bf16":
                with torch.autocast("cpu", dtype=torch.bfloat16):
                    out = sac.losses(*t)
            else:
                out = sac.losses(*t)
            return sum(v.float() for v in out.values())

        compiled = torch.compile(total)
        opts = [sac.actor_opt, sac.q_opt, sac.v_opt]

        def update(i, sac=sac, compiled=compiled, opts=opts):
            loss = compiled(*pool[i % 8])
            for opt in opts:
                opt.zero_grad(set_to_none=True)
            loss.backward()
            for opt in opts:
                opt.step()
            with torch.no_grad():
                torch._foreach_lerp_(sac.target, sac.online, sac.tau)

        t = time.perf_counter()
        update(0)
        update(1)
        compile_s[mode] = time.perf_counter() - t
        runs[f"compiled {mode}"] = update
    times = {name: [] for name in runs}
    names = list(runs)
    for r in range(args.repeats):
        for name in names[r % len(names) :] + names[: r % len(names)]:
            t = time.thread_time()
            for i in range(args.iters):
                runs[name](i)
            times[name].append((time.thread_time() - t) / args.iters * 1e3)
    base = statistics.median(times[names[0]])
    print(
        f"compile time: fp32 {compile_s['fp32']:.0f} s, bf16 {compile_s['bf16']:.0f} s"
    )
    print("| variant | CPU ms/update (median) | x eager fp32 |")
    print("|---|---|---|")
    for name in names:
        med = statistics.median(times[name])
        print(f"| {name} | {med:.2f} | {base / med:.2f} |")


if __name__ == "__main__":
    main()
