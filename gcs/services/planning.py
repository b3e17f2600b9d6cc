"""Running the planner off the event loop: in a process pool by default (a thread pool, or a Dask cluster:
gcs.services.dask_planning, on request).

Planning can take seconds (the GA at N = 30); in a worker process it never holds the service's GIL, so
telemetry keeps flowing and other requests are answered meanwhile. Workers exchange plain JSON-ready
dicts and a small outcome value, so nothing that might not pickle (planner exceptions) crosses over.

Limits: the API caps the solver settings (RECOVERY_MAX_GENERATIONS, RECOVERY_MAX_POPULATION, default
SOLVER_LIMITS; solver.time_limit_s at most RECOVERY_PLAN_TIMEOUT_S; 422 beyond), and a plan computation
gets RECOVERY_PLAN_TIMEOUT_S (default 120 s; 504 beyond). A timed-out plan's worker cannot be interrupted,
so the process pool is replaced and its workers stopped: plans running in that pool at that moment fail
with a 503 and can be retried. A pool whose worker died (BrokenProcessPool) is replaced the same way, and
that request gets a 503; later plans use the new pool.

Each worker process (worker_initializer) also:
- has its own address-space limit, RLIMIT_AS = RECOVERY_PLANNER_MEMORY_MB, so a plan that would need more
  fails alone with a MemoryError inside that worker (reported as a 422, the worker lives on and gives the
  memory back) instead of pushing the machine into swap or the OOM killer;
- ends with the service: on Linux the kernel sends it SIGKILL when the service dies (PR_SET_PDEATHSIG,
  even on kill -9), and a watchdog thread exits it when its parent is gone, for platforms without prctl.
  With the workers gone the multiprocessing resource tracker, whose pipe they held, ends as well.
"""

from __future__ import annotations

import asyncio
import contextlib
import ctypes
import gc
import logging
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from concurrent.futures import Executor, ProcessPoolExecutor, ThreadPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import TYPE_CHECKING

from gcs.errors import ServiceError
from gcs.plan_scenario import plan_scenario
from gcs.scenario_io import FieldIssue, InvalidScenarioError, parse_scenario, problem_error_issue
from gcs.schemas import JsonObject, PlanModel, ScenarioModel, SolverModel
from planner.errors import PlannerError, ProblemError
from planner.limits import PlannerLimits

if TYPE_CHECKING:
    from gcs.services.dask_planning import DaskPlanner

log = logging.getLogger(__name__)

# Solver settings beyond these would tie a worker up for hours (the GA's cost grows with their product).
SOLVER_LIMITS: dict[str, float] = {"generations": 20_000, "population": 2_000}
# How often a worker's watchdog looks for its parent.
PARENT_CHECK_PERIOD_S = 0.5
_PR_SET_PDEATHSIG = 1


class PlanningError(ServiceError, ValueError):
    """The scenario cannot be planned (a value the planner rejects, or a deliberate refusal): 422.

    Its REST message lists every issue after the summary; the detail gives each issue's field."""

    http_status = 422

    def __init__(self, message: str, issues: tuple[FieldIssue, ...] = ()):
        super().__init__(message)
        self.issues = issues

    def message(self) -> str:
        return str(self) + (": " + "; ".join(str(issue) for issue in self.issues) if self.issues else "")

    def detail(self) -> object:
        if not self.issues:
            return [{"field": "", "message": self.message()}]
        return [{"field": issue.field, "message": issue.message} for issue in self.issues]


class PlanTimeoutError(ServiceError, RuntimeError):
    """The plan took longer than RECOVERY_PLAN_TIMEOUT_S: 504."""

    http_status = 504


def plan_timeout_error(timeout_s: float) -> PlanTimeoutError:
    """The answer to a plan that ran past RECOVERY_PLAN_TIMEOUT_S, the same whichever executor ran it."""
    return PlanTimeoutError(
        f"planning took longer than {timeout_s:g} s (RECOVERY_PLAN_TIMEOUT_S) "
        "and was stopped: lower solver.generations or solver.population, or "
        "plan fewer UAVs"
    )


class PlannerUnavailableError(ServiceError, RuntimeError):
    """The planner workers broke (a worker died, or was stopped after a timeout), or the Dask cluster cannot be
    reached; retry: 503."""

    http_status = 503


def check_solver_limits(solver: SolverModel, limits: dict[str, float] | None = None) -> None:
    """PlanningError (422, naming the field) for solver settings beyond `limits` (field name -> largest value;
    default SOLVER_LIMITS)."""
    limits = limits or SOLVER_LIMITS
    issues = tuple(
        FieldIssue(f"solver.{name}", f"must be at most {limit}, got {getattr(solver, name)}")
        for name, limit in limits.items()
        if getattr(solver, name) > limit
    )
    if issues:
        raise PlanningError("solver settings beyond the service's limits", issues)


@dataclass(frozen=True)
class PlanningOutcome:
    plan: JsonObject | None
    error: str = ""
    issues: tuple[tuple[str, str], ...] = ()  # (field, message)


OUT_OF_MEMORY_MESSAGE = (
    "the plan needed more memory than a planner process may use (RECOVERY_PLANNER_MEMORY_MB); "
    "plan fewer UAVs, a shorter route or a coarser recovery.sample_spacing_m"
)


def plan_document(scenario_document: JsonObject, limits: PlannerLimits | None = None) -> PlanningOutcome:
    """Worker entry point: a scenario (as JSON data) -> the plan (as JSON data) or why not. A problem beyond
    `limits` is refused before anything is allocated (422, naming the fields). A scenario with `mothers` is
    planned for all of them (planner.fleet_solve)."""

    def compute() -> JsonObject:
        return plan_scenario(parse_scenario(scenario_document), limits=limits).model_dump(mode="json")

    return planning_outcome(compute)


def planning_outcome(compute: Callable[[], JsonObject]) -> PlanningOutcome:
    """compute()'s plan, or what went wrong as a PlanningOutcome: the one place where errors inside a worker
    (a bad scenario, a refusal, the worker's memory limit) become answers."""
    try:
        return PlanningOutcome(compute())
    except InvalidScenarioError as error:
        return PlanningOutcome(None, "invalid scenario", tuple((i.field, i.message) for i in error.issues))
    except ProblemError as error:
        issue = problem_error_issue(error)
        return PlanningOutcome(None, "invalid scenario", ((issue.field, issue.message),))
    except PlannerError as error:
        return PlanningOutcome(None, f"cannot plan: {error}")
    except MemoryError:
        pass  # the worker's RLIMIT_AS was reached: answered below, once the exception is gone
    # Out of the except block the traceback is released, and with it every array the failed plan's frames
    # held, so the memory goes back before the next plan instead of staying with this worker.
    _give_memory_back()
    return PlanningOutcome(None, "cannot plan", (("", OUT_OF_MEMORY_MESSAGE),))


def _give_memory_back() -> None:
    gc.collect()
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL("libc.so.6").malloc_trim(0)  # glibc keeps freed heap pages otherwise


def _warm_up() -> None:
    """Runs in each new worker: importing the planner there now saves it from the first live plan."""


def _exit_when_orphaned(parent_pid: int, period_s: float) -> None:
    while True:
        if os.getppid() != parent_pid:
            os._exit(1)  # the service is gone: nobody will read this worker's result
        time.sleep(period_s)


def limit_address_space(limit_bytes: int) -> tuple[int, int]:
    """Lower this process's RLIMIT_AS soft limit to `limit_bytes` (at most its hard limit); returns the
    (soft, hard) limits it had before."""
    import resource  # POSIX only, so imported where it is used

    before = resource.getrlimit(resource.RLIMIT_AS)
    hard = before[1]
    limit = limit_bytes if hard == resource.RLIM_INFINITY else min(limit_bytes, hard)
    resource.setrlimit(resource.RLIMIT_AS, (limit, hard))
    return before


def worker_initializer(memory_limit_bytes: int | None, parent_pid: int) -> None:
    """Runs first in each planner process: its memory limit, and ending with the service."""
    if memory_limit_bytes:
        limit_address_space(memory_limit_bytes)
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            # SIGKILL from the kernel when the thread that started this process ends; the pool starts its
            # workers from the event loop's thread, which lives as long as the service.
            ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent_pid:
        os._exit(1)  # the service died before the death signal was armed
    threading.Thread(
        target=_exit_when_orphaned, args=(parent_pid, PARENT_CHECK_PERIOD_S), name="parent-watchdog", daemon=True
    ).start()


def memory_limit_of_this_process() -> int | None:
    """The RLIMIT_AS soft limit in bytes (None: unlimited); a worker entry point for tests."""
    import resource

    soft, _hard = resource.getrlimit(resource.RLIMIT_AS)
    return None if soft == resource.RLIM_INFINITY else soft


class PlanningService:
    def __init__(
        self,
        executor_kind: str = "process",
        workers: int = 2,
        timeout_s: float = 120.0,
        work: Callable[[JsonObject, PlannerLimits], PlanningOutcome] | None = None,
        limits: PlannerLimits | None = None,
        memory_limit_mb: int = 0,
        dask_scheduler: str = "",
    ):
        self._executor_kind = executor_kind
        self._workers = workers
        self._timeout_s = timeout_s
        self._limits = limits or PlannerLimits()
        # Only worker processes can have a memory limit of their own: a thread shares the service's.
        self._memory_limit_bytes = memory_limit_mb * 2**20 if memory_limit_mb else None
        # The worker entry point; tests pass another importable function.
        self._work = work or plan_document
        # RECOVERY_PLANNING_EXECUTOR=dask: plans go to the cluster of `dask_scheduler` instead of a local pool.
        self._dask: DaskPlanner | None = None
        self._executor: Executor | None = None
        if executor_kind == "dask":
            from gcs.services.dask_planning import DaskPlanner  # imports distributed: only when it is used

            self._dask = DaskPlanner(dask_scheduler, timeout_s, self._memory_limit_bytes)
        else:
            self._executor = self._new_executor()

    def _new_executor(self) -> Executor:
        if self._executor_kind != "process":
            return ThreadPoolExecutor(self._workers, thread_name_prefix="planner")
        # spawn, not fork: the service has MAVLink reader threads, which must not be forked mid-lock.
        executor = ProcessPoolExecutor(
            self._workers,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=worker_initializer,
            initargs=(self._memory_limit_bytes, os.getpid()),
        )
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

    async def start(self) -> None:
        """Connect to the Dask scheduler (RECOVERY_PLANNING_EXECUTOR=dask), so that a service whose cluster
        cannot be reached does not start; the pools need nothing here (their workers start in the background)."""
        if self._dask is not None:
            await self._dask.start()

    async def plan(self, scenario: ScenarioModel) -> PlanModel:
        document = scenario.model_dump(mode="json")
        if self._dask is not None:
            outcome = await self._dask.run(self._work, document, self._limits)
        else:
            outcome = await self._run_in_pool(document)
        if outcome.plan is None:
            issues = tuple(FieldIssue(field, message) for field, message in outcome.issues)
            raise PlanningError(outcome.error, issues)
        return PlanModel.model_validate(outcome.plan)

    async def _run_in_pool(self, document: JsonObject) -> PlanningOutcome:
        loop = asyncio.get_running_loop()
        executor = self._executor
        assert executor is not None  # every kind but dask has a pool
        try:
            outcome: PlanningOutcome = await asyncio.wait_for(
                loop.run_in_executor(executor, self._work, document, self._limits), self._timeout_s
            )
        except TimeoutError:
            log.warning("a plan took longer than %g s: its worker pool is replaced", self._timeout_s)
            self._replace_executor(executor)
            raise plan_timeout_error(self._timeout_s) from None
        except BrokenProcessPool as error:
            log.error("the planner pool broke (%s): replacing it", error)
            self._replace_executor(executor)
            raise PlannerUnavailableError(
                "the planner workers stopped (a worker died or was stopped after "
                "another plan's timeout); they have been restarted: retry the "
                "request"
            ) from error
        return outcome

    async def aclose(self) -> None:
        """close(), and for a Dask cluster the service's connection to it (the cluster and its workers are not
        the service's to stop)."""
        if self._dask is not None:
            await self._dask.close()
        self.close()

    def close(self) -> None:
        """Stop the pool without waiting for a plan still running (its request is answered 503 as the service
        goes): a long plan must not keep the service from ending."""
        if self._executor is None:
            return  # a Dask cluster's connection is closed by aclose
        processes = list((getattr(self._executor, "_processes", None) or {}).values())
        self._executor.shutdown(wait=False, cancel_futures=True)
        for process in processes:
            process.terminate()
        for process in processes:
            process.join(timeout=5.0)
