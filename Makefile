# Two commands for a fresh machine: `make demo` and `make test`.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP_CORE := $(VENV)/.installed-core
STAMP_TEST := $(VENV)/.installed-test
STAMP_BENCH := $(VENV)/.installed-bench
EXTRAS_TEST := test,fast,sim,dask,anim,hw,viewer
LINT_DIRS := $(wildcard src tests benchmarks examples)

.PHONY: demo test bench lint typecheck clean examples

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip

$(STAMP_CORE): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install -q -e ".[fast,anim,hw,sim,viewer]"
	touch $@

$(STAMP_TEST): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install -q -e ".[$(EXTRAS_TEST)]"
	touch $@ $(STAMP_CORE)

$(STAMP_BENCH): $(STAMP_TEST)
	$(BIN)/python -m pip install -q -e ".[$(EXTRAS_TEST),bench]"
	touch $@

demo: $(STAMP_CORE)
	$(BIN)/rtr demo

lint: $(STAMP_TEST)
	$(BIN)/ruff check $(LINT_DIRS)
	$(BIN)/ruff format --check $(LINT_DIRS)

typecheck: $(STAMP_TEST)
	$(BIN)/mypy

test: lint typecheck
	MPLBACKEND=Agg $(BIN)/python examples/run_all.py
	MPLBACKEND=Agg $(BIN)/python -m pytest -n 2 tests

bench: $(STAMP_BENCH)
	MPLBACKEND=Agg $(BIN)/python benchmarks/run.py

clean:
	rm -rf $(VENV) rtr-demo .pytest_cache .mypy_cache .ruff_cache
