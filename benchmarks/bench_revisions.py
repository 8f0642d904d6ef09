"""The same workloads timed on two revisions of the package: did a refactor change the speed?

Each revision is checked out into a temporary git worktree (``--head`` defaults to this working
tree). Both are imported into ONE process, one after the other (``torchrl_bier`` is removed
from ``sys.modules`` between the two imports; every object keeps the functions of the package
it was built from), and every workload is built once per revision. The timing then alternates
between the two in blocks (``--blocks`` per workload, the order flipped every block, each block
the median of ``--calls`` calls), so that both revisions see the same machine, cache and load:
on a noisy 2-core VM the per-block ratio is far steadier than timings taken in separate
processes. The table gives, per workload, the median block time of each revision, the median of
the per-block ratios ``head / base`` (below 1: head is faster) and their interquartile range.
Workloads, at the UUV task's shapes (observation 126, action 18), one thread:

* ``bier extend`` / ``bier sample``: ``BIERReplayBuffer`` (defaults) filled to 1e5 sequential
  rows, then ``extend`` of 1,000 collector rows (two 500-step trajectories) and ``sample(256)``;
* ``cer extend`` / ``cer sample``: the same for ``CERReplayBuffer(capacity=1e5)``;
* ``env step N=1`` / ``env step N=1024``: ``make_uuv_env("train")`` (the full stack: vehicle,
  PID transform, observation), ``step`` + ``step_mdp`` with fixed poles, per batched step;
* ``sac update``: one ``make_sac_agent(config=SACAgentConfig.paper_v1()).update`` on a batch
  of 256.

Usage::

    OMP_NUM_THREADS=1 python -m benchmarks.bench_revisions --base d87693b
    OMP_NUM_THREADS=1 python -m benchmarks.bench_revisions --base d87693b --only bier
"""

from __future__ import annotations

import sys

if not __package__:  # run as a file: the imports below need the package
    sys.exit(
        "run it as a module, from the repository root: python -m benchmarks.bench_revisions"
    )

import argparse
import importlib
import statistics
import subprocess
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import torch
from torchrl.data import Bounded

# the shapes and batches of the single-revision benchmarks (their own torchrl_bier import is
# not used here: every workload is built with the package of its revision)
from benchmarks.bench_buffers import BATCH, collector_rows
from benchmarks.bench_sac_update import ACT, HIGH, LOW, OBS
from benchmarks.bench_sac_update import make_batch as sac_batch

ROOT = Path(__file__).resolve().parents[1]
FILL = 100_000
GROUPS = ("bier", "cer", "env", "sac")


def _buffer_workloads(name: str, rb, stored: Callable[[], int]) -> dict:
    batches = [collector_rows(seed) for seed in range(4)]
    i = 0
    while stored() < FILL:
        rb.extend(batches[i % 4])
        i += 1
    return {
        f"{name} extend": lambda: rb.extend(batches[0]),
        f"{name} sample": lambda: rb.sample(BATCH),
    }


def _env_workload(package, n: int) -> Callable[[], None]:
    env = package.envs.make_uuv_env("train", num_envs=n, seed=0)
    state = {"td": env.reset()}
    poles = torch.full((n, 18), 1.0)

    def step():
        td = state["td"]
        td.set("action", poles)
        state["td"] = env.step_mdp(env.step(td))

    return step


def _sac_workload(package) -> Callable[[], None]:
    batch = sac_batch(seed=0)
    sac = package.agents.sac
    agent = sac.make_sac_agent(
        observation_spec_or_dim=OBS,
        action_spec=Bounded(low=LOW, high=HIGH, shape=(ACT,)),
        config=sac.SACAgentConfig.paper_v1(),
        seed=0,
    )
    return lambda: agent.update(batch)


def import_tree(tree: Path):
    """``torchrl_bier`` (with its buffers, envs and SAC modules) imported from ``tree``."""
    for name in [m for m in sys.modules if m.split(".")[0] == "torchrl_bier"]:
        del sys.modules[name]
    sys.path.insert(0, str(tree))
    try:
        package = importlib.import_module("torchrl_bier")
        for sub in ("replay_buffers", "envs", "agents.sac"):
            importlib.import_module(f"torchrl_bier.{sub}")
    finally:
        sys.path.remove(str(tree))
    if not Path(package.__file__).resolve().is_relative_to(tree.resolve()):
        raise RuntimeError(f"{tree}: imported {package.__file__} instead")
    return package


def workloads(tree: Path, groups: tuple[str, ...]) -> dict[str, Callable[[], None]]:
    """The workloads of ``groups``, built with the package of ``tree``."""
    package = import_tree(tree)
    buffers = package.replay_buffers
    out: dict[str, Callable[[], None]] = {}
    if "bier" in groups:
        bier = buffers.BIERReplayBuffer(sequential_capacity=FILL, batch_size=BATCH)
        out.update(
            _buffer_workloads("bier", bier, lambda: len(bier.storage.sequential))
        )
    if "cer" in groups:
        cer = buffers.CERReplayBuffer(capacity=FILL, batch_size=BATCH)
        out.update(_buffer_workloads("cer", cer, lambda: len(cer.storage)))
    if "env" in groups:
        out["env step N=1"] = _env_workload(package, 1)
        out["env step N=1024"] = _env_workload(package, 1024)
    if "sac" in groups:
        out["sac update"] = _sac_workload(package)
    return out


def _block(fn: Callable[[], None], calls: int) -> float:
    times = []
    for _ in range(calls):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times) * 1e6


def compare(
    built: dict[str, dict[str, Callable[[], None]]], *, blocks: int, calls: int
) -> list[dict]:
    """Alternating timing blocks of base and head per workload; medians and ratios."""
    rows = []
    for key in built["base"]:
        fns = {name: built[name][key] for name in ("base", "head")}
        for fn in fns.values():  # warm-up
            _block(fn, 3)
        times: dict[str, list[float]] = {"base": [], "head": []}
        n = calls * (5 if key == "env step N=1" else 1)
        for b in range(blocks):
            for name in ("base", "head") if b % 2 == 0 else ("head", "base"):
                times[name].append(_block(fns[name], n))
        ratios = sorted(
            h / b for h, b in zip(times["head"], times["base"], strict=True)
        )
        q = statistics.quantiles(ratios, n=4) if len(ratios) > 1 else ratios * 3
        rows.append(
            {
                "workload": key,
                "base_us": statistics.median(times["base"]),
                "head_us": statistics.median(times["head"]),
                "ratio": statistics.median(ratios),
                "q1": q[0],
                "q3": q[-1],
            }
        )
        print(
            f"{key}: head / base {rows[-1]['ratio']:.3f}", file=sys.stderr, flush=True
        )
    return rows


def markdown(rows: list[dict], base: str, head: str) -> str:
    lines = [
        f"| workload | base `{base}` (us) | head `{head}` (us) | head / base "
        "(median of blocks) | interquartile range |",
        "|---|---:|---:|---:|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['workload']} | {r['base_us']:.0f} | {r['head_us']:.0f} | "
            f"{r['ratio']:.3f} | {r['q1']:.2f}-{r['q3']:.2f} |"
        )
    return "\n".join(lines)


def _git_worktree(*args: str) -> None:
    subprocess.run(
        ["git", "-C", str(ROOT), "worktree", *args], check=True, capture_output=True
    )


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--base", default="HEAD", help="git revision (default HEAD)")
    parser.add_argument(
        "--head", default=None, help="git revision (default: this working tree)"
    )
    parser.add_argument("--blocks", type=int, default=20, help="blocks per revision")
    parser.add_argument("--calls", type=int, default=20, help="calls per block")
    parser.add_argument(
        "--only", nargs="+", choices=GROUPS, default=list(GROUPS), help="workloads"
    )
    args = parser.parse_args(argv)
    if args.blocks < 1 or args.calls < 1:
        parser.error("--blocks and --calls must be >= 1")
    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"base": Path(tmp) / "base", "head": ROOT}
        if args.head is not None:
            trees["head"] = Path(tmp) / "head"
        checked_out = [name for name in trees if trees[name] != ROOT]
        try:
            for name in checked_out:
                rev = args.base if name == "base" else args.head
                _git_worktree("add", "--detach", str(trees[name]), rev)
            groups = tuple(args.only)
            built = {name: workloads(tree, groups) for name, tree in trees.items()}
            rows = compare(built, blocks=args.blocks, calls=args.calls)
        finally:
            for name in checked_out:
                _git_worktree("remove", "--force", str(trees[name]))
    print(
        f"torch {torch.__version__}, one thread, {args.blocks} blocks of {args.calls} "
        "calls per revision and workload"
    )
    print(markdown(rows, args.base, args.head or "working tree"))


if __name__ == "__main__":
    main()
