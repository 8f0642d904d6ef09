"""Micro-benchmark of the base RexROV2Env step (eager and torch.compile), and the RK4
sub-step study.

Usage::

    OMP_NUM_THREADS=1 python -m benchmarks.bench_dynamics                     # eager, N
    = 1, 64, 1024, 4096 OMP_NUM_THREADS=1 python -m benchmarks.bench_dynamics --compile
    # + compiled step (tens of s per N) OMP_NUM_THREADS=1 python -m
    benchmarks.bench_dynamics --convergence-only  # sub-step study only

Timing: one thread; the variants are timed in interleaved rounds of ``--steps`` steps,
median over ``--repeats`` rounds. Every row reports a ratio against the eager
``env.step`` of the same N measured in the same run (the machine is shared: compare
ratios, not absolute figures). ``plant`` is the pure physics (:func:`plant_step`:
thrusters + RK4), ``_step`` adds the task logic and the output TensorDict, ``step`` is
TorchRL's ``EnvBase.step``.

Convergence: a whole 500-step closed-loop episode (PD controller on the task errors, float64) with
S RK4 sub-steps against the same episode integrated with 100 x DEFAULT_SUBSTEPS sub-steps; the
error is the max over time of |x - x_ref| per state component divided by that component's max
magnitude over the episode, then the max over components.
"""

from __future__ import annotations

import argparse
import functools
import statistics
import time

import torch
from tensordict import TensorDict

from torchrl_bier.envs.convergence import closed_loop_episode
from torchrl_bier.envs.rexrov2 import DEFAULT_SUBSTEPS, RexROV2Env, plant_step


def _step_copy(env, td):
    return env.step(td.clone(False))


def _eager_variants(env, td, action):
    """The eager rows: the pure plant step, ``_step`` and TorchRL's ``step``."""
    p = env._tensors

    def plant():
        return plant_step(
            env.state.eta,
            env.state.nu,
            env.state.omega,
            action,
            env.state.current_ned,
            p,
            dt=env.dt,
            substeps=env.substeps,
            time_constant=env._time_constant,
        )

    return {
        "plant (eager)": plant,
        "_step (eager)": functools.partial(env._step, td),
        "step (eager)": functools.partial(_step_copy, env, td),
    }


def _interleaved_medians(fns: dict, steps: int, repeats: int) -> dict:
    """Median seconds per call of each function, timed in interleaved rounds (robust to
    load drift)."""
    for fn in fns.values():
        for _ in range(3):
            fn()
    samples = {name: [] for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            for _ in range(steps):
                fn()
            samples[name].append((time.perf_counter() - t0) / steps)
    return {name: statistics.median(v) for name, v in samples.items()}


def bench_step(sizes, steps, repeats, compile_step):
    print(
        f"{'N':>6} {'variant':>16} {'us/step':>10} {'env-steps/s':>12} {'ratio vs eager step':>20}"
    )
    for n in sizes:
        g = torch.Generator().manual_seed(0)
        action = torch.randn(n, 6, generator=g) * 500
        env = RexROV2Env(num_envs=n, seed=0)
        env.reset()
        td = TensorDict({"action": action}, [n])
        fns = _eager_variants(env, td, action)
        if compile_step:
            envc = RexROV2Env(num_envs=n, seed=0, compile_step=True)
            envc.reset()
            t0 = time.perf_counter()
            envc._step(td)
            print(f"{n:>6} {'compile time':>16} {time.perf_counter() - t0:>10.1f} s")
            # the compiled kernel computes the same step as the eager one
            ref_env = RexROV2Env(num_envs=n, seed=0)
            ref_env.reset()
            envc.set_seed(0)
            envc.reset()
            a, b = ref_env._step(td), envc._step(td)
            for k in ("eta", "nu", "errors", "applied_wrench", "reward"):
                # float32 reassociation
                torch.testing.assert_close(a[k], b[k], rtol=1e-4, atol=1e-3)
            fns["_step (compiled)"] = functools.partial(envc._step, td)
            fns["step (compiled)"] = functools.partial(_step_copy, envc, td)
        rows = _interleaved_medians(fns, steps, repeats)
        base = rows["step (eager)"]
        for name, t in rows.items():
            print(
                f"{n:>6} {name:>16} {t * 1e6:>10.1f} {n / t:>12.0f} {base / t:>20.2f}",
                flush=True,
            )


def convergence(scenarios, candidates):
    fine = 100 * DEFAULT_SUBSTEPS
    print(
        f"reference: {fine} RK4 sub-steps per 0.05 s step (100 x DEFAULT_SUBSTEPS = "
        f"{DEFAULT_SUBSTEPS})"
    )
    print(f"{'scenario':>9} {'substeps':>9} {'max rel error':>14} {'<= 1e-6':>8}")
    for sc in scenarios:
        ref = closed_loop_episode(fine, sc)
        scale = ref.abs().amax(dim=(0, 1))
        for s in candidates:
            x = closed_loop_episode(s, sc)
            err = float(((x - ref).abs().amax(dim=(0, 1)) / scale).max())
            print(f"{sc:>9} {s:>9} {err:>14.3e} {str(err <= 1e-6):>8}", flush=True)


def main():
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 64, 1024, 4096])
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument(
        "--compile", action="store_true", help="also time compile_step=True"
    )
    parser.add_argument(
        "--convergence", action="store_true", help="also run the sub-step study"
    )
    parser.add_argument("--convergence-only", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)
    if not args.convergence_only:
        bench_step(args.sizes, args.steps, args.repeats, args.compile)
    if args.convergence or args.convergence_only:
        convergence(["train", "s5"], [1, 2, 3])


if __name__ == "__main__":
    main()
