"""Cold and warm start of the compiled stacks: the one-vehicle UUV env and the SAC update.

TorchInductor caches compiled kernels on disk (``TORCHINDUCTOR_CACHE_DIR``, by default under
``/tmp``), so only the first process on a machine pays the full compilation. Run it twice with
the same cache folder: the first run is cold, the second warm::

    export TORCHINDUCTOR_CACHE_DIR=inductor_bench OMP_NUM_THREADS=1
    python -m benchmarks.bench_compile_start --what env     # make_uuv_env(compile=True)
    python -m benchmarks.bench_compile_start --what agent   # SACAgentConfig(compile=True), v1
"""

from __future__ import annotations

import sys

if not __package__:  # run as a file: the imports below need the package
    sys.exit(
        "run it as a module, from the repository root: python -m benchmarks.bench_compile_start"
    )

import argparse
import time

import torch

T0 = time.perf_counter()


def env_start() -> str:
    from torchrl_bier.envs import make_uuv_env

    env = make_uuv_env("train", num_envs=1, seed=0, compile=True)
    td = env.reset()
    td["action"] = torch.full((1, 18), 0.5)
    t1 = time.perf_counter()
    td = env.step(td)
    for _ in range(50):
        td = env.step_mdp(td)
        td["action"] = torch.full((1, 18), 0.5)
        td = env.step(td)
    t2 = time.perf_counter()
    for _ in range(1000):
        td = env.step_mdp(td)
        td["action"] = torch.full((1, 18), 0.5)
        td = env.step(td)
    t3 = time.perf_counter()
    return (
        f"env: import+build {t1 - T0:.1f} s, first 51 steps (compile) {t2 - t1:.1f} s, "
        f"then {1000 / (t3 - t2):.0f} steps/s"
    )


def agent_start() -> str:
    from torchrl.data import Bounded

    from benchmarks.bench_sac_update import make_batch
    from torchrl_bier.agents.sac import SACAgentConfig, make_sac_agent

    cfg = SACAgentConfig(full_batch_critics=True, shuffle_batch=False, compile=True)
    agent = make_sac_agent(
        observation_spec_or_dim=126,
        action_spec=Bounded(low=0.025, high=3.338, shape=(18,)),
        config=cfg,
    )
    batches = [make_batch(seed=i) for i in range(4)]
    t1 = time.perf_counter()
    agent.update(batches[0])
    agent.update(batches[1])
    t2 = time.perf_counter()
    for i in range(50):
        agent.update(batches[i % 4])
    t3 = time.perf_counter()
    return (
        f"agent: import+build {t1 - T0:.1f} s, first 2 updates (compile) {t2 - t1:.1f} s, "
        f"then {(t3 - t2) / 50 * 1e3:.1f} ms/update"
    )


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--what", choices=["env", "agent"], default="env")
    args = parser.parse_args()
    torch.set_num_threads(1)
    print(env_start() if args.what == "env" else agent_start())
