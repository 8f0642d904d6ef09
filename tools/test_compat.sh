#!/usr/bin/env bash
# The compatibility run (make test-compat; .ci/run calls it): the suite's compatibility subset in
# two fresh virtual environments, one with the oldest versions pyproject.toml allows
# (requirements/compat-oldest.txt) and one with the newest published
# (requirements/compat-newest.txt). uv installs them (from PyPI, at the version below, into its
# own venv .venv-compat/tools); its cache (~/.cache/uv) makes a second run install in seconds.
#
#   tools/test_compat.sh        install both ends afresh and run the subset in each
#   tools/test_compat.sh lock   re-resolve both files from pyproject.toml (make compat-lock):
#                               after a change of its ranges, or to take new releases
#
# Environment: PYTHON (the interpreter of the venvs, default python3), COMPAT_WORKERS (pytest-xdist
# workers, default auto; 0 runs in one process without xdist).
set -euo pipefail
cd "$(dirname "$0")/.."

PYTHON=${PYTHON:-python3}
ROOT=.venv-compat
UV_VERSION=0.13.15
UV=$ROOT/tools/bin/uv
WORKERS=${COMPAT_WORKERS:-auto}
export UV_PYTHON_DOWNLOADS=never

# The subset: what depends on TorchRL, tensordict, torch, Gymnasium/MuJoCo, NumPy and OmegaConf
# beyond plain tensor maths: the buffers (storages, samplers, writers, TorchRL's replay buffer,
# PER's C++ segment trees), the TorchRL private APIs the package relies on, checkpoint loading
# (torch.load), the environments (TorchRL EnvBase/specs/transforms, the Gymnasium registration and
# a MuJoCo task), SAC's losses and agent (TorchRL's SACLoss), the trainer (TorchRL's collector,
# OmegaConf configs, short runs) and the device tests.
SUBSET=(
    tests/test_replay_buffers.py
    tests/storages
    tests/samplers
    tests/test_private_apis.py
    tests/test_safe_loading.py
    tests/test_device.py
    tests/envs/test_rexrov2_env.py
    tests/envs/test_factory.py
    tests/envs/test_gym.py
    tests/agents/test_sac_agent.py
    tests/agents/test_fast_sac_loss.py
    tests/training/test_config.py
    tests/training/test_trainer.py
)
# less three long property and convergence checks of the vehicle's own maths (about a quarter of
# the subset's time), which depend on none of them
SKIP=(
    --deselect tests/envs/test_rexrov2_env.py::test_default_substeps_converge
    --deselect tests/envs/test_rexrov2_env.py::test_no_nan_for_any_action_and_current
    --deselect tests/envs/test_factory.py::test_any_poles_in_bounds_keep_the_stack_finite
)

if ! "$UV" --version 2>/dev/null | grep -q " $UV_VERSION"; then
    rm -rf "$ROOT/tools"
    "$PYTHON" -m venv "$ROOT/tools"
    "$ROOT/tools/bin/pip" install --quiet "uv==$UV_VERSION"
fi
INTERPRETER=$("$PYTHON" -c 'import sys; print(sys.executable)')

if [ "${1:-}" = lock ]; then
    for end in oldest newest; do
        resolution=lowest-direct
        [ "$end" = newest ] && resolution=highest
        "$UV" pip compile pyproject.toml --extra test --resolution "$resolution" \
            --python "$INTERPRETER" --upgrade --quiet \
            --custom-compile-command "make compat-lock" -o "requirements/compat-$end.txt"
    done
    exit 0
fi

if [ "$WORKERS" = 0 ]; then
    PARALLEL=(-p no:xdist)
else
    PARALLEL=(-n "$WORKERS" --maxprocesses 4 --dist loadgroup)
fi
for end in oldest newest; do
    venv=$ROOT/$end
    start=$SECONDS
    rm -rf "$venv"
    "$UV" venv --quiet --python "$INTERPRETER" "$venv"
    "$UV" pip sync --quiet --python "$venv/bin/python" "requirements/compat-$end.txt"
    "$UV" pip install --quiet --python "$venv/bin/python" --no-deps --no-build-isolation -e .
    versions=$("$venv/bin/python" -c 'import importlib.metadata as m; print(", ".join(f"{n} {m.version(n)}" for n in ("torch", "torchrl", "tensordict", "gymnasium", "mujoco", "numpy", "omegaconf")))')
    # (pytest's summary, with its own time, stays the run's last line)
    echo "== compat $end: $versions; installed in $((SECONDS - start)) s"
    OMP_NUM_THREADS=1 "$venv/bin/python" -m pytest -q -p no:cacheprovider "${PARALLEL[@]}" "${SUBSET[@]}" "${SKIP[@]}"
done
