"""A study on a real 2-worker LocalCluster computes, row for row, what the same study computes serially."""

from __future__ import annotations

import pytest
from distributed import get_task_stream

from gcs.study.executors import DaskExecutor, SerialExecutor
from gcs.study.runner import run_study
from gcs.study.spec import load_study
from tests.study.study_helpers import example, local_cluster, results_without_runtime, write_spec

SPEC = {
    "name": "determinism",
    "scenarios": [
        {"name": "swarm10_straight", "file": example("swarm10_straight")},
        {"name": "gen8", "generated": {"uav_count": 8, "seeds": {"start": 0, "count": 2}}},
        {
            "name": "m10_jitter",
            "perturbed": {
                "file": example("swarm10_maneuvering"),
                "position_sigma_m": 2000.0,
                "heading_sigma_deg": 10.0,
                "seeds": {"start": 5, "count": 1},
            },
        },
    ],
    "methods": [
        {"name": "auto", "solver": {"method": "auto"}},
        # Few generations and a time limit far beyond them: the GA stops on its generation count, not the clock.
        {"name": "ga_short", "solver": {"method": "ga", "generations": 40, "population": 30, "time_limit_s": 600}},
    ],
    "seeds": {"start": 0, "count": 3},
    # Tiny tasks: the runs spread over both workers and come back out of order.
    "batch_target_s": 0.01,
}


@pytest.mark.timeout(120)
def test_a_two_worker_cluster_gives_the_serial_results_row_for_row(tmp_path):
    study = load_study(write_spec(tmp_path, SPEC))
    serial = run_study(study, tmp_path / "serial", SerialExecutor(), progress=False, report=False)
    with local_cluster(2) as client:
        with get_task_stream(client) as stream:
            distributed = run_study(study, tmp_path / "dask", DaskExecutor(client), progress=False, report=False)
        workers_used = {entry["worker"] for entry in stream.data}

    assert len(workers_used) == 2  # both workers planned some of it
    assert distributed.tasks_run > 2 and distributed.runs_computed == serial.runs_computed == 4 * 2 * 3
    serial_rows = results_without_runtime(tmp_path / "serial")
    assert results_without_runtime(tmp_path / "dask") == serial_rows
    assert len(serial_rows) == 24 and all(row["status"] in ("optimal", "feasible") for row in serial_rows)
    # The rows are the planner's: the GA on a perturbed swarm is not all at the optimum auto proves, and seeds
    # differ; the study order is the spec's (scenarios, then methods, then seeds).
    assert [row["scenario"] for row in serial_rows[::6]] == ["swarm10_straight", "gen8#0", "gen8#1", "m10_jitter#5"]
    assert [row["seed"] for row in serial_rows[:6]] == ["0", "1", "2"] * 2
    assert (tmp_path / "dask" / "summary.json").read_text() != ""
