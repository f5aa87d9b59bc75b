# forestnav: `make demo` and `make test` work on a fresh machine (they create .venv).
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
PIP    := $(VENV)/bin/pip
OUT    ?= results

.PHONY: demo test lint typecheck unit bench clean venv

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PIP) install --quiet --upgrade pip
	$(PIP) install --quiet -e .
	$(PY) -m forestnav._warmup
	touch $@

$(VENV)/.installed-dev: $(VENV)/.installed pyproject.toml
	$(PIP) install --quiet -e '.[dev,serve,dask]'
	touch $@

$(VENV)/.installed-bench: $(VENV)/.installed-dev pyproject.toml
	$(PIP) install --quiet -e '.[dev,serve,dask,bench]'
	touch $@

venv: $(VENV)/.installed

## the main job: reproduce the paper's three experiments on the built-in defaults
demo: $(VENV)/.installed
	$(VENV)/bin/forestnav reproduce all --out $(OUT)

## ruff, mypy and the test suite (with the dask extra: the batch tests start clusters)
test: $(VENV)/.installed-dev
	$(VENV)/bin/ruff check src tests benchmarks scripts
	$(VENV)/bin/ruff format --check src tests benchmarks scripts
	$(VENV)/bin/mypy
	$(VENV)/bin/pytest -q

## speed against the peer libraries (installs them)
bench: $(VENV)/.installed-bench
	$(PY) benchmarks/bench_astar.py
	$(PY) benchmarks/bench_planners.py
	$(PY) benchmarks/bench_3d.py

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .mypy_cache .ruff_cache
