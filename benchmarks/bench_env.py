"""Environment throughput: full UUV stack (RexROV2Env + PolePlacementPID +
UUVObservation) vs the base env.

Steps per second = N / (seconds per batched control step), one thread, a step being
``env.step`` + ``env.step_mdp`` (what a collector does), fixed poles as the policy. Each figure is
the median over ``--repeats`` timed blocks (after a warm-up); the full stack and the base env are
timed in alternating blocks so that both see the same machine load, and ``full/base`` is the
median of the per-block ratios. Targets (issue 3): >= 1,000 steps/s
at N = 1 and >= 200,000 steps/s at N = 4096; for scale the ROS/Gazebo UUV Simulator used by the
paper runs at about real time, 20 control steps/s. At N = 1 the per-step time is broken down into
base env ``_step``, PID transform (inverse), observation transform and the rest (TorchRL plumbing:
clones, spec-driven ``step_mdp``, done handling).

``--check-cost`` measures instead what the non-finite action check costs (the ``ValueError`` on a
NaN or inf action, in ``PolePlacementPID`` and ``RexROV2Env``, outside the compiled kernels): the
same full-stack env is stepped with the check on and off (``validate_action``) in alternating
blocks, ``with/without`` is the median of the per-block ratios, and the two checks alone are timed
too (their sum is the cost per step; the difference of two step times is within the noise at
large N).

``--compare-kernels`` times the full stack with the scalar step
(``RexROV2Env(kernel="scalar")``, float64 Python arithmetic, the default at N <= 8) against the
tensor kernel (``kernel="tensor"``) in alternating blocks, eager; ``--kernel`` picks the kernel of
the other modes (default ``auto``).

Run::

    OMP_NUM_THREADS=1 .venv/bin/python -m benchmarks.bench_env            # eager
    OMP_NUM_THREADS=1 .venv/bin/python -m benchmarks.bench_env --compile  # +
    torch.compile kernels OMP_NUM_THREADS=1 .venv/bin/python -m benchmarks.bench_env
    --check-cost --sizes 1 4096 --repeats 15 OMP_NUM_THREADS=1 .venv/bin/python -m
    benchmarks.bench_env --compare-kernels --sizes 1 2 4 8 16 --repeats 7
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import torch

from torchrl_bier.envs import RexROV2Env, make_uuv_env
from torchrl_bier.envs.pid import check_finite

TARGETS = {1: 1_000.0, 4096: 200_000.0}
GAZEBO_STEPS_PER_S = 20.0


def _block(fn, steps: int) -> float:
    t0 = time.perf_counter()
    for _ in range(steps):
        fn()
    return (time.perf_counter() - t0) / steps


def _interleaved(
    fns: dict, *, steps: int, repeats: int, warmup: int, ratio=("full", "base")
) -> dict:
    """Median seconds per call of each fn, timed in alternating blocks (so they share the load);
    ``"ratio"``: the median over blocks of ``ratio[0] / ratio[1]``."""
    for fn in fns.values():
        for _ in range(warmup):
            fn()
    times = {k: [] for k in fns}
    for _ in range(repeats):
        for k, fn in fns.items():
            times[k].append(_block(fn, steps))
    out = {k: statistics.median(v) for k, v in times.items()}
    num, den = ratio
    if num in times and den in times:
        out["ratio"] = statistics.median(
            f / b for f, b in zip(times[num], times[den], strict=True)
        )
    return out


def _stepper(env, action_key_value):
    state = {"td": env.reset()}

    def step():
        td = state["td"]
        td.set("action", action_key_value)
        state["td"] = env.step_mdp(env.step(td))

    return step


def bench_stack(
    n: int, *, steps: int, repeats: int, compile: bool, kernel: str = "auto"
) -> dict:
    t0 = time.perf_counter()
    env = make_uuv_env("train", num_envs=n, seed=0, compile=compile, kernel=kernel)
    base = RexROV2Env(
        num_envs=n, scenario="train", seed=0, compile_step=compile, kernel=kernel
    )
    poles = torch.full((n, 18), 1.0)
    full_step = _stepper(env, poles)
    full_step()
    base_step = _stepper(base, torch.zeros(n, 6))
    base_step()
    setup = time.perf_counter() - t0
    fns = {"full": full_step, "base": base_step}
    if n == 1:
        td = env.reset()
        td.set("action", poles)
        pid, obs = env.transform[0], env.transform[1]
        td_in = pid._inv_call(td.clone(False))
        nxt = env.base_env._step(td_in)
        fns["pid"] = lambda: pid._inv_call(td.clone(False))
        fns["obs"] = lambda: obs._step(td_in, nxt.clone(False))
        fns["base_inner"] = lambda: env.base_env._step(td_in)
    r = _interleaved(fns, steps=steps, repeats=repeats, warmup=max(3, steps // 10))
    out = {
        "n": n,
        "full_s": r["full"],
        "base_s": r["base"],
        "ratio": r["ratio"],
        "setup_s": setup,
        "kernel": env.base_env.kernel,
    }
    for k in ("pid", "obs", "base_inner"):
        if k in r:
            out[f"{k}_s"] = r[k]
    return out


def bench_check(n: int, *, steps: int, repeats: int, compile: bool) -> dict:
    """Full-stack step with and without the non-finite action check, same env,
    alternating blocks."""
    env = make_uuv_env("train", num_envs=n, seed=0, compile=compile)
    pid, base = env.transform[0], env.base_env
    poles = torch.full((n, 18), 1.0)
    step = _stepper(env, poles)

    def with_check():
        pid.validate_action = base.validate_action = True
        step()

    def without_check():
        pid.validate_action = base.validate_action = False
        step()

    with_check()
    r = _interleaved(
        {"with": with_check, "without": without_check},
        steps=steps,
        repeats=repeats,
        warmup=max(3, steps // 10),
        ratio=("with", "without"),
    )
    wrench = torch.zeros(n, 6)
    alone = _interleaved(
        {
            "pid_check": lambda: check_finite(
                poles, name="'action'", allowed=pid._allowed_poles
            ),
            "env_check": lambda: math.isfinite(wrench.sum().item()),
        },
        steps=steps * 20,
        repeats=repeats,
        warmup=50,
    )
    pid.validate_action = base.validate_action = True
    return {
        "n": n,
        "with_s": r["with"],
        "without_s": r["without"],
        "ratio": r["ratio"],
        "pid_check_s": alone["pid_check"],
        "env_check_s": alone["env_check"],
    }


def bench_kernels(n: int, *, steps: int, repeats: int) -> dict:
    """Full stack, eager, scalar step vs tensor kernel, alternating blocks."""
    poles = torch.full((n, 18), 1.0)
    fns = {
        k: _stepper(make_uuv_env("train", num_envs=n, seed=0, kernel=k), poles)
        for k in ("scalar", "tensor")
    }
    r = _interleaved(
        fns,
        steps=steps,
        repeats=repeats,
        warmup=max(3, steps // 10),
        ratio=("tensor", "scalar"),
    )
    return {
        "n": n,
        "scalar_s": r["scalar"],
        "tensor_s": r["tensor"],
        "speedup": r["ratio"],
    }


def main_kernels(sizes, *, repeats: int) -> list[dict]:
    print(
        f"{'N':>5} | {'scalar ms/step':>14} | {'scalar steps/s':>14} | {'tensor ms/step':>14} | "
        f"{'tensor steps/s':>14} | {'scalar speed-up':>15}"
    )
    rows = []
    for n in sizes:
        steps = 200 if n <= 64 else 25
        r = bench_kernels(n, steps=steps, repeats=repeats)
        print(
            f"{n:5d} | {r['scalar_s'] * 1e3:14.3f} | {n / r['scalar_s']:14.0f} | "
            f"{r['tensor_s'] * 1e3:14.3f} | "
            f"{n / r['tensor_s']:14.0f} | {r['speedup']:14.2f}x",
            flush=True,
        )
        rows.append(r)
    return rows


def main_check(sizes, *, repeats: int, compile: bool) -> list[dict]:
    print(
        f"{'N':>5} | {'with: steps/s':>13} | {'without: steps/s':>16} | "
        f"{'with/without (time)':>19} | "
        f"{'PID check us':>12} | {'env check us':>12} | {'checks / step':>13}"
    )
    rows = []
    for n in sizes:
        steps = 200 if n <= 64 else (60 if n <= 1024 else 25)
        r = bench_check(n, steps=steps, repeats=repeats, compile=compile)
        checks = r["pid_check_s"] + r["env_check_s"]
        print(
            f"{n:5d} | {n / r['with_s']:13.0f} | {n / r['without_s']:16.0f} | {r['ratio']:19.4f} | "
            f"{r['pid_check_s'] * 1e6:12.1f} | {r['env_check_s'] * 1e6:12.1f} | "
            f"{checks / r['with_s'] * 100:12.2f}%",
            flush=True,
        )
        rows.append(r)
    return rows


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 64, 1024, 4096])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--compile", action="store_true")
    parser.add_argument(
        "--check-cost",
        action="store_true",
        help="time the non-finite action check (with vs without, same env)",
    )
    parser.add_argument(
        "--kernel",
        choices=("auto", "tensor", "scalar"),
        default="auto",
        help="RexROV2Env's step kernel (default auto: scalar at N <= 8 unless compiled)",
    )
    parser.add_argument(
        "--compare-kernels",
        action="store_true",
        help="time the full stack with the scalar step against the tensor kernel (eager)",
    )
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    rows = []
    print(
        f"torch {torch.__version__}, threads {torch.get_num_threads()}, "
        f"compile={args.compile}, kernel={args.kernel}"
    )
    if args.compare_kernels:
        return main_kernels(args.sizes, repeats=args.repeats)
    if args.check_cost:
        return main_check(args.sizes, repeats=args.repeats, compile=args.compile)
    print(
        f"{'N':>5} | {'full ms/step':>12} | {'full steps/s':>12} | {'target':>8} | "
        f"{'vs target':>9} | "
        f"{'vs Gazebo':>9} | {'base ms/step':>12} | {'base steps/s':>12} | {'full/base':>9}"
    )
    for n in args.sizes:
        steps = 200 if n <= 64 else (60 if n <= 1024 else 25)
        r = bench_stack(
            n,
            steps=steps,
            repeats=args.repeats,
            compile=args.compile,
            kernel=args.kernel,
        )
        rate, base_rate = n / r["full_s"], n / r["base_s"]
        target = TARGETS.get(n)
        vs = f"{rate / target:9.2f}" if target else f"{'-':>9}"
        tgt = f"{target:8.0f}" if target else f"{'-':>8}"
        print(
            f"{n:5d} | {r['full_s'] * 1e3:12.3f} | {rate:12.0f} | {tgt} | {vs} | "
            f"{rate / GAZEBO_STEPS_PER_S:9.0f} | "
            f"{r['base_s'] * 1e3:12.3f} | {base_rate:12.0f} | {r['ratio']:9.2f}",
            flush=True,
        )
        rows.append(r)
    one = next((r for r in rows if r["n"] == 1), None)
    if one is not None:
        print(f"(N = 1 ran the {one['kernel']!r} kernel)")
        base_plumbing = one["base_s"] - one["base_inner_s"]
        rest = one["full_s"] - one["base_inner_s"] - one["pid_s"] - one["obs_s"]
        print("\nN = 1 breakdown of the full stack (median us per step):")
        for name, v in [
            ("base env _step (physics + task)", one["base_inner_s"]),
            ("PolePlacementPID (inverse)", one["pid_s"]),
            ("UUVObservation (_step)", one["obs_s"]),
            ("TorchRL plumbing (rest)", rest),
            ("total", one["full_s"]),
        ]:
            print(f"  {name:34s} {v * 1e6:9.1f}  ({v / one['full_s'] * 100:5.1f} %)")
        print(
            "  (base env alone: TorchRL EnvBase.step + step_mdp plumbing "
            f"{base_plumbing * 1e6:.1f} us "
            f"of {one['base_s'] * 1e6:.1f} us)"
        )
    return rows


if __name__ == "__main__":
    main()
