"""A worker process killed in the middle of a study: Dask reruns its task elsewhere, and every run has its row once."""

from __future__ import annotations

import os
import signal
import time

import pytest

from gcs.study.executors import DaskExecutor, SerialExecutor
from gcs.study.runner import run_study
from gcs.study.spec import load_study
from tests.study.study_helpers import batch_keys, example, local_cluster, results_without_runtime, write_spec

SEEDS = 12
SPEC = {
    "name": "fault",
    "scenarios": [{"name": "swarm20_straight", "file": example("swarm20_straight")}],
    # About 0.3 s a run (the windows of 20 UAVs, then the GA up to the proven bound); one run a task.
    "methods": [{"name": "ga", "solver": {"method": "ga", "generations": 200, "time_limit_s": 600}}],
    "seeds": {"start": 0, "count": SEEDS},
    "batch_target_s": 0.01,
}


def _busy_worker(client, timeout_s: float = 10.0) -> tuple[str, list[str]]:
    """A worker with a study task in hand, and its tasks."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for address, keys in client.processing().items():
            if keys:
                return address, list(keys)
        time.sleep(0.02)
    raise AssertionError("no worker took a task")


@pytest.mark.timeout(120)
def test_a_killed_worker_loses_no_run_and_counts_none_twice(tmp_path):
    study = load_study(write_spec(tmp_path, SPEC))
    killed: dict[str, object] = {}
    with local_cluster(2) as client:
        pids = client.run(os.getpid)  # worker address -> its process id

        def kill_a_busy_worker(result, path):
            if killed:
                return
            address, keys = _busy_worker(client)
            killed.update(address=address, pid=pids[address], keys=keys)
            os.kill(pids[address], signal.SIGKILL)

        outcome = run_study(
            study,
            tmp_path / "dask",
            DaskExecutor(client),
            progress=False,
            report=False,
            on_task_written=kill_a_busy_worker,
        )
        assert pids[killed["address"]] not in client.run(os.getpid).values()  # that process is gone

    # The tasks the dead worker held were run again elsewhere and their rows stored once.
    for key in killed["keys"]:
        assert (tmp_path / "dask" / "batches" / f"{key.removeprefix('study-task-')}.jsonl").exists()
    keys = batch_keys(tmp_path / "dask")
    assert len(keys) == SEEDS and sorted(keys) == [("swarm20_straight", "ga", seed) for seed in range(SEEDS)]
    assert outcome.tasks_failed == 0 and outcome.results.failed == 0 and outcome.results.missing == 0

    reference = run_study(study, tmp_path / "serial", SerialExecutor(), progress=False, report=False)
    assert reference.runs_computed == SEEDS
    assert results_without_runtime(tmp_path / "dask") == results_without_runtime(tmp_path / "serial")
