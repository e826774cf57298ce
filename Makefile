# Two commands for a fresh machine: `make demo` and `make test`.
#
# Python packages come from uv.lock only (every package pinned, with hashes): uv, itself
# installed from PyPI with pip --require-hashes (tools/uv-requirements.txt) into .venv-uv/,
# syncs .venv/ to exactly the locked versions. `make upgrade` re-resolves to the newest
# releases and keeps the new lock only when the whole suite passes with it.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
UVENV := .venv-uv
UV := $(UVENV)/bin/uv
export UV_PROJECT_ENVIRONMENT := $(VENV)
export UV_PYTHON_DOWNLOADS := never
STAMP_CORE := $(VENV)/.installed-core
STAMP_TEST := $(VENV)/.installed-test
STAMP_BENCH := $(VENV)/.installed-bench
EXTRAS_CORE := --extra fast --extra anim --extra hw --extra sim --extra viewer
EXTRAS_TEST := $(EXTRAS_CORE) --extra test --extra dask --extra docs --extra tracker --extra ndi
# --compile-bytecode, and compileall over src/ (the editable rtrkit) after each sync: every
# command starts from .pyc files, also where PYTHONDONTWRITEBYTECODE is set (as on CI and
# this project's machines), where Python would otherwise compile ~270 modules on every start
# (~0.6 s of each `rtr` command)
SYNC := $(UV) sync --locked --no-dev --python $(PY) --quiet --compile-bytecode
COMPILE_SRC := $(BIN)/python -m compileall -q src
LINT_DIRS := $(wildcard src tests benchmarks examples docs tools)

.PHONY: demo test bench lint typecheck clean examples system-deps upgrade setup-time firmware firmware-check

$(UV): tools/uv-requirements.txt
	$(PY) -m venv $(UVENV)
	$(UVENV)/bin/python -m pip install -q --disable-pip-version-check --require-hashes \
		-r tools/uv-requirements.txt
	touch $@

$(STAMP_CORE): pyproject.toml uv.lock | $(UV)
	$(SYNC) $(EXTRAS_CORE)
	$(COMPILE_SRC)
	touch $@

$(STAMP_TEST): pyproject.toml uv.lock | $(UV)
	$(SYNC) $(EXTRAS_TEST)
	$(COMPILE_SRC)
	touch $@ $(STAMP_CORE)

$(STAMP_BENCH): pyproject.toml uv.lock | $(UV)
	$(SYNC) $(EXTRAS_TEST) --extra bench
	$(COMPILE_SRC)
	touch $@ $(STAMP_TEST) $(STAMP_CORE)

demo: $(STAMP_CORE)
	$(BIN)/rtr demo

# The Debian packages some tests need (installed when missing where root can apt-get;
# otherwise one line names what is missing and which tests will skip).
system-deps:
	@bash tools/system-deps.sh

# The reference pack firmware (firmware/, docs/firmware.md): the ATmega2560 image for
# FW_ROBOT (default the demo's robot) with avr-size's flash and RAM figures.
FW_ROBOT ?= paper-prototype
firmware: $(STAMP_CORE) system-deps
	$(BIN)/python -m rtrkit.pack.firmware build $(FW_ROBOT)

# The firmware's longer checks: the core's unit tests on the host, then power cuts at 50
# seeded instants of the demo plan in simavr (benchmarks/bench_firmware.py).
firmware-check: $(STAMP_TEST) system-deps
	$(BIN)/python -m pytest -q tests/test_firmware.py
	$(BIN)/python benchmarks/run.py firmware

lint: $(STAMP_TEST)
	$(BIN)/ruff check $(LINT_DIRS)
	$(BIN)/ruff format --check $(LINT_DIRS)

typecheck: $(STAMP_TEST)
	$(BIN)/mypy

# pytest --dist loadgroup: the tests marked xdist_group("demo") share one `rtr demo` run
# on one worker (tests/demo_run.py); every other test is distributed as by the default
test: system-deps lint typecheck
	MPLBACKEND=Agg $(BIN)/python examples/run_all.py
	MPLBACKEND=Agg $(BIN)/python -m pytest -n 2 --dist loadgroup --durations=15 tests

bench: $(STAMP_BENCH)
	MPLBACKEND=Agg $(BIN)/python benchmarks/run.py

# Re-resolve every dependency to its newest release; keep the new lock only if `make test`
# passes with it (otherwise the old lock is put back and the environment re-synced).
upgrade: | $(UV)
	cp uv.lock .uv.lock.before
	$(UV) lock --upgrade --python $(PY)
	@if $(MAKE) test; then \
		rm -f .uv.lock.before; echo "make upgrade: the suite passes; uv.lock rewritten (git diff uv.lock)"; \
	else \
		mv .uv.lock.before uv.lock; touch uv.lock; $(SYNC) $(EXTRAS_TEST); touch $(STAMP_TEST) $(STAMP_CORE); \
		echo "make upgrade: the suite fails with the newest releases; uv.lock left as it was" >&2; exit 1; \
	fi

clean:
	rm -rf $(VENV) $(UVENV) rtr-demo .pytest_cache .mypy_cache .ruff_cache site

# The documentation site: the CLI reference regenerated from the --help texts, built into
# site/ with warnings as errors, then every internal link, anchor, command and option checked.
.PHONY: docs
docs: $(STAMP_TEST)
	$(BIN)/python docs/gen_cli.py && $(BIN)/mkdocs build --strict -d site
	$(BIN)/python docs/check_site.py site
