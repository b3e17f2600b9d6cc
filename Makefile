# Two entry points: `make demo` runs the main job, `make test` runs the tests.
# Each builds its own virtual environment in .venv from pyproject.toml.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: venv test test-fast lint demo bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test,bench]'
	touch $(STAMP)

venv: $(STAMP)

test: $(STAMP)
	$(BIN)/ruff check planner gcs links sim tests bench tools
	$(BIN)/python -m pytest -q

test-fast: $(STAMP)
	$(BIN)/python -m pytest -q -m "not slow and not sitl"

lint: $(STAMP)
	$(BIN)/ruff check planner gcs links sim tests bench tools

demo: $(STAMP)
	$(BIN)/python tools/demo.py

bench: $(STAMP)
	$(BIN)/python bench/bench_planner.py
	$(BIN)/python bench/bench_scheduling.py
	$(BIN)/python bench/bench_separation.py
	$(BIN)/python bench/bench_scale.py
	$(BIN)/python bench/bench_sim.py
	$(BIN)/python bench/bench_upload.py

clean:
	rm -rf $(VENV) demo-out .pytest_cache
