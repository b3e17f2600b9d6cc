"""Running the planner off the event loop: in a process pool by default (a thread pool on request).

Planning can take seconds (the GA at N = 30); in a worker process it never holds the service's GIL, so
telemetry keeps flowing and other requests are answered meanwhile. Workers exchange plain JSON-ready
dicts and a small outcome value, so nothing that might not pickle (planner exceptions) crosses over.

Limits: the API caps the solver settings (SOLVER_LIMITS: generations <= 20000, population <= 2000; 422
beyond), and a plan computation gets RECOVERY_PLAN_TIMEOUT_S (default 120 s; 504 beyond). A timed-out
plan's worker cannot be interrupted, so the process pool is replaced and its workers stopped: plans running
in that pool at that moment fail with a 503 and can be retried. A pool whose worker died (BrokenProcessPool)
is replaced the same way, and that request gets a 503; later plans use the new pool.
"""

from __future__ import annotations

import asyncio
import logging
import multiprocessing
from collections.abc import Callable
from concurrent.futures import Executor, ProcessPoolExecutor, ThreadPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass

from gcs.convert import plan_to_model
from gcs.scenario_io import FieldIssue, ScenarioError, parse_scenario, problem_error_issue, to_problem
from gcs.schemas import PlanModel, ScenarioModel, SolverModel
from planner.errors import PlannerError, ProblemError
from planner.limits import PlannerLimits
from planner.solve import plan_recovery

log = logging.getLogger(__name__)

# Solver settings beyond these would tie a worker up for hours (the GA's cost grows with their product).
SOLVER_LIMITS = {"generations": 20_000, "population": 2_000}

class PlanningError(ValueError):
    """The scenario cannot be planned (a value the planner rejects, or a deliberate refusal): 422."""

    def __init__(self, message: str, issues: tuple[FieldIssue, ...] = ()):
        super().__init__(message)
        self.issues = issues


class PlanTimeoutError(RuntimeError):
    """The plan took longer than RECOVERY_PLAN_TIMEOUT_S: 504."""


class PlannerUnavailableError(RuntimeError):
    """The planner workers broke (a worker died, or was stopped after a timeout); retry: 503."""


def check_solver_limits(solver: SolverModel) -> None:
    """PlanningError (422, naming the field) for solver settings beyond SOLVER_LIMITS."""
    issues = tuple(FieldIssue(f"solver.{name}", f"must be at most {limit}, got {getattr(solver, name)}")
                   for name, limit in SOLVER_LIMITS.items() if getattr(solver, name) > limit)
    if issues:
        raise PlanningError("solver settings beyond the service's limits", issues)


@dataclass(frozen=True)
class PlanningOutcome:
    plan: dict | None
    error: str = ""
    issues: tuple[tuple[str, str], ...] = ()  # (field, message)


def plan_document(scenario_document: dict, limits: PlannerLimits | None = None) -> PlanningOutcome:
    """Worker entry point: a scenario (as JSON data) -> the plan (as JSON data) or why not. A problem beyond
    `limits` is refused before anything is allocated (422, naming the fields)."""
    try:
        scenario = parse_scenario(scenario_document)
        plan = plan_recovery(to_problem(scenario, limits=limits))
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
    def __init__(self, executor_kind: str = "process", workers: int = 2, timeout_s: float = 120.0,
                 work: Callable[[dict, PlannerLimits], PlanningOutcome] | None = None,
                 limits: PlannerLimits | None = None):
        self._executor_kind = executor_kind
        self._workers = workers
        self._timeout_s = timeout_s
        self._limits = limits or PlannerLimits()
        # The worker entry point; tests pass another importable function.
        self._work = work or plan_document
        self._executor = self._new_executor()

    def _new_executor(self) -> Executor:
        if self._executor_kind != "process":
            return ThreadPoolExecutor(self._workers, thread_name_prefix="planner")
        # spawn, not fork: the service has MAVLink reader threads, which must not be forked mid-lock.
        executor = ProcessPoolExecutor(self._workers, mp_context=multiprocessing.get_context("spawn"))
        # Start the workers now (in the background), so the first plan does not pay for their start-up out
        # of its lead time.
        for _ in range(self._workers):
            executor.submit(_warm_up)
        return executor

    def _replace_executor(self, broken: Executor) -> None:
        """A new pool for later plans, once per broken pool; the old one's workers are stopped."""
        if self._executor is not broken:
            return  # another request has replaced it already
        self._executor = self._new_executor()
        # A running task cannot be cancelled: stop the workers (processes this service started) so a
        # runaway plan does not keep a CPU. Threads cannot be stopped; they finish on their own.
        for process in list(getattr(broken, "_processes", {}).values()):
            process.terminate()
        broken.shutdown(wait=False, cancel_futures=True)

    async def plan(self, scenario: ScenarioModel) -> PlanModel:
        loop = asyncio.get_running_loop()
        executor = self._executor
        try:
            outcome = await asyncio.wait_for(
                loop.run_in_executor(executor, self._work, scenario.model_dump(mode="json"), self._limits),
                self._timeout_s)
        except TimeoutError:
            log.warning("a plan took longer than %g s: its worker pool is replaced", self._timeout_s)
            self._replace_executor(executor)
            raise PlanTimeoutError(f"planning took longer than {self._timeout_s:g} s (RECOVERY_PLAN_TIMEOUT_S) "
                                   "and was stopped: lower solver.generations or solver.population, or "
                                   "plan fewer UAVs") from None
        except BrokenProcessPool as error:
            log.error("the planner pool broke (%s): replacing it", error)
            self._replace_executor(executor)
            raise PlannerUnavailableError("the planner workers stopped (a worker died or was stopped after "
                                          "another plan's timeout); they have been restarted: retry the "
                                          "request") from error
        if outcome.plan is None:
            issues = tuple(FieldIssue(field, message) for field, message in outcome.issues)
            raise PlanningError(outcome.error, issues)
        return PlanModel.model_validate(outcome.plan)

    def close(self) -> None:
        self._executor.shutdown(wait=True, cancel_futures=True)
