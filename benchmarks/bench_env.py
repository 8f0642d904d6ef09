"""Environment throughput: full UUV stack (RexROV2Env + PolePlacementPID + UUVObservation) vs the base env.

Steps per second = N / (seconds per batched control step), one thread, a step being
``env.step`` + ``env.step_mdp`` (what a collector does), fixed poles as the policy. Each figure is
the median over ``--repeats`` timed blocks (after a warm-up). Targets (issue 3): >= 1,000 steps/s
at N = 1 and >= 200,000 steps/s at N = 4096; for scale the ROS/Gazebo UUV Simulator used by the
paper runs at about real time, 20 control steps/s. At N = 1 the per-step time is broken down into
base env ``_step``, PID transform (inverse), observation transform and the rest (TorchRL plumbing:
clones, spec-driven ``step_mdp``, done handling).

Run::

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_env.py            # eager
    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_env.py --compile  # + torch.compile kernels
"""
from __future__ import annotations

import argparse
import statistics
import time

import torch

from torchrl_bier.envs import RexROV2Env, make_uuv_env

TARGETS = {1: 1_000.0, 4096: 200_000.0}
GAZEBO_STEPS_PER_S = 20.0


def _median_time(fn, *, steps: int, repeats: int, warmup: int) -> float:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(steps):
            fn()
        times.append((time.perf_counter() - t0) / steps)
    return statistics.median(times)


def _stepper(env, action_key_value):
    state = {"td": env.reset()}

    def step():
        td = state["td"]
        td.set("action", action_key_value)
        state["td"] = env.step_mdp(env.step(td))

    return step


def bench_stack(n: int, *, steps: int, repeats: int, compile: bool) -> dict:
    t0 = time.perf_counter()
    env = make_uuv_env("train", num_envs=n, seed=0, compile=compile)
    base = RexROV2Env(num_envs=n, scenario="train", seed=0, compile_step=compile)
    poles = torch.full((n, 18), 1.0)
    full_step = _stepper(env, poles)
    full_step()
    base_step = _stepper(base, torch.zeros(n, 6))
    base_step()
    setup = time.perf_counter() - t0
    warm = max(3, steps // 10)
    full = _median_time(full_step, steps=steps, repeats=repeats, warmup=warm)
    base_t = _median_time(base_step, steps=steps, repeats=repeats, warmup=warm)
    out = {"n": n, "full_s": full, "base_s": base_t, "setup_s": setup}
    if n == 1:
        td = env.reset()
        td.set("action", poles)
        pid, obs = env.transform[0], env.transform[1]
        td_in = pid._inv_call(td.clone(False))
        nxt = env.base_env._step(td_in)
        out["pid_s"] = _median_time(lambda: pid._inv_call(td.clone(False)), steps=steps, repeats=repeats, warmup=warm)
        out["obs_s"] = _median_time(lambda: obs._step(td_in, nxt.clone(False)), steps=steps, repeats=repeats,
                                    warmup=warm)
        out["base_inner_s"] = _median_time(lambda: env.base_env._step(td_in), steps=steps, repeats=repeats,
                                           warmup=warm)
    return out


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 64, 1024, 4096])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--compile", action="store_true")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    rows = []
    print(f"torch {torch.__version__}, threads {torch.get_num_threads()}, compile={args.compile}")
    print(f"{'N':>5} | {'full ms/step':>12} | {'full steps/s':>12} | {'target':>8} | {'vs target':>9} | "
          f"{'vs Gazebo':>9} | {'base ms/step':>12} | {'base steps/s':>12} | {'full/base':>9}")
    for n in args.sizes:
        steps = 200 if n <= 64 else (60 if n <= 1024 else 25)
        r = bench_stack(n, steps=steps, repeats=args.repeats, compile=args.compile)
        rate, base_rate = n / r["full_s"], n / r["base_s"]
        target = TARGETS.get(n)
        vs = f"{rate / target:9.2f}" if target else f"{'-':>9}"
        tgt = f"{target:8.0f}" if target else f"{'-':>8}"
        print(f"{n:5d} | {r['full_s'] * 1e3:12.3f} | {rate:12.0f} | {tgt} | {vs} | {rate / GAZEBO_STEPS_PER_S:9.0f} | "
              f"{r['base_s'] * 1e3:12.3f} | {base_rate:12.0f} | {r['full_s'] / r['base_s']:9.2f}", flush=True)
        rows.append(r)
    one = next((r for r in rows if r["n"] == 1), None)
    if one is not None:
        rest = one["full_s"] - one["base_inner_s"] - one["pid_s"] - one["obs_s"]
        print("\nN = 1 breakdown (median us per step):")
        for name, v in [("base env _step (physics + task)", one["base_inner_s"]),
                        ("PolePlacementPID (inverse)", one["pid_s"]), ("UUVObservation (_step)", one["obs_s"]),
                        ("TorchRL plumbing (rest)", rest), ("total", one["full_s"])]:
            print(f"  {name:34s} {v * 1e6:9.1f}  ({v / one['full_s'] * 100:5.1f} %)")
    return rows


if __name__ == "__main__":
    main()
