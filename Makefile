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

.PHONY: venv test test-fast lint format coverage demo demo-faults bench clean browser study

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test,bench,jsbsim]'
	touch $(STAMP)

venv: $(STAMP)

# The console's browser tests (tests/browser) drive Debian's chromium: installed here with apt-get when missing
# (as root). A failed install does not fail the target: those tests then skip, saying why.
CHROMIUM := /usr/bin/chromium

test: lint browser
	$(BIN)/python -m pytest -q

browser:
	@if [ -x $(CHROMIUM) ]; then \
		echo "browser: $(CHROMIUM) is there"; \
	elif [ "$$(id -u)" != 0 ] || ! command -v apt-get >/dev/null; then \
		echo "browser: $(CHROMIUM) is missing and cannot be installed here (needs apt-get as root): the browser tests will skip"; \
	else \
		echo "browser: installing Debian's chromium with apt-get"; \
		(DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium >/dev/null 2>&1 \
			|| (apt-get update -q >/dev/null 2>&1 && DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium >/dev/null 2>&1)) \
			&& echo "browser: installed $$($(CHROMIUM) --version 2>/dev/null)" \
			|| echo "browser: apt-get could not install chromium: the browser tests will skip"; \
	fi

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

# Two mothers and 60 UAVs (examples/two_mothers_60.json) at 40x: about 2 minutes; writes demo-out/two_mothers_60/.
.PHONY: demo-mothers
demo-mothers: $(STAMP)
	$(BIN)/python tools/demo.py --scenario examples/two_mothers_60.json

# The demo kinematic and on JSBSim, calm and in a 10 m/s wind, then the closed loop in that wind on both, side by
# side in demo-out/fidelity.json (tools/fidelity.py; see README "Fidelity").
.PHONY: fidelity
fidelity: $(STAMP)
	$(BIN)/python tools/fidelity.py --closed-loop

# The paper's Monte Carlo study (Table 6): its six examples, ga and auto, 100 seeds each; report in study-out/table6.md.
study: $(STAMP)
	$(BIN)/python -m gcs.cli study examples/study_table6.json --out study-out

bench: $(STAMP)
	$(BIN)/python bench/bench_planner.py
	$(BIN)/python bench/bench_scheduling.py
	$(BIN)/python bench/bench_separation.py
	$(BIN)/python bench/bench_scale.py
	$(BIN)/python bench/bench_sim.py
	$(BIN)/python bench/bench_upload.py
	$(BIN)/python bench/bench_mothers.py
	$(BIN)/python bench/bench_console.py
	$(BIN)/python bench/bench_execution.py

clean:
	rm -rf $(VENV) demo-out .pytest_cache
