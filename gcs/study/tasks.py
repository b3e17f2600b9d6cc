"""A task: some runs of a study, planned one after the other where the task runs (a Dask worker, or here).

run_task is a pure function of its task: the rows depend on the runs alone (and, for a run that
solver.time_limit_s cut short, on the machine's speed, which the row's `time_limited` says). It never raises
for a run: a run that raises becomes an error row, so no row is ever lost.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from gcs.plan_scenario import plan_scenario
from gcs.schemas import ScenarioModel
from gcs.study.rows import RunRow
from gcs.study.spec import Run


@dataclass(frozen=True, slots=True)
class StudyTask:
    task_id: str  # gcs.study.batching.task_id: a digest of its run keys, so the same runs, the same id
    runs: tuple[Run, ...]


@dataclass(frozen=True, slots=True)
class TaskResult:
    task_id: str
    rows: tuple[RunRow, ...]


def run_task(task: StudyTask) -> TaskResult:
    """Plan every run of a task.

    Parameters
    ----------
    task
        The runs (gcs.study.batching makes tasks).

    Returns
    -------
    TaskResult
        One row per run, in the task's order; a run that raised is an error row (status "error").

    Examples
    --------
    >>> from gcs.schemas import SolverModel
    >>> from gcs.study.scenarios import GeneratedInstance
    >>> from gcs.study.spec import Method, Run
    >>> run = Run(GeneratedInstance("gen5#0", "gen5", 5, 0), Method("auto", SolverModel()), seed=3)
    >>> [(row.scenario, row.seed, row.status) for row in run_task(StudyTask("t", (run,))).rows]
    [('gen5#0', 3, 'optimal')]
    """
    # A task holds runs of the same instances (gcs.study.batching keeps a group's runs together): build each
    # instance once per task.
    scenarios: dict[str, ScenarioModel] = {}
    return TaskResult(task.task_id, tuple(_run_one(run, scenarios) for run in task.runs))


def _run_one(run: Run, scenarios: dict[str, ScenarioModel]) -> RunRow:
    started = time.perf_counter()
    try:
        scenario = scenarios.get(run.instance.name)
        if scenario is None:
            scenario = scenarios[run.instance.name] = run.instance.build()
        plan = plan_scenario(scenario.model_copy(update={"solver": run.solver()}), run.instance.name)
    except Exception as error:  # any failure of one run is its row's, and the next run goes on
        return RunRow.error_row(run, f"{type(error).__name__}: {error}", "run", time.perf_counter() - started)
    return RunRow(
        scenario=run.instance.name,
        method=run.method.name,
        seed=run.seed,
        uav_count=plan.uav_count,
        objective=plan.objective,
        recovered=plan.recovered,
        completion_time_s=plan.completion_time_s,
        status=plan.solver.status,
        upper_bound=plan.solver.upper_bound,
        runtime_s=plan.solver.runtime_s,
        wall_s=time.perf_counter() - started,
        time_limited=plan.solver.time_limited,
    )


def task_failure_rows(task: StudyTask, message: str) -> tuple[RunRow, ...]:
    """Error rows for a task the cluster could not run (its worker died more often than Dask allows)."""
    return tuple(RunRow.error_row(run, message, "task", 0.0) for run in task.runs)
