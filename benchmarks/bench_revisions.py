"""The same workloads timed on two revisions of the package: did a refactor change the speed?

Each revision is checked out into a temporary git worktree (``--head`` defaults to this working
tree) and the workloads run in a fresh process with that tree first on ``PYTHONPATH`` (the
process prints which ``torchrl_bier`` it imported). Processes alternate between the revisions
for ``--rounds`` rounds (the order flips every round, so both see the same load); each process
reports the median time of every workload, and the table gives, per workload, the median over
rounds of each revision and ``head / base`` (below 1: head is faster) with the range of the
per-round ratios. Workloads, at the UUV task's shapes (observation 126, action 18), one thread:

* ``bier extend`` / ``bier sample``: ``BIERReplayBuffer`` (defaults) filled to 1e5 sequential
  rows, then ``extend`` of 1,000 collector rows (two 500-step trajectories) and ``sample(256)``;
* ``cer extend`` / ``cer sample``: the same for ``CERReplayBuffer(capacity=1e5)``;
* ``env step N=1`` / ``env step N=1024``: ``make_uuv_env("train")`` (the full stack: vehicle,
  PID transform, observation), ``step`` + ``step_mdp`` with fixed poles, per batched step;
* ``sac update``: one ``make_sac_agent(config=SACAgentConfig.paper_v1()).update`` on a batch
  of 256.

Usage::

    OMP_NUM_THREADS=1 python -m benchmarks.bench_revisions --base d87693b --rounds 5
    OMP_NUM_THREADS=1 python -m benchmarks.bench_revisions --base d87693b --only bier
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OBS, ACT, ROWS, BATCH, EPISODE, FILL = 126, 18, 1000, 256, 500, 100_000


def _median_us(fn, calls: int, warmup: int = 3) -> float:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(calls):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1e6)
    return statistics.median(times)


def _collector_rows(seed: int):
    import torch
    from tensordict import TensorDict

    g = torch.Generator().manual_seed(seed)
    done = torch.zeros(ROWS, 1, dtype=torch.bool)
    done[EPISODE - 1 :: EPISODE] = True
    false = torch.zeros(ROWS, 1, dtype=torch.bool)
    return TensorDict(
        {
            "observation": torch.randn(ROWS, OBS, generator=g),
            "action": torch.rand(ROWS, ACT, generator=g),
            "done": false,
            "terminated": false,
            "truncated": false,
            ("collector", "traj_ids"): torch.arange(ROWS) // EPISODE + seed * 10,
            ("next", "observation"): torch.randn(ROWS, OBS, generator=g),
            ("next", "reward"): 40 * torch.rand(ROWS, 1, generator=g),
            ("next", "done"): done,
            ("next", "terminated"): false.clone(),
            ("next", "truncated"): done.clone(),
        },
        [ROWS],
    )


def _buffer_times(name: str, rb, stored, calls: int) -> dict:
    batches = [_collector_rows(seed) for seed in range(4)]
    i = 0
    while stored() < FILL:
        rb.extend(batches[i % 4])
        i += 1
    return {
        f"{name} extend": _median_us(lambda: rb.extend(batches[0]), calls),
        f"{name} sample": _median_us(lambda: rb.sample(BATCH), calls),
    }


def _env_time(n: int, calls: int) -> float:
    import torch

    from torchrl_bier.envs import make_uuv_env

    env = make_uuv_env("train", num_envs=n, seed=0)
    state = {"td": env.reset()}
    poles = torch.full((n, 18), 1.0)

    def step():
        td = state["td"]
        td.set("action", poles)
        state["td"] = env.step_mdp(env.step(td))

    return _median_us(step, calls, warmup=10)


def _sac_time(calls: int) -> float:
    import torch
    from tensordict import TensorDict
    from torchrl.data import Bounded

    from torchrl_bier.agents.sac import SACAgentConfig, make_sac_agent

    g = torch.Generator().manual_seed(0)
    batch = TensorDict(
        {
            "observation": torch.randn(BATCH, OBS, generator=g),
            "action": 0.025 + 3.3 * torch.rand(BATCH, ACT, generator=g),
            "next": {
                "observation": torch.randn(BATCH, OBS, generator=g),
                "reward": 40 * torch.rand(BATCH, 1, generator=g),
                "done": torch.zeros(BATCH, 1, dtype=torch.bool),
                "terminated": torch.zeros(BATCH, 1, dtype=torch.bool),
            },
        },
        [BATCH],
    )
    agent = make_sac_agent(
        observation_spec_or_dim=OBS,
        action_spec=Bounded(low=0.025, high=3.338, shape=(ACT,)),
        config=SACAgentConfig.paper_v1(),
        seed=0,
    )
    return _median_us(lambda: agent.update(batch), calls, warmup=5)


GROUPS = ("bier", "cer", "env", "sac")


def worker(calls: int, groups: tuple[str, ...] = GROUPS) -> dict:
    """One process's medians (microseconds) of the workloads of ``groups``, for the tree on
    the path."""
    import torch

    import torchrl_bier
    from torchrl_bier.replay_buffers import BIERReplayBuffer, CERReplayBuffer

    torch.set_num_threads(1)
    out = {"package": torchrl_bier.__file__}
    if "bier" in groups:
        bier = BIERReplayBuffer(sequential_capacity=FILL, batch_size=BATCH)
        out.update(
            _buffer_times("bier", bier, lambda: len(bier.storage.sequential), calls)
        )
    if "cer" in groups:
        cer = CERReplayBuffer(capacity=FILL, batch_size=BATCH)
        out.update(_buffer_times("cer", cer, lambda: len(cer.storage), calls))
    if "env" in groups:
        out["env step N=1"] = _env_time(1, 5 * calls)
        out["env step N=1024"] = _env_time(1024, max(5, calls // 4))
    if "sac" in groups:
        out["sac update"] = _sac_time(max(5, calls // 4))
    return out


def _run_worker(tree: Path, calls: int, groups: tuple[str, ...]) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree), OMP_NUM_THREADS="1")
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker"]
    cmd += ["--calls", str(calls), "--only", *groups]
    done = subprocess.run(
        cmd, env=env, cwd=tree, capture_output=True, text=True, check=True
    )
    result = json.loads(done.stdout.strip().splitlines()[-1])
    if not result["package"].startswith(str(tree)):
        raise RuntimeError(f"{tree}: imported {result['package']} instead")
    return result


def compare(
    trees: dict[str, Path], rounds: int, calls: int, groups: tuple[str, ...] = GROUPS
) -> list[dict]:
    """Alternating worker processes of both trees; per workload the medians and ratios."""
    results: dict[str, list[dict]] = {name: [] for name in trees}
    order = list(trees)
    for r in range(rounds):
        for name in order if r % 2 == 0 else order[::-1]:
            results[name].append(_run_worker(trees[name], calls, groups))
            print(f"round {r + 1}/{rounds}: {name} done", file=sys.stderr, flush=True)
    rows = []
    for key in [k for k in results["base"][0] if k != "package"]:
        base = [x[key] for x in results["base"]]
        head = [x[key] for x in results["head"]]
        ratios = [h / b for h, b in zip(head, base, strict=True)]
        rows.append(
            {
                "workload": key,
                "base_us": statistics.median(base),
                "head_us": statistics.median(head),
                "ratio": statistics.median(head) / statistics.median(base),
                "ratio_min": min(ratios),
                "ratio_max": max(ratios),
            }
        )
    return rows


def markdown(rows: list[dict], base: str, head: str) -> str:
    lines = [
        f"| workload | base `{base}` (us) | head `{head}` (us) | head / base "
        "| per-round range |",
        "|---|---:|---:|---:|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['workload']} | {r['base_us']:.0f} | {r['head_us']:.0f} | "
            f"{r['ratio']:.2f} | {r['ratio_min']:.2f}-{r['ratio_max']:.2f} |"
        )
    return "\n".join(lines)


def _checkout(rev: str, where: Path) -> Path:
    subprocess.run(
        ["git", "-C", str(ROOT), "worktree", "add", "--detach", str(where), rev],
        check=True,
        capture_output=True,
    )
    return where


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--base", required=False, default="HEAD", help="git revision")
    parser.add_argument(
        "--head", default=None, help="git revision (default: this working tree)"
    )
    parser.add_argument("--rounds", type=int, default=5, help="processes per revision")
    parser.add_argument("--calls", type=int, default=100, help="calls per workload")
    parser.add_argument(
        "--only", nargs="+", choices=GROUPS, default=list(GROUPS), help="workloads"
    )
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        print(json.dumps(worker(args.calls, tuple(args.only))))
        return
    if args.rounds < 1 or args.calls < 1:
        parser.error("--rounds and --calls must be >= 1")
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"base": _checkout(args.base, Path(tmp) / "base")}
        trees["head"] = (
            ROOT if args.head is None else _checkout(args.head, Path(tmp) / "head")
        )
        try:
            rows = compare(trees, args.rounds, args.calls, tuple(args.only))
        finally:
            for tree in trees.values():
                if tree != ROOT:
                    subprocess.run(
                        [
                            "git",
                            "-C",
                            str(ROOT),
                            "worktree",
                            "remove",
                            "--force",
                            str(tree),
                        ],
                        check=False,
                    )
    print(markdown(rows, args.base, args.head or "working tree"))


if __name__ == "__main__":
    main()
