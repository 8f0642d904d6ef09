# Two commands do all the set-up on a fresh machine:
#   make demo   -> creates .venv, installs the package, runs the main job (short UUV training + evaluation)
#   make test   -> creates .venv, installs the package, runs the test suite
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: demo test lint bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[dev]"
	touch $(STAMP)

demo: $(STAMP)
	OMP_NUM_THREADS=1 $(VENV)/bin/torchrl-bier demo

test: $(STAMP)
	OMP_NUM_THREADS=1 $(PY) -m pytest -q -n auto --maxprocesses 4 --dist loadgroup --durations=10

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

bench: $(STAMP)
	OMP_NUM_THREADS=1 $(PY) benchmarks/bench_buffers.py
	OMP_NUM_THREADS=1 $(PY) benchmarks/bench_env.py
	OMP_NUM_THREADS=1 $(PY) benchmarks/bench_dynamics.py
	OMP_NUM_THREADS=1 $(PY) benchmarks/bench_sac_update.py
	OMP_NUM_THREADS=1 $(PY) benchmarks/bench_train_hopper.py

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache
