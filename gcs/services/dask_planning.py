"""Plans on a Dask cluster: RECOVERY_PLANNING_EXECUTOR=dask, RECOVERY_DASK_SCHEDULER=tcp://HOST:PORT.

The cluster runs the process pool's worker entry point (gcs.services.planning.plan_document: a scenario
document in, the plan document or why not out), so the plans are the same, bit for bit, and so are the answers:

- RECOVERY_PLAN_TIMEOUT_S: past it the service stops waiting, cancels the task and answers 504 with the pool's
  message. Unlike the pool's, a computation already running goes on: the cluster's worker is not the
  service's to stop, and a Python thread cannot be interrupted. It holds one worker thread until it ends
  (solver.time_limit_s bounds a GA run).
- RECOVERY_PLANNER_MEMORY_MB: the task lowers its worker's RLIMIT_AS to it for the computation and puts the
  worker's own limit back afterwards. A plan that needs more fails alone with a MemoryError (422), and the
  worker lives on. RLIMIT_AS covers the whole worker process, so start planner workers with one thread
  (`dask worker --nthreads 1`); with more, two plans share the limit, and one may finish its run without
  a limit after the other has put the worker's back.
- A scheduler that cannot be reached, a connection lost mid-plan, or a worker that died with the plan
  (KilledWorker) are 503s naming the scheduler. After a lost connection the client tries to reconnect for
  DASK_CONNECT_TIMEOUT_S. Once it gives up, the next plan connects anew, so plans are answered again as soon
  as the scheduler is back.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import Callable

from distributed import Client, Future, KilledWorker
from distributed.client import FutureCancelledError

from gcs.schemas import JsonObject
from gcs.services.planning import PlannerUnavailableError, PlanningOutcome, limit_address_space, plan_timeout_error
from planner.limits import PlannerLimits

log = logging.getLogger(__name__)

# How long connecting to the scheduler may take, and how long the client tries to reconnect after losing it.
DASK_CONNECT_TIMEOUT_S = 5.0
# How long cancelling a timed-out task, or closing the connection at shutdown, may take: a scheduler that is
# gone does not answer, and the service must not hang on it.
DASK_CLOSE_TIMEOUT_S = 5.0

Work = Callable[[JsonObject, PlannerLimits], PlanningOutcome]


def plan_on_worker(
    work: Work, scenario_document: JsonObject, limits: PlannerLimits, memory_limit_bytes: int | None
) -> PlanningOutcome:
    """The Dask task: work(scenario_document, limits) with the worker's RLIMIT_AS lowered to
    `memory_limit_bytes` (None: no limit) for the computation, the worker's own limit put back afterwards."""
    if not memory_limit_bytes:
        return work(scenario_document, limits)
    import resource  # POSIX only, so imported where it is used

    before = limit_address_space(memory_limit_bytes)
    applied = resource.getrlimit(resource.RLIMIT_AS)
    try:
        return work(scenario_document, limits)
    finally:
        # Another plan on this worker (one with several threads) that finished first may have put the limit back
        # already: then leave it, so that a worker is never left with a plan's limit once its plans are done.
        if resource.getrlimit(resource.RLIMIT_AS) == applied:
            resource.setrlimit(resource.RLIMIT_AS, before)


class DaskPlanner:
    """The service's connection to a Dask scheduler, and the plans it sends there.

    Parameters
    ----------
    scheduler_address
        RECOVERY_DASK_SCHEDULER, e.g. ``tcp://127.0.0.1:8786``.
    timeout_s
        RECOVERY_PLAN_TIMEOUT_S: how long a plan may take, its wait in the cluster's queue included.
    memory_limit_bytes
        RECOVERY_PLANNER_MEMORY_MB in bytes, the worker's RLIMIT_AS during a plan; None: no limit.
    connect_timeout_s
        How long connecting may take, and how long the client tries to reconnect after losing the scheduler.
    """

    def __init__(
        self,
        scheduler_address: str,
        timeout_s: float,
        memory_limit_bytes: int | None,
        connect_timeout_s: float = DASK_CONNECT_TIMEOUT_S,
    ):
        self._address = scheduler_address
        self._timeout_s = timeout_s
        self._memory_limit_bytes = memory_limit_bytes
        self._connect_timeout_s = connect_timeout_s
        self._client: Client | None = None
        # One connection attempt at a time: requests that arrive meanwhile wait for it rather than open their own.
        self._connecting = asyncio.Lock()

    async def start(self) -> None:
        """Connect now, so that a service whose scheduler cannot be reached does not start
        (PlannerUnavailableError naming RECOVERY_PLANNING_EXECUTOR and RECOVERY_DASK_SCHEDULER)."""
        await self._running_client()

    async def run(self, work: Work, scenario_document: JsonObject, limits: PlannerLimits) -> PlanningOutcome:
        """work(scenario_document, limits) on a worker of the cluster, within the timeout and the memory limit.

        Raises
        ------
        PlanTimeoutError
            The plan took longer than RECOVERY_PLAN_TIMEOUT_S (its task is cancelled).
        PlannerUnavailableError
            The scheduler cannot be reached, the connection was lost during the plan, or the worker running it
            died.
        """
        client = await self._running_client()
        future: Future[PlanningOutcome] = client.submit(
            plan_on_worker, work, scenario_document, limits, self._memory_limit_bytes, pure=False
        )
        try:
            return await asyncio.wait_for(_result_of(future), self._timeout_s)
        except TimeoutError:
            log.warning("a plan took longer than %g s on the cluster of %s: cancelled", self._timeout_s, self._address)
            await self._cancel(future)
            raise plan_timeout_error(self._timeout_s) from None
        except FutureCancelledError as error:  # the connection was lost, or the service is closing
            raise self._unavailable("the connection to it was lost during the plan") from error
        except KilledWorker as error:
            raise PlannerUnavailableError(
                f"the Dask worker running this plan died ({error}), on the cluster of {self._address} "
                "(RECOVERY_DASK_SCHEDULER): retry the request"
            ) from error

    async def close(self) -> None:
        """Close the connection (plans still waiting are answered 503); the cluster goes on."""
        client, self._client = self._client, None
        if client is not None:
            with contextlib.suppress(OSError, TimeoutError):
                await client.close(timeout=DASK_CLOSE_TIMEOUT_S)

    async def _running_client(self) -> Client:
        async with self._connecting:
            client = self._client
            if client is not None and client.status == "running":
                return client
            if client is not None and client.status == "connecting":
                raise self._unavailable("the connection to it was lost, and the service is reconnecting")
            await self.close()  # a client that gave up reconnecting: start anew
            try:
                self._client = await Client(
                    self._address, asynchronous=True, timeout=self._connect_timeout_s, set_as_default=False
                )
            except (OSError, TimeoutError) as error:
                raise self._unavailable(f"cannot connect: {error}") from error
            log.info("connected to the Dask scheduler %s", self._address)
            return self._client

    async def _cancel(self, future: Future[PlanningOutcome]) -> None:
        with contextlib.suppress(OSError, TimeoutError):
            await asyncio.wait_for(_cancelled(future), DASK_CLOSE_TIMEOUT_S)

    def _unavailable(self, what: str) -> PlannerUnavailableError:
        return PlannerUnavailableError(
            f"the Dask scheduler {self._address} (RECOVERY_DASK_SCHEDULER, with RECOVERY_PLANNING_EXECUTOR=dask) "
            f"is unavailable: {what}. Start it (`dask scheduler`, and `dask worker {self._address}`) and retry, "
            "or plan locally with RECOVERY_PLANNING_EXECUTOR=process"
        )


async def _result_of(future: Future[PlanningOutcome]) -> PlanningOutcome:
    # An asynchronous client's future is awaited for its result; the task's exception is raised here.
    outcome: PlanningOutcome = await future
    return outcome


async def _cancelled(future: Future[PlanningOutcome]) -> None:
    # With an asynchronous client, cancel() returns the coroutine that asks the scheduler.
    await future.cancel()  # type: ignore[func-returns-value]
