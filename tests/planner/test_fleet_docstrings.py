"""The several-mother entry points carry numpydoc docstrings whose examples run (as tests/test_docstrings.py does
for the single-mother ones)."""

import doctest
import importlib
import inspect

import pytest

ENTRY_POINTS = [
    ("planner.fleet_solve", "plan_fleet"),
    ("planner.fleet_windows", "compute_fleet_windows"),
    ("planner.fleet_exact", "solve_fleet_exact"),
    ("planner.fleet_search", "search_fleet"),
    ("planner.fleet_bounds", "fleet_upper_bound"),
    ("planner.fleet_schedule", "FleetRules"),
    ("planner.fleet_problem", "FleetProblem"),
]


@pytest.mark.parametrize(("module", "name"), ENTRY_POINTS)
def test_an_entry_point_has_a_numpydoc_docstring(module, name):
    item = getattr(importlib.import_module(module), name)
    doc = inspect.getdoc(item) or ""
    assert "Examples\n--------" in doc
    if not inspect.isclass(item):
        for section in ("Parameters\n----------", "Returns\n-------"):
            assert section in doc, f"{module}.{name} has no '{section.splitlines()[0]}' section"


@pytest.mark.timeout(60)
@pytest.mark.parametrize("module", sorted({module for module, _ in ENTRY_POINTS}))
def test_the_examples_in_the_docstrings_run(module):
    result = doctest.testmod(importlib.import_module(module), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0
