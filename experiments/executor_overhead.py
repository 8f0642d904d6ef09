"""Ray's overhead per run: the same two-run grid with the local executor and with Ray.

Two tiny real UUV runs (``torchrl-bier train`` of 200 steps, then the evaluation of 2 episodes
on baseline), two at a time, each executor in a fresh temporary storage and results folder;
prints the wall times side by side, local then Ray, ``--repeats`` times (Ray's start and stop
apart: paid once per session).

Usage::

    OMP_NUM_THREADS=1 .venv/bin/python -m experiments.executor_overhead
"""

from __future__ import annotations

import sys

if not __package__:  # run as a file: the imports below need the package
    sys.exit(
        "run it as a module, from the repository root: python -m experiments.executor_overhead"
    )

import argparse
import os
import tempfile
import time

from experiments.runner.executors import LocalExecutor
from experiments.runner.grids import Run, Study
from experiments.runner.queue import run_studies
from experiments.runner.study_runner import StudyRunner

#: A run of a few seconds: what is measured is the executor, not the training.
TINY = (
    "buffer.kind=bier",
    "num_envs=2",
    "frames_per_batch=100",
    "init_random_frames=100",
    "agent.num_cells=16,16",
    "agent.batch_size=16",
    "buffer.capacity=1000",
    "eval_every_frames=0",
)


def _grid(frames: int) -> Study:
    runs = tuple(
        Run(
            f"uuv-bier-seed{s}",
            "uuv-quick",
            s,
            "bier",
            (*TINY, f"total_frames={frames}"),
        )
        for s in (0, 1)
    )
    return Study(name="overhead", description="two tiny runs", runs=runs)


def _measure(executor, frames: int) -> tuple[float, list[float]]:
    """The grid's wall time and each run's (train + evaluation + collection)."""
    root = tempfile.mkdtemp(prefix="overhead")
    runner = StudyRunner(
        _grid(frames),
        results_root=os.path.join(root, "results"),
        runs_root=os.path.join(root, "runs"),
        eval_episodes=2,
        eval_scenarios=("baseline",),
        echo=lambda _: None,
    )
    # the fixed PID's evaluation: not measured here
    pid = runner.result_dir("fixed-pid")
    os.makedirs(pid)
    with open(os.path.join(pid, "run_meta.json"), "w") as f:
        f.write('{"complete": true}\n')
    t0 = time.perf_counter()
    outcomes = run_studies(
        [runner], executor=executor, progress=False, echo=lambda _: None
    )
    wall = time.perf_counter() - t0
    failed = [o for o in outcomes if o.status != "done"]
    if failed:
        raise RuntimeError(f"runs failed: {failed}")
    return wall, sorted(o.wall_s for o in outcomes)


def _row(name, begin, wall, each, stop) -> str:
    runs_s = ", ".join(f"{w:.1f}" for w in each)
    return f"| {name} | {begin:.1f} | {wall:.1f} | {runs_s} | {stop:.1f} |"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--frames", type=int, default=200, help="steps of each run")
    p.add_argument(
        "--repeats", type=int, default=2, help="local then ray, this many times"
    )
    args = p.parse_args(argv)
    from experiments.runner.ray_executor import RayExecutor

    t0 = time.perf_counter()
    ray_ex = RayExecutor(
        num_cpus=2, _temp_dir=tempfile.mkdtemp(prefix="ray", dir="/tmp")
    )
    start = time.perf_counter() - t0
    rows, local, ray = [], [], []
    with LocalExecutor(jobs=2) as local_ex:
        for _ in range(args.repeats):
            local.append(_measure(local_ex, args.frames))
            ray.append(_measure(ray_ex, args.frames))
    t0 = time.perf_counter()
    ray_ex.close()
    stop = time.perf_counter() - t0
    print("| executor | start (s) | grid wall (s) | each run (s) | stop (s) |")
    print("|---|---:|---:|---|---:|")
    for (lw, le), (rw, re_) in zip(local, ray, strict=True):
        rows.append(_row("local (2 processes)", 0.0, lw, le, 0.0))
        rows.append(_row("ray (local instance, num_cpus=2)", start, rw, re_, stop))
    print("\n".join(rows))
    grid = sum(w for w, _ in ray) / len(ray) - sum(w for w, _ in local) / len(local)
    print(
        f"\nray - local, mean over {args.repeats} repeats: {grid:+.1f} s on the grid's wall"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
