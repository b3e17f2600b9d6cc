"""Each package's public entry points carry a numpydoc docstring (Parameters, Returns, Examples), and the
examples in them run and give what they say."""

import doctest
import importlib
import inspect

import pytest

# (module, name): the entry points a newcomer starts from.
ENTRY_POINTS = [
    ("planner.solve", "plan_recovery"),
    ("planner.windows", "compute_windows"),
    ("planner.ga", "run_ga"),
    ("planner.exact", "solve_exact"),
    ("planner.local_search", "descend"),
    ("planner.order_search", "search_order"),
    ("planner.bounds", "closing_upper_bound"),
    ("planner.schedule", "ScheduleRules"),
    ("gcs.main", "create_app"),
    ("gcs.scenario_io", "load_problem"),
    ("gcs.plan_scenario", "plan_scenario"),
    ("links.mission_upload", "upload_missions"),
    ("links.telemetry", "TelemetryRegistry"),
    ("sim.simulator", "Simulator"),
    ("sim.simulator", "SimulatorProcess"),
    ("sim.simulator", "run_simulator"),
]
DOCTEST_MODULES = sorted({module for module, _ in ENTRY_POINTS})


@pytest.mark.parametrize(("module", "name"), ENTRY_POINTS)
def test_an_entry_point_has_a_numpydoc_docstring(module, name):
    doc = inspect.getdoc(getattr(importlib.import_module(module), name)) or ""
    for section in ("Parameters\n----------", "Examples\n--------"):
        assert section in doc, f"{module}.{name} has no '{section.splitlines()[0]}' section"
    if not inspect.isclass(getattr(importlib.import_module(module), name)):
        assert "Returns\n-------" in doc, f"{module}.{name} has no 'Returns' section"


@pytest.mark.parametrize("module", DOCTEST_MODULES)
def test_the_examples_in_the_docstrings_run(module):
    result = doctest.testmod(importlib.import_module(module), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0
