# Two entry points: `make demo` runs the main job, `make test` runs the tests.
# Each builds its own virtual environment in .venv from pyproject.toml.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# Every directory of Python the linters and the formatter look at.
PACKAGES := planner gcs links sim tests bench tools
# What mypy checks: strict on planner/ and links/ (pyproject.toml), default on the rest. tests/ is not type-checked.
TYPED_PACKAGES := planner links gcs sim bench tools

.PHONY: venv test test-fast lint format coverage demo demo-faults bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test,bench]'
	touch $(STAMP)

venv: $(STAMP)

test: lint
	$(BIN)/python -m pytest -q

test-fast: $(STAMP)
	$(BIN)/python -m pytest -q -m "not slow and not sitl"

lint: $(STAMP)
	$(BIN)/ruff check $(PACKAGES)
	$(BIN)/ruff format --check $(PACKAGES)
	$(BIN)/mypy $(TYPED_PACKAGES)

format: $(STAMP)
	$(BIN)/ruff format $(PACKAGES)
	$(BIN)/ruff check --fix $(PACKAGES)

coverage: $(STAMP)
	$(BIN)/python -m pytest -q --cov=planner --cov=links --cov=sim --cov=gcs --cov-report=term-missing:skip-covered

demo: $(STAMP)
	$(BIN)/python tools/demo.py

demo-faults: $(STAMP)
	$(BIN)/python tools/demo.py --faults

bench: $(STAMP)
	$(BIN)/python bench/bench_planner.py
	$(BIN)/python bench/bench_scheduling.py
	$(BIN)/python bench/bench_separation.py
	$(BIN)/python bench/bench_scale.py
	$(BIN)/python bench/bench_sim.py
	$(BIN)/python bench/bench_upload.py

clean:
	rm -rf $(VENV) demo-out .pytest_cache
