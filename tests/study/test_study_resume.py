"""An interrupted study, rerun with the same --out, runs only what its batches lack, and ends as an
uninterrupted study does."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from gcs.study.batching import make_task
from gcs.study.executors import SerialExecutor
from gcs.study.runner import run_study
from gcs.study.spec import load_study
from gcs.study.store import open_store
from gcs.study.tasks import task_failure_rows
from tests.study.study_helpers import batch_keys, example, results_without_runtime, write_spec

SEEDS = 10
SPEC = {
    "name": "resume",
    "scenarios": [
        {"name": "swarm20_straight", "file": example("swarm20_straight")},
        {"name": "gen8", "generated": {"uav_count": 8, "seeds": {"start": 0, "count": 2}}},
    ],
    "methods": [{"name": "ga", "solver": {"method": "ga", "generations": 200, "time_limit_s": 600}}],
    "seeds": {"start": 0, "count": SEEDS},
    "batch_target_s": 0.01,  # a task per run: many batch files to interrupt between
}
TOTAL_RUNS = 3 * SEEDS


def _sigint_default() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _interrupt_after_batches(spec: Path, out: Path, batches: int, timeout_s: float = 60.0) -> int:
    """`recovery study` on a 2-worker LocalCluster, stopped by SIGINT (Ctrl-C) once it has stored `batches`."""
    process = subprocess.Popen(
        [sys.executable, "-m", "gcs.cli", "study", str(spec), "--out", str(out), "--workers", "2", "--no-progress"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,  # its own process group: its cluster's processes are ours to end if it hangs
        # Ctrl-C as a terminal delivers it: a test run started in the background (`make test &`) inherits SIGINT
        # ignored, Python then installs no KeyboardInterrupt handler, and the study ran on to its end (exit 0).
        preexec_fn=_sigint_default,
    )
    try:
        deadline = time.monotonic() + timeout_s
        while len(list((out / "batches").glob("*.jsonl"))) < batches:
            assert process.poll() is None, process.stderr.read().decode() if process.stderr else ""
            assert time.monotonic() < deadline, "the study stored no batches in time"
            time.sleep(0.05)
        process.send_signal(signal.SIGINT)
        return process.wait(timeout=30)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()


@pytest.mark.timeout(180)
def test_a_rerun_skips_the_stored_runs_and_ends_as_an_uninterrupted_study(tmp_path):
    spec = write_spec(tmp_path, SPEC)
    out = tmp_path / "interrupted"
    assert _interrupt_after_batches(spec, out, batches=3) == 130  # the shell's code for Ctrl-C

    assert not (out / "results.csv").exists()  # it stopped before the end
    stored = {path.name: (path.read_bytes(), path.stat().st_mtime_ns) for path in (out / "batches").glob("*.jsonl")}
    done_keys = batch_keys(out)  # every stored file is whole: each line a row
    assert 3 <= len(done_keys) < TOTAL_RUNS and len(set(done_keys)) == len(done_keys)

    computed: list[tuple[str, str, int]] = []
    study = load_study(spec)
    outcome = run_study(
        study,
        out,
        SerialExecutor(),
        progress=False,
        report=False,
        on_task_written=lambda result, path: computed.extend(row.key for row in result.rows),
    )

    assert outcome.runs_already_done == len(done_keys)
    assert outcome.runs_computed == len(computed) == TOTAL_RUNS - len(done_keys)
    assert not {(key.scenario, key.method, key.seed) for key in computed} & set(done_keys)  # nothing ran twice
    for name, (content, mtime_ns) in stored.items():  # the first attempt's batches are untouched
        assert (out / "batches" / name).read_bytes() == content
        assert (out / "batches" / name).stat().st_mtime_ns == mtime_ns
    assert sorted(batch_keys(out)) == sorted(set(batch_keys(out))) and len(batch_keys(out)) == TOTAL_RUNS

    uninterrupted = run_study(study, tmp_path / "once", SerialExecutor(), progress=False, report=False)
    assert uninterrupted.runs_computed == TOTAL_RUNS
    assert results_without_runtime(out) == results_without_runtime(tmp_path / "once")
    assert (out / "summary.json").exists()


@pytest.mark.timeout(60)
def test_a_finished_study_rerun_computes_nothing(tmp_path):
    spec = write_spec(tmp_path, {**SPEC, "scenarios": SPEC["scenarios"][1:], "seeds": {"count": 2}})
    study = load_study(spec)
    first = run_study(study, tmp_path / "out", SerialExecutor(), progress=False, report=False)
    again = run_study(study, tmp_path / "out", SerialExecutor(), progress=False, report=False)
    assert (first.runs_computed, again.runs_computed, again.runs_already_done) == (4, 0, 4)
    assert again.results.rows == first.results.rows


@pytest.mark.timeout(60)
def test_runs_of_a_task_lost_on_the_cluster_are_rerun_and_their_rows_replace_the_error_rows(tmp_path):
    spec = write_spec(tmp_path, {**SPEC, "scenarios": SPEC["scenarios"][1:], "seeds": {"count": 2}})
    study = load_study(spec)
    out = tmp_path / "out"
    lost = make_task(list(study.runs())[:3])
    # What the runner stores for a task Dask gave up on (its worker killed allowed-failures times).
    open_store(study, out).write(lost.task_id, task_failure_rows(lost, "KilledWorker: ..."))

    outcome = run_study(study, out, SerialExecutor(), progress=False, report=False)

    assert (outcome.runs_already_done, outcome.runs_computed) == (0, 4)
    assert outcome.results.failed == 0 and [row.status for row in outcome.results.rows] == ["optimal"] * 4
    assert len(batch_keys(out)) == 4 + 3  # the lost task's error rows are still on disk, and give way
