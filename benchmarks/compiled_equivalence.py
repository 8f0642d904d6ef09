"""Compiled against eager SAC updates: the same losses over many fixed batches.

Two agents with the same initial weights, one eager and one with ``SACAgentConfig.compile``,
are fed the same ``--updates`` batches (UUV v1 full-batch shapes by default: obs 126, action 18,
batch 256; ``--case v2-hopper`` for the MuJoCo agent at Hopper's sizes). Inductor is told to
draw its random numbers from ATen's generator (``fallback_random``), and the global generator is
reseeded identically before each update, so both agents see the same policy samples; what
remains is floating-point reassociation in the compiled kernels, which the two trajectories
accumulate over the run. Prints the largest relative difference of each loss per block of
updates and of the final weights.

Run: ``OMP_NUM_THREADS=1 .venv/bin/python -m benchmarks.compiled_equivalence [--updates 1000]``
"""

from __future__ import annotations

import sys

if not __package__:  # run as a file: the imports below need the package
    sys.exit(
        "run it as a module, from the repository root: python -m benchmarks.compiled_equivalence"
    )

import argparse
import datetime
import platform
import time
import warnings

import torch
import torch._inductor.config
from torchrl.data import Bounded

from benchmarks.bench_sac_update import CASES, make_batch
from torchrl_bier.agents.sac import SACAgentConfig, make_sac_agent


def agents(case: str, precision: str):
    version, obs, act, low, high = CASES[case]
    if version == "v1":
        cfg = SACAgentConfig(full_batch_critics=True, shuffle_batch=False)
    else:
        cfg = SACAgentConfig.original_sac_v2()
    cfg = cfg.replace(precision=precision)
    spec = Bounded(low=low, high=high, shape=(act,))
    out = []
    for compile_ in (False, True):
        torch.manual_seed(0)
        out.append(
            make_sac_agent(
                observation_spec_or_dim=obs,
                action_spec=spec,
                config=cfg.replace(compile=compile_),
                seed=0,
            )
        )
    return out, (obs, act, low, high)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--updates", type=int, default=1000)
    parser.add_argument("--block", type=int, default=100)
    parser.add_argument("--case", default="v1", choices=list(CASES))
    parser.add_argument("--precision", default="fp32", choices=["fp32", "bf16"])
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    warnings.filterwarnings("ignore")
    t0 = time.perf_counter()
    with torch._inductor.config.patch(fallback_random=True):
        (eager, compiled), (obs, act, low, high) = agents(args.case, args.precision)
        print(
            f"date {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC; "
            f"{platform.machine()}, torch {torch.__version__}; case {args.case}, "
            f"{args.precision}, {args.updates} updates"
        )
        print(
            "| updates | "
            + " | ".join(
                [
                    "max rel. diff. " + k
                    for k in ("loss_actor", "loss_qvalue", "loss_value/alpha")
                ]
            )
            + " |"
        )
        print("|---|---|---|---|")
        worst = {}
        for i in range(args.updates):
            kw = dict(obs=obs, act=act, low=low, high=high)
            outs = []
            for agent in (eager, compiled):
                batch = make_batch(seed=10_000 + i, **kw)
                torch.manual_seed(i)
                outs.append(agent.update(batch))
            for key, value in outs[0].items():
                rel = abs(outs[1][key] - value) / max(abs(value), 1e-6)
                worst[key] = max(worst.get(key, 0.0), rel)
            if (i + 1) % args.block == 0:
                third = "loss_value" if "loss_value" in worst else "alpha"
                print(
                    f"| {i + 1 - args.block + 1}-{i + 1} | {worst['loss_actor']:.2e} | "
                    f"{worst['loss_qvalue']:.2e} | {worst[third]:.2e} |"
                )
                worst = {}
    diffs = [
        ((b - a).abs().max() / a.abs().max().clamp_min(1e-12)).item()
        for a, b in zip(
            eager.loss_module.parameters(),
            compiled.loss_module.parameters(),
            strict=True,
        )
    ]
    print(
        f"final weights: max relative difference {max(diffs):.2e} "
        f"(per tensor, against its largest entry); {time.perf_counter() - t0:.0f} s"
    )


if __name__ == "__main__":
    main()
