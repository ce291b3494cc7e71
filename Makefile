# Two commands: `make train` (the main job on a short default budget) and `make test`.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
# A CPU build of torch is installed only when the venv has no torch yet; override for a GPU build,
# e.g. `make TORCH_SPEC=torch install`, or pre-install torch in $(VENV).
TORCH_SPEC ?= torch==2.13.0
TIMESTEPS ?= 10000
# Extras of `make install`: add dist (Ray, for suite.py --ray-address) with `make install EXTRAS=tests,zoo,dist`
EXTRAS ?= tests,zoo
ENV_ID ?= mo-hopper-2obj-v5

.PHONY: install train test test-fast test-soak test-all lint format mutation docs

$(VENV)/.installed: setup.cfg pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -c "import torch" 2>/dev/null || $(PY) -m pip install --quiet "$(TORCH_SPEC)"
	$(PY) -m pip install --quiet -e ".[$(EXTRAS)]"
	touch $@

install: $(VENV)/.installed

train: install
	$(PY) benchmarks/quickstart.py --env $(ENV_ID) --timesteps $(TIMESTEPS)

# Every test but the soak test, the slow ones (subprocess training, Ray, Optuna, kill and resume) included: CI's run.
test: install
	OMP_NUM_THREADS=1 $(PY) -m pytest tests -q

# The quick loop: no slow and no soak test.
test-fast: install
	OMP_NUM_THREADS=1 $(PY) -m pytest tests -q -m "not slow and not soak"

# The long kill-and-resume soak test alone.
test-soak: install
	OMP_NUM_THREADS=1 $(PY) -m pytest tests -q -m soak

test-all: install
	OMP_NUM_THREADS=1 $(PY) -m pytest tests -q -m ""

lint: install
	$(VENV)/bin/ruff check sb3_morl tests benchmarks docs/conf.py
	$(VENV)/bin/ruff format --check sb3_morl tests benchmarks docs/conf.py

format: install
	$(VENV)/bin/ruff format sb3_morl tests benchmarks docs/conf.py

# The Sphinx site (docs/), warnings as errors; installs the docs extra when the venv lacks it
docs: install
	$(PY) -c "import sphinx, sphinx_rtd_theme, myst_parser" 2>/dev/null || $(PY) -m pip install --quiet -e ".[docs]"
	$(VENV)/bin/sphinx-build -W --keep-going -b html docs docs/_build/html

# Mutation testing of sb3_morl/capql, buffers and common against the fast suite ([tool.mutmut] in pyproject.toml):
# hours on 2 cores, not in CI. MUTANTS="sb3_morl.buffers.relabelling*" limits the run to matching mutants.
MUTANTS ?=
mutation: install
	$(PY) -m pip install --quiet -e ".[mutation]"
	OMP_NUM_THREADS=1 $(VENV)/bin/mutmut run --max-children 2 $(MUTANTS)
	$(PY) benchmarks/mutation_report.py -o benchmarks/results/mutation
