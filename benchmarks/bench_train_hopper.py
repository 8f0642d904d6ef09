"""End-to-end training throughput on Hopper-v5: ``torchrl-bier train`` vs a plain-PyTorch loop.

Both run SAC v2 with the original SAC paper's networks (2 x 256 ReLU), batch 256, one update per
environment step (update-to-data 1), one thread, on the same gymnasium ``Hopper-v5``. The plain
loop (CleanRL style) steps gymnasium directly, keeps a preallocated tensor ring buffer with
uniform sampling and uses ``benchmarks/plain_sac.py``'s update. Ours is the real trainer
(Collector -> buffer -> ``SACAgent.update``), timed between collector batches after the warm-up,
with the stock uniform buffer and with BIER. Each configuration runs ``--repeats`` times,
interleaved, and the medians are reported with the ratio to the plain loop of the same run.

    OMP_NUM_THREADS=1 .venv/bin/python -m benchmarks.bench_train_hopper --frames 2000 --repeats 3
"""

from __future__ import annotations

import sys

if not __package__:  # run as a file: the imports below need the package
    sys.exit(
        "run it as a module, from the repository root: python -m benchmarks.bench_train_hopper"
    )

import argparse
import os
import platform
import statistics
import tempfile
import time

import gymnasium as gym
import torch
from torch import nn

from benchmarks.plain_sac import PlainSAC
from torchrl_bier.training import Trainer, apply_overrides, get_preset


def plain_loop(frames: int, warmup: int, seed: int) -> float:
    """Steps/s of the learning phase of a plain-PyTorch SAC v2 loop."""
    env = gym.make("Hopper-v5")
    obs, _ = env.reset(seed=seed)
    od, ad = env.observation_space.shape[0], env.action_space.shape[0]
    low = torch.as_tensor(env.action_space.low, dtype=torch.float32)
    high = torch.as_tensor(env.action_space.high, dtype=torch.float32)
    sac = PlainSAC(
        obs_dim=od,
        action_dim=ad,
        low=low,
        high=high,
        version="v2",
        layer_norm=False,
        activation=nn.ReLU,
        critic_weight_decay=0.0,
    )
    cap = warmup + frames
    b_obs = torch.zeros(cap, od)
    b_next = torch.zeros(cap, od)
    b_act = torch.zeros(cap, ad)
    b_rew = torch.zeros(cap, 1)
    b_term = torch.zeros(cap, 1, dtype=torch.bool)
    g = torch.Generator().manual_seed(seed)
    t0 = None
    for step in range(cap):
        if step == warmup:
            t0 = time.perf_counter()
        if step < warmup:
            act = env.action_space.sample()
        else:
            with torch.no_grad():
                a, _ = sac.sample(torch.as_tensor(obs, dtype=torch.float32)[None])
            act = a[0].numpy()
        nobs, rew, term, trunc, _ = env.step(act)
        b_obs[step] = torch.as_tensor(obs)
        b_next[step] = torch.as_tensor(nobs)
        b_act[step] = torch.as_tensor(act)
        b_rew[step] = float(rew)
        b_term[step] = bool(term)
        obs = nobs
        if term or trunc:
            obs, _ = env.reset()
        if step >= warmup:
            idx = torch.randint(0, step + 1, (256,), generator=g)
            sac.update(b_obs[idx], b_act[idx], b_rew[idx], b_next[idx], b_term[idx])
    return frames / (time.perf_counter() - t0)


def ours(frames: int, warmup: int, seed: int, buffer: str) -> float:
    """Steps/s of the learning phase of ``Trainer`` (Collector -> buffer -> update)."""
    stamps = []
    with tempfile.TemporaryDirectory() as tmp:
        cfg = apply_overrides(
            get_preset("hopper"),
            [
                f"log_dir={tmp}",
                f"seed={seed}",
                f"buffer.kind={buffer}",
                f"total_frames={warmup + frames}",
                "frames_per_batch=250",
                f"init_random_frames={warmup}",
                "eval_every_frames=0",
                "checkpoint_every_updates=0",
                "progress=false",
                "utd_ratio=1",
            ],
        )
        trainer = Trainer(
            cfg,
            on_iteration=lambda tr, _: stamps.append((tr.frames, time.perf_counter())),
        )
        trainer.train()
    (f0, t0), (f1, t1) = next(s for s in stamps if s[0] >= warmup), stamps[-1]
    return (f1 - f0) / (t1 - t0)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--frames", type=int, default=2000, help="timed learning steps")
    p.add_argument("--warmup", type=int, default=1000)
    p.add_argument("--repeats", type=int, default=3)
    args = p.parse_args()
    torch.set_num_threads(1)
    runs = {
        "plain PyTorch loop": [],
        "torchrl-bier train, uniform": [],
        "torchrl-bier train, BIER": [],
    }
    for r in range(args.repeats):
        runs["plain PyTorch loop"].append(plain_loop(args.frames, args.warmup, r))
        runs["torchrl-bier train, uniform"].append(
            ours(args.frames, args.warmup, r, "uniform")
        )
        runs["torchrl-bier train, BIER"].append(
            ours(args.frames, args.warmup, r, "bier")
        )
    base = statistics.median(runs["plain PyTorch loop"])
    print("# Hopper-v5 end-to-end SAC v2 throughput, UTD 1, batch 256, 1 thread")
    print(
        f"# {time.strftime('%Y-%m-%d')}, {platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} cores, torch {torch.__version__}; {args.frames} timed steps after "
        f"{args.warmup} warm-up, median of {args.repeats}"
    )
    print("| loop | env steps/s (median) | runs | ratio to plain |")
    print("|---|---|---|---|")
    for name, vals in runs.items():
        med = statistics.median(vals)
        print(
            f"| {name} | {med:.1f} | {', '.join(f'{v:.1f}' for v in vals)} | {med / base:.2f}x |"
        )


if __name__ == "__main__":
    main()
