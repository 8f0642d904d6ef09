"""Cold and warm start of the compiled one-vehicle UUV stack (``make_uuv_env(compile=True)``).

TorchInductor caches compiled kernels on disk (``TORCHINDUCTOR_CACHE_DIR``, by default under
``/tmp``), so only the first process on a machine pays the full compilation. Run it twice with
the same cache folder: the first run is cold, the second warm.

    TORCHINDUCTOR_CACHE_DIR=/tmp/inductor_bench OMP_NUM_THREADS=1 python benchmarks/bench_compile_start.py
"""

import time

import torch

t0 = time.perf_counter()
torch.set_num_threads(1)
from torchrl_bier.envs import make_uuv_env

env = make_uuv_env("train", num_envs=1, seed=0, compile=True)
td = env.reset()
td["action"] = torch.full((1, 18), 0.5)
t1 = time.perf_counter()
td = env.step(td)
t2 = time.perf_counter()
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
print(
    f"import+build {t1 - t0:.1f}s first step (compile) {t2 - t1:.1f}s, then {1000 / (t3 - t2):.0f} steps/s (after 50 warm-up steps)"
)
