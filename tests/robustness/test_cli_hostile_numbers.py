"""Issue 9, item 9: tiny and huge numbers in any field of a scenario never give a traceback.

Every numeric field of a bundled example, in turn, gets each hostile value (1e-300, 1e308, ints beyond the
float range, 5000 digits...). `recovery plan` (in process: about 400 runs) must then either plan, or exit 2
with one line naming that field; no exception may escape, and none may take long. The console entry
point itself is exercised on the same kinds of file in test_cli_hostile_files.py.
"""

from __future__ import annotations

import copy
import json
import time
from pathlib import Path

import pytest

from gcs.cli import main

pytestmark = pytest.mark.timeout(240)
EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "swarm10_straight.json"
# JSON literals, written into the file as they are (so that ints beyond float range stay ints).
HOSTILE_LITERALS = ("1e-300", "-1e-300", "1e308", "-1e308", "1e16", "-1", "1" + "0" * 400, "9" * 5000, "1e999")
# Refusals the planner words through another field: a tiny service time is refused as the sample spacing
# it is shorter than, and the message says so.
NAMED_OTHERWISE = {"recovery.service_time_s": "service time"}
# A run that plans may take this long (the example plans in 0.05 s); a value that makes the planner crawl
# is a finding too.
MAX_RUN_S = 10.0


def _numeric_fields(document, location=()):
    """(path, field name as errors print it) of every number; the first two entries of each list only."""
    if isinstance(document, dict):
        for key, value in document.items():
            yield from _numeric_fields(value, (*location, key))
    elif isinstance(document, list):
        for index, value in enumerate(document[:2]):
            yield from _numeric_fields(value, (*location, index))
    elif isinstance(document, int | float) and not isinstance(document, bool):
        field = ""
        for part in location:
            field += f"[{part}]" if isinstance(part, int) else (f".{part}" if field else part)
        yield location, field


BASE = json.loads(EXAMPLE.read_text())
FIELDS = list(_numeric_fields(BASE))


def _document_text(location, literal: str) -> str:
    document = copy.deepcopy(BASE)
    node = document
    for key in location[:-1]:
        node = node[key]
    node[location[-1]] = "__HOSTILE__"
    return json.dumps(document).replace('"__HOSTILE__"', literal)


def _literal_id(text: str) -> str:
    return text if len(text) < 12 else f"{len(text)}-digits"


@pytest.mark.parametrize("literal", HOSTILE_LITERALS, ids=_literal_id)
def test_a_hostile_number_in_any_field_plans_or_is_one_line_naming_that_field(tmp_path, capsys, literal):
    assert len(FIELDS) > 30
    scenario, plan = tmp_path / "scenario.json", tmp_path / "plan.json"
    outcomes = {}
    for location, field in FIELDS:
        scenario.write_text(_document_text(location, literal))
        started = time.monotonic()
        code = main(["plan", str(scenario), "-o", str(plan)])  # an escaping exception fails the test here
        elapsed_s = time.monotonic() - started
        captured = capsys.readouterr()
        assert elapsed_s < MAX_RUN_S, (field, literal, elapsed_s)
        assert captured.out == "" and "Traceback" not in captured.err
        if code == 0:
            json.loads(plan.read_text())
        else:
            assert code == 2, (field, captured.err)
            lines = captured.err.strip().splitlines()
            assert len(lines) == 1 and lines[0].startswith("recovery: error: invalid scenario"), captured.err
            assert field in lines[0] or NAMED_OTHERWISE.get(field, field) in lines[0], (field, lines[0][:300])
        outcomes[field] = code
    if literal in ("1e308", "-1e308", "1e16", "1" + "0" * 400, "9" * 5000, "1e999"):
        assert set(outcomes.values()) == {2}, outcomes  # far beyond any quantity: refused everywhere
