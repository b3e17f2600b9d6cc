"""Running the planner off the event loop: in a process pool by default (a thread pool on request).

Planning can take seconds (the GA at N = 30); in a worker process it never holds the service's GIL, so
telemetry keeps flowing and other requests are answered meanwhile. Workers exchange plain JSON-ready
dicts and a small outcome value, so nothing that might not pickle (planner exceptions) crosses over.
"""

from __future__ import annotations

import asyncio
import multiprocessing
from concurrent.futures import Executor, ProcessPoolExecutor, ThreadPoolExecutor
from dataclasses import dataclass

from gcs.convert import plan_to_model
from gcs.scenario_io import FieldIssue, ScenarioError, parse_scenario, problem_error_issue, to_problem
from gcs.schemas import PlanModel, ScenarioModel
from planner.errors import PlannerError, ProblemError
from planner.solve import plan_recovery


class PlanningError(ValueError):
    """The scenario cannot be planned (a value the planner rejects, or a deliberate refusal): 422."""

    def __init__(self, message: str, issues: tuple[FieldIssue, ...] = ()):
        super().__init__(message)
        self.issues = issues


@dataclass(frozen=True)
class PlanningOutcome:
    plan: dict | None
    error: str = ""
    issues: tuple[tuple[str, str], ...] = ()  # (field, message)


def plan_document(scenario_document: dict) -> PlanningOutcome:
    """Worker entry point: a scenario (as JSON data) -> the plan (as JSON data) or why not."""
    try:
        scenario = parse_scenario(scenario_document)
        plan = plan_recovery(to_problem(scenario))
    except ScenarioError as error:
        return PlanningOutcome(None, "invalid scenario", tuple((i.field, i.message) for i in error.issues))
    except ProblemError as error:
        issue = problem_error_issue(error)
        return PlanningOutcome(None, "invalid scenario", ((issue.field, issue.message),))
    except PlannerError as error:
        return PlanningOutcome(None, f"cannot plan: {error}")
    return PlanningOutcome(plan_to_model(plan, scenario).model_dump(mode="json"))


def _warm_up() -> None:
    """Runs in each new worker: importing the planner there now saves it from the first live plan."""


class PlanningService:
    def __init__(self, executor_kind: str = "process", workers: int = 2):
        self._executor: Executor
        if executor_kind == "process":
            # spawn, not fork: the service has MAVLink reader threads, which must not be forked mid-lock.
            self._executor = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"))
            # Start the workers now (in the background), so the first plan does not pay for their start-up
            # out of its lead time.
            for _ in range(workers):
                self._executor.submit(_warm_up)
        else:
            self._executor = ThreadPoolExecutor(workers, thread_name_prefix="planner")

    async def plan(self, scenario: ScenarioModel) -> PlanModel:
        loop = asyncio.get_running_loop()
        outcome = await loop.run_in_executor(self._executor, plan_document, scenario.model_dump(mode="json"))
        if outcome.plan is None:
            issues = tuple(FieldIssue(field, message) for field, message in outcome.issues)
            raise PlanningError(outcome.error, issues)
        return PlanModel.model_validate(outcome.plan)

    def close(self) -> None:
        self._executor.shutdown(wait=True, cancel_futures=True)
