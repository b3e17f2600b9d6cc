"""A study from its spec to its outputs: open the directory (resuming what it holds), run the rest as tasks,
store each task's rows as it finishes, then write results.csv and summary.json from batches/ alone, and the
report (gcs.study.report, where there is one).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

from gcs.study.batching import batch, cost_groups, make_task
from gcs.study.executors import Finished, TaskExecutor, failure_result
from gcs.study.report import StudyReportError, write_report
from gcs.study.results import StudyResults, write_results
from gcs.study.rows import RunRow
from gcs.study.spec import Run, RunKey, Study
from gcs.study.store import BatchStore, open_store
from gcs.study.tasks import TaskResult


@dataclass(frozen=True, slots=True)
class StudyOutcome:
    """What a call of run_study did."""

    out_dir: Path
    runs_total: int
    runs_already_done: int  # found in batches/ and not run again
    runs_computed: int  # run by this call (failed tasks' runs included)
    tasks_run: int
    tasks_failed: int  # lost on the cluster: their runs are error rows that a rerun retries
    time_limited_runs: int  # stopped by solver.time_limit_s: their results depend on the machine's speed
    elapsed_s: float
    results: StudyResults
    report_note: str  # what became of the report


class _Progress:
    """A bar of runs done, with tasks done / known and an ETA, on stderr (tqdm)."""

    def __init__(self, total_runs: int, name: str, enabled: bool, stream: TextIO):
        from tqdm import tqdm

        self._bar = tqdm(
            total=total_runs, unit="run", desc=name or "study", file=stream, disable=not enabled, dynamic_ncols=True
        )
        self.tasks_done = 0
        self.tasks_known = 0

    def task_submitted(self) -> None:
        self.tasks_known += 1
        self._show()

    def task_done(self, runs: int) -> None:
        self.tasks_done += 1
        self._bar.update(runs)
        self._show()

    def _show(self) -> None:
        self._bar.set_postfix_str(f"tasks {self.tasks_done}/{self.tasks_known}", refresh=False)

    def close(self) -> None:
        self._bar.close()


def run_study(
    study: Study,
    out_dir: Path,
    executor: TaskExecutor,
    *,
    progress: bool = True,
    progress_stream: TextIO | None = None,
    on_task_written: Callable[[TaskResult, Path], None] | None = None,
    report: bool = True,
) -> StudyOutcome:
    """Run the runs of `study` not yet in out_dir/batches/, then write the outputs.

    Parameters
    ----------
    study
        From gcs.study.spec.load_study.
    out_dir
        The study directory: new, empty, or this study's (an earlier, perhaps interrupted, attempt).
    executor
        From gcs.study.executors.open_executor (or a SerialExecutor).
    progress
        Show a progress bar on progress_stream (default stderr).
    on_task_written
        Called with each task's result and its batch file once that is written (the tests interrupt here).
    report
        Write the report (table6.md, plots) by gcs.study.report; one that cannot be made is said in report_note.

    Returns
    -------
    StudyOutcome
        What ran, what was found done, and the results (also in out_dir/results.csv and summary.json).

    Raises
    ------
    StudyDirectoryError
        out_dir holds another spec's study, or is not a study directory.
    """
    started = time.perf_counter()
    store = open_store(study, out_dir)
    done = {key: row for key, row in store.read_rows().items() if row.error_kind != "task"}
    remaining = [run for run in study.runs() if run.key not in done]
    bar = _Progress(len(remaining), study.name, progress, progress_stream or sys.stderr)
    try:
        counts = _run_remaining(study, remaining, done, store, executor, bar, on_task_written)
    finally:
        bar.close()
    rows = store.read_rows()
    results = write_results(study, rows, out_dir)
    return StudyOutcome(
        out_dir=out_dir,
        runs_total=study.run_count,
        runs_already_done=len(done),
        runs_computed=len(remaining),
        tasks_run=counts.tasks_run,
        tasks_failed=counts.tasks_failed,
        time_limited_runs=sum(row.time_limited for row in rows.values()),
        elapsed_s=time.perf_counter() - started,
        results=results,
        report_note=write_study_report(out_dir) if report else "no report: not asked for",
    )


@dataclass(frozen=True, slots=True)
class _Counts:
    tasks_run: int
    tasks_failed: int


def _run_remaining(
    study: Study,
    remaining: list[Run],
    done: dict[RunKey, RunRow],
    store: BatchStore,
    executor: TaskExecutor,
    bar: _Progress,
    on_task_written: Callable[[TaskResult, Path], None] | None,
) -> _Counts:
    """Pilots first for groups of unknown cost; each group's other runs batched as soon as its cost is known."""
    groups = cost_groups(remaining, _known_costs_s(done.values()))
    waiting_for_pilot: dict[str, tuple[Run, ...]] = {}  # pilot task id -> the rest of its group

    def submit_batches(runs: tuple[Run, ...], cost_s: float) -> None:
        for task in batch(runs, cost_s, study.batch_target_s):
            executor.submit(task)
            bar.task_submitted()

    for group in groups:
        if group.cost_s is not None:
            submit_batches(group.runs, group.cost_s)
        else:
            pilot = make_task(group.runs[:1])
            waiting_for_pilot[pilot.task_id] = group.runs[1:]
            executor.submit(pilot)
            bar.task_submitted()

    tasks_run = tasks_failed = 0
    for finished in executor.finished():
        result = _result_of(finished)
        tasks_run += 1
        tasks_failed += finished.failure is not None
        path = store.write(result.task_id, result.rows)
        bar.task_done(len(result.rows))
        rest = waiting_for_pilot.pop(result.task_id, ())
        if rest:
            # A failed pilot still says the group costs at least that; a lost one says nothing: 1 s.
            submit_batches(rest, result.rows[0].wall_s or 1.0)
        if on_task_written is not None:
            on_task_written(result, path)
    return _Counts(tasks_run, tasks_failed)


def _result_of(finished: Finished) -> TaskResult:
    return finished.result if finished.result is not None else failure_result(finished)


def _known_costs_s(rows: Iterable[RunRow]) -> dict[tuple[str, str], float]:
    """Mean wall time per (family, method) of the rows already done (an earlier attempt's)."""
    totals: dict[tuple[str, str], list[float]] = {}
    for row in rows:
        family = row.scenario.split("#", 1)[0]
        totals.setdefault((family, row.method), []).append(row.wall_s)
    return {group: sum(walls) / len(walls) for group, walls in totals.items()}


def write_study_report(out_dir: Path) -> str:
    """table6.md and the plots (gcs.study.report); a report that cannot be made is said, and the results stay."""
    try:
        write_report(out_dir)
    except StudyReportError as error:
        return f"no report: {error} (results.csv and summary.json are written)"
    return f"report: {out_dir / 'table6.md'} and {out_dir / 'plots'}"
