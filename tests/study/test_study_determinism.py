"""A study on a real 2-worker LocalCluster computes, row for row, what the same study computes serially."""

from __future__ import annotations

import time

import pytest

from gcs.cli import main
from gcs.study.executors import SerialExecutor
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
def test_a_two_worker_cluster_gives_the_serial_results_row_for_row(tmp_path, capsys):
    spec = write_spec(tmp_path, SPEC)
    serial = run_study(load_study(spec), tmp_path / "serial", SerialExecutor(), progress=False, report=False)
    with local_cluster(2) as client:
        started, address = time.time(), client.scheduler.address
        client.get_task_stream()  # the scheduler records which worker ran each task from now on
        # The command on an existing cluster (--scheduler), as a user would run it.
        code = main(["study", str(spec), "--out", str(tmp_path / "dask"), "--scheduler", address])
        err = capsys.readouterr().err
        workers_used = {entry["worker"] for entry in client.get_task_stream(start=started)}

    assert code == 0, err
    assert f"24 runs on the cluster at {address} (2 workers)" in err
    assert len(workers_used) == 2  # both workers planned some of it
    assert serial.runs_computed == 4 * 2 * 3 and serial.tasks_run > 2
    serial_rows = results_without_runtime(tmp_path / "serial")
    assert results_without_runtime(tmp_path / "dask") == serial_rows
    assert len(serial_rows) == 24 and all(row["status"] in ("optimal", "feasible") for row in serial_rows)
    # The study order is the spec's: scenario instances, then methods, then seeds.
    assert [row["scenario"] for row in serial_rows[::6]] == ["swarm10_straight", "gen8#0", "gen8#1", "m10_jitter#5"]
    assert [row["seed"] for row in serial_rows[:6]] == ["0", "1", "2"] * 2
