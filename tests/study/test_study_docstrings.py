"""The study's entry points carry numpydoc docstrings whose examples run (as tests/test_docstrings.py checks for
the other packages' entry points)."""

import doctest
import importlib
import inspect

import pytest

ENTRY_POINTS = [
    ("gcs.study.spec", "load_study"),
    ("gcs.study.scenarios", "perturb_scenario"),
    ("gcs.study.tasks", "run_task"),
    ("gcs.study.runner", "run_study"),
    ("gcs.study.results", "write_results"),
    ("gcs.study.executors", "open_executor"),
]


@pytest.mark.parametrize(("module", "name"), ENTRY_POINTS)
def test_an_entry_point_has_a_numpydoc_docstring(module, name):
    doc = inspect.getdoc(getattr(importlib.import_module(module), name)) or ""
    assert "Parameters\n----------" in doc
    assert "Returns\n-------" in doc or "Raises\n------" in doc


@pytest.mark.timeout(60)
@pytest.mark.parametrize("module", ["gcs.study.spec", "gcs.study.scenarios", "gcs.study.tasks"])
def test_the_examples_in_the_docstrings_run(module):
    result = doctest.testmod(importlib.import_module(module), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0
