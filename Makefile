# Two commands do all the set-up on a fresh machine:
#   make demo   -> creates .venv, installs the package, runs the main job (short UUV training + evaluation)
#   make test   -> creates .venv, installs the package, runs the test suite
# Both install the exact versions of requirements/lock.txt. make test-compat runs the suite's
# compatibility subset at the oldest and the newest dependency versions pyproject.toml allows
# (tools/test_compat.sh, in fresh venvs under .venv-compat/); make compat-lock re-resolves them.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: demo test test-compat compat-lock lint docs bench clean

$(STAMP): pyproject.toml requirements/lock.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -c requirements/lock.txt -e ".[dev]"
	touch $(STAMP)

demo: $(STAMP)
	OMP_NUM_THREADS=1 $(VENV)/bin/torchrl-bier demo

test: $(STAMP)
	OMP_NUM_THREADS=1 $(PY) -m pytest -q -n auto --maxprocesses 4 --dist loadgroup --durations=10

test-compat:
	PYTHON=$(PYTHON) bash tools/test_compat.sh

compat-lock:
	PYTHON=$(PYTHON) bash tools/test_compat.sh lock

# the documentation site (Sphinx, docs/): the guides (MyST), the README as getting started and
# the reference from the docstrings, HTML under build/docs/html; warnings are errors, so a
# docstring that does not render or a link to a missing page or anchor fails (Sphinx and MyST
# come with the dev extra, which includes docs)
SPHINXOPTS ?= -W --keep-going
docs: $(STAMP)
	rm -rf docs/api/generated
	$(PY) -m sphinx -b html -q $(SPHINXOPTS) docs build/docs/html
	@echo "Documentation: build/docs/html/index.html"

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

bench: $(STAMP)
	OMP_NUM_THREADS=1 $(PY) -m benchmarks.bench_buffers
	OMP_NUM_THREADS=1 $(PY) -m benchmarks.bench_prefetch
	OMP_NUM_THREADS=1 $(PY) -m benchmarks.bench_env
	OMP_NUM_THREADS=1 $(PY) -m benchmarks.bench_dynamics
	OMP_NUM_THREADS=1 $(PY) -m benchmarks.bench_sac_update
	OMP_NUM_THREADS=1 $(PY) -m benchmarks.bench_train_hopper

clean:
	rm -rf $(VENV) .venv-compat build *.egg-info .pytest_cache
