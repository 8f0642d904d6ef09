"""What a bf16 matmul costs on this CPU at SAC's sizes, alone and between the ops around
it (one thread).

Rows: a 256 x 256 x 256 product (batch 256 through a 256-wide hidden layer) and a 256 x 11 x 256
one (Hopper's input layer), in fp32 and in bf16; then the 256^3 product followed by a LayerNorm,
an addition or a LeakyReLU on an unrelated fp32 tensor, against the sum of their separate times
(the difference is what an AMX product costs the ops that follow it); then the fp32 <-> bf16 casts
of a 256 x 256 activation. ``--isa AVX512_CORE_BF16`` re-runs the rows in a subprocess with oneDNN
limited to AVX512-BF16 (no AMX), via ``ONEDNN_MAX_CPU_ISA``.

Run: ``OMP_NUM_THREADS=1 .venv/bin/python -m benchmarks.bench_bf16_matmul [--isa AVX512_CORE_BF16]``
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time

import torch
import torch.nn.functional as F


def bench(fn, n: int = 200, repeats: int = 7) -> float:
    """Median over ``repeats`` of the thread CPU time per call, in microseconds."""
    for _ in range(20):
        fn()
    out = []
    for _ in range(repeats):
        t = time.thread_time()
        for _ in range(n):
            fn()
        out.append((time.thread_time() - t) / n * 1e6)
    return statistics.median(out)


def rows() -> list[tuple[str, float, float | None]]:
    torch.set_num_threads(1)
    g = torch.Generator().manual_seed(0)
    x, w = torch.randn(256, 256, generator=g), torch.randn(256, 256, generator=g)
    xs, ws = torch.randn(256, 11, generator=g), torch.randn(11, 256, generator=g)
    xb, wb, xsb, wsb = x.bfloat16(), w.bfloat16(), xs.bfloat16(), ws.bfloat16()
    other = torch.randn(256, 256, generator=g)
    ln_w, ln_b = torch.ones(256), torch.zeros(256)
    ops = {
        "LayerNorm": lambda: F.layer_norm(other, (256,), ln_w, ln_b),
        "add": lambda: other + 1.0,
        "LeakyReLU": lambda: F.leaky_relu(other, 0.01),
    }
    out = []
    mm = {"fp32": lambda: x @ w, "bf16": lambda: xb @ wb}
    t_mm = {k: bench(f) for k, f in mm.items()}
    out.append(("256x256x256 matmul", t_mm["fp32"], t_mm["bf16"]))
    out.append(("256x11x256 matmul", bench(lambda: xs @ ws), bench(lambda: xsb @ wsb)))
    for name, op in ops.items():
        t_op = bench(op)
        for dtype in ("fp32", "bf16"):
            f = mm[dtype]
            both = bench(lambda f=f, op=op: (f(), op()))
            out.append(
                (
                    f"256^3 {dtype} matmul then {name}: measured / sum of parts",
                    both,
                    t_mm[dtype] + t_op,
                )
            )
    out.append(
        (
            "cast 256x256 fp32->bf16 / bf16->fp32",
            bench(lambda: x.bfloat16()),
            bench(lambda: xb.float()),
        )
    )
    return out


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--isa", default=None, help="also run with ONEDNN_MAX_CPU_ISA set to this"
    )
    args = parser.parse_args(argv)
    print(
        f"torch {torch.__version__}, threads 1, "
        f"ONEDNN_MAX_CPU_ISA={os.environ.get('ONEDNN_MAX_CPU_ISA', 'default')}"
    )
    print("| row | us (fp32 / measured) | us (bf16 / sum) |")
    print("|---|---|---|")
    for name, a, b in rows():
        print(f"| {name} | {a:.0f} | {b:.0f} |")
    if args.isa:
        env = dict(os.environ, ONEDNN_MAX_CPU_ISA=args.isa, OMP_NUM_THREADS="1")
        subprocess.run([sys.executable, os.path.abspath(__file__)], env=env, check=True)


if __name__ == "__main__":
    main()
