# gyrorod: every target bootstraps .venv from the pinned lock file on first use.
# A second run finds the stamp newer than the lock and pyproject and installs nothing.
VENV    := .venv
PY      := $(VENV)/bin/python
STAMP   := $(VENV)/.gyrorod-installed
PYTEST_ARGS ?=
# parallel test workers (pytest-xdist): one per core, each test file on one worker (in order,
# with its module fixtures); 0 runs the tests in this process
PYTEST_WORKERS ?= auto
# the package's bytecode, written once rather than compiled again by every process: an editable
# install writes none, and environments that set PYTHONDONTWRITEBYTECODE (CI images) never
# cache it (~0.3 s of each gyrorod process; up to date, the step is a few stat calls)
BYTECODE = $(PY) -m compileall -q -j 0 fem forms runs postprocess
export OPENBLAS_NUM_THREADS ?= 1
export OMP_NUM_THREADS ?= 1
export MPLBACKEND ?= Agg
export PYVISTA_OFF_SCREEN ?= true

.PHONY: venv demo docs lint test test-fast test-slow clean

venv: $(STAMP)

$(STAMP): requirements.lock pyproject.toml
	@set -e; if [ ! -x $(PY) ]; then \
	  interp=$$(tools/find-python); \
	  echo "creating $(VENV) with $$interp"; \
	  "$$interp" -m venv $(VENV); \
	fi
	$(PY) -m pip install --quiet --disable-pip-version-check -r requirements.lock
	$(PY) -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation -e .
	@$(BYTECODE)
	@touch $(STAMP)

demo: $(STAMP)
	@$(BYTECODE)
	$(VENV)/bin/gyrorod run runs/scenes/cantilever_straight.toml --out results/demo

# The documentation site (docs/_build/html/index.html), rebuilt from scratch so that every
# docstring is read again (and no page of a moved module lingers); a warning is an error.
# It runs no simulation.
docs: $(STAMP)
	rm -rf docs/api/generated docs/demos/generated
	$(PY) -m sphinx -E -W --keep-going -q -b html docs docs/_build/html
	@echo "docs: open docs/_build/html/index.html"

# the same checks as .pre-commit-config.yaml: style, format, complexity (ruff C901), sizes, types
lint: $(STAMP)
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .
	$(PY) tools/check-sizes
	$(PY) -m mypy

test: $(STAMP)
	@$(BYTECODE)
	$(PY) -m pytest -q -n $(PYTEST_WORKERS) --dist loadfile $(PYTEST_ARGS)

# unit tests without whole runs (tests/conftest.py FAST_MODULES), in well under a minute
test-fast: $(STAMP)
	$(PY) -m pytest -q -m "fast and not slow" $(PYTEST_ARGS)

test-slow: $(STAMP)
	@$(BYTECODE)
	$(PY) -m pytest -q -n $(PYTEST_WORKERS) --dist loadfile -m slow $(PYTEST_ARGS)

clean:
	rm -rf $(VENV) results .pytest_cache docs/_build docs/api/generated docs/demos/generated
