"""A study whose report cannot be made (a results file the report refuses) keeps its results and says why: the
report comes last and never costs the runs."""

from __future__ import annotations

import pytest

import gcs.study.runner as runner
from gcs.study.executors import SerialExecutor
from gcs.study.report import StudyReportError
from gcs.study.runner import run_study
from gcs.study.spec import load_study
from tests.study.study_helpers import example, write_spec

SPEC = {
    "name": "report-failure",
    "scenarios": [{"name": "swarm10_straight", "file": example("swarm10_straight")}],
    "methods": [{"name": "auto", "solver": {"method": "auto"}}],
    "seeds": {"start": 0, "count": 2},
}


@pytest.mark.timeout(60)
def test_a_report_that_fails_leaves_the_results_and_says_why(tmp_path, monkeypatch):
    def refused(out_dir):
        raise StudyReportError(f"{out_dir / 'results.csv'} line 2: not a number")

    monkeypatch.setattr(runner, "write_report", refused)
    study = load_study(write_spec(tmp_path, SPEC))
    outcome = run_study(study, tmp_path / "out", SerialExecutor(), progress=False)
    assert outcome.report_note.startswith("no report: ") and "line 2: not a number" in outcome.report_note
    lines = (tmp_path / "out" / "results.csv").read_text().splitlines()
    assert len(lines) == 3 and lines[0].startswith("scenario,method,seed")
    assert (tmp_path / "out" / "summary.json").exists() and not (tmp_path / "out" / "table6.md").exists()


@pytest.mark.timeout(60)
def test_the_report_is_written_at_the_end_of_a_study(tmp_path):
    study = load_study(write_spec(tmp_path, SPEC))
    outcome = run_study(study, tmp_path / "out", SerialExecutor(), progress=False)
    assert outcome.report_note.startswith("report: ")
    table = (tmp_path / "out" / "table6.md").read_text()
    assert "| non-maneuvering | 10 | auto | 2 | 0 |" in table
