"""results.csv, summary.json and errors.jsonl, built from a study's rows (read back from batches/, so the same
whether the study ran in one go or was resumed).

- results.csv: one row per run in the study's order (gcs.study.spec.Study.runs: scenario instances as the spec
  lists them, then methods as it lists them, then seeds ascending), the columns of gcs.study.rows.CSV_COLUMNS.
- summary.json: per (scenario instance, method), J's mean, population std (numpy's, ddof=0), best and worst over
  the runs that did not fail, the runtime's mean and total over all runs, and the rate at which runs reach the
  best-known J (the largest of the study for that instance, within 1e-9; proven when a run reaching it was
  optimal); a failed run does not reach it.
- errors.jsonl: one line per failed run, {"scenario", "method", "seed", "error"}.
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gcs.study.rows import CSV_COLUMNS, RunRow
from gcs.study.spec import RunKey, Study
from gcs.study.store import write_atomically

RESULTS_FILE = "results.csv"
SUMMARY_FILE = "summary.json"
ERRORS_FILE = "errors.jsonl"
# J within this of the best known counts as reaching it (J is a sum of N terms of order 1).
BEST_KNOWN_TOLERANCE = 1e-9


@dataclass(frozen=True, slots=True)
class StudyResults:
    rows: tuple[RunRow, ...]  # in the study's order
    missing: int  # runs with no row (0 once a study has finished)
    failed: int  # error rows
    summary: dict[str, Any]


def write_results(study: Study, rows_by_key: dict[RunKey, RunRow], out_dir: Path) -> StudyResults:
    """Write results.csv, summary.json and errors.jsonl into out_dir (each atomically).

    Parameters
    ----------
    study
        The study, for its order and name.
    rows_by_key
        Its rows by run (gcs.study.store.BatchStore.read_rows); rows of runs not in the study are ignored.
    out_dir
        The study directory.

    Returns
    -------
    StudyResults
        The rows in order, how many runs have none, how many failed, and the summary written.
    """
    keys = [run.key for run in study.runs()]
    rows = tuple(rows_by_key[key] for key in keys if key in rows_by_key)
    summary = summarize(study.name, rows)
    write_atomically(out_dir / RESULTS_FILE, results_csv(rows))
    write_atomically(out_dir / SUMMARY_FILE, json.dumps(summary, indent=2) + "\n")
    errors = [
        json.dumps({"scenario": row.scenario, "method": row.method, "seed": row.seed, "error": row.error}) + "\n"
        for row in rows
        if row.failed
    ]
    write_atomically(out_dir / ERRORS_FILE, "".join(errors))
    return StudyResults(rows, len(keys) - len(rows), len(errors), summary)


def results_csv(rows: Sequence[RunRow]) -> str:
    text = io.StringIO()
    writer = csv.writer(text, lineterminator="\n")
    writer.writerow(CSV_COLUMNS)
    writer.writerows(row.csv_fields() for row in rows)
    return text.getvalue()


def _best_known(rows: Sequence[RunRow]) -> dict[str, dict[str, Any]]:
    """Per scenario instance: the largest J of any run, and whether a run reaching it was proven optimal."""
    best: dict[str, dict[str, Any]] = {}
    for row in rows:
        entry = best.setdefault(row.scenario, {"objective": None, "proven": False})
        if row.objective is not None and (entry["objective"] is None or row.objective > entry["objective"]):
            entry["objective"] = row.objective
    for row in rows:
        entry = best[row.scenario]
        if row.status == "optimal" and _reaches(row, entry["objective"]):
            entry["proven"] = True
    return best


def _reaches(row: RunRow, best_objective: float | None) -> bool:
    return (
        row.objective is not None
        and best_objective is not None
        and row.objective >= best_objective - BEST_KNOWN_TOLERANCE
    )


def summarize(name: str, rows: Sequence[RunRow]) -> dict[str, Any]:
    """The summary.json document of rows in the study's order (the study contract's shape)."""
    best_known = _best_known(rows)
    grouped: dict[tuple[str, str], list[RunRow]] = {}
    for row in rows:
        grouped.setdefault((row.scenario, row.method), []).append(row)
    groups = []
    for (scenario, method), group_rows in grouped.items():
        best = best_known[scenario]
        objectives = np.array([row.objective for row in group_rows if row.objective is not None], dtype=float)
        runtimes_s = np.array([row.runtime_s for row in group_rows], dtype=float)
        groups.append(
            {
                "scenario": scenario,
                "method": method,
                "runs": len(group_rows),
                "objective": {
                    "mean": _float(objectives.mean()) if objectives.size else None,
                    "std": _float(objectives.std()) if objectives.size else None,
                    "best": _float(objectives.max()) if objectives.size else None,
                    "worst": _float(objectives.min()) if objectives.size else None,
                },
                "runtime_s": {"mean": _float(runtimes_s.mean()), "total": _float(runtimes_s.sum())},
                "best_known": best["objective"],
                "best_known_proven": best["proven"],
                "reaches_best_known_rate": sum(_reaches(row, best["objective"]) for row in group_rows)
                / len(group_rows),
            }
        )
    return {"name": name, "runs": len(rows), "groups": groups, "best_known": best_known}


def _float(value: np.floating[Any]) -> float:
    return float(value)
