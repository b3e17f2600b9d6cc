"""Where tasks run: here, one after the other (SerialExecutor), or on a Dask cluster (DaskExecutor), behind one
interface: submit tasks, then take their results as they finish, submitting more on the way. Both call the same
gcs.study.tasks.run_task, so a serial study and a distributed one compute the same rows.

open_executor chooses: an existing cluster (--scheduler ADDRESS), an in-process LocalCluster with one worker
process per core (or --workers N), or serial for --workers 0 or 1.
"""

from __future__ import annotations

import logging
import os
from collections import deque
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Protocol

from gcs.errors import ServiceError
from gcs.study.tasks import StudyTask, TaskResult, run_task, task_failure_rows

# Retries of a task that raised on its worker (run_task itself does not; unpickling or memory can). A worker that
# dies is Dask's own matter: the scheduler sends its tasks to another worker, up to
# distributed.scheduler.allowed-failures times (3 by default) before it gives up on a task as KilledWorker.
TASK_RETRIES = 2
# How long to wait for an existing scheduler to answer before telling the user it is not there.
CONNECT_TIMEOUT_S = 10.0
# The local cluster listens on loopback only.
LOCAL_HOST = "127.0.0.1"


class SchedulerUnreachableError(ServiceError):
    http_status = 503


@dataclass(frozen=True, slots=True)
class Finished:
    """A task's outcome: its rows, or why the cluster could not run it."""

    task: StudyTask
    result: TaskResult | None
    failure: str | None = None


class TaskExecutor(Protocol):
    workers: int  # how many tasks run at once

    def submit(self, task: StudyTask) -> None: ...

    def finished(self) -> Iterator[Finished]:
        """Tasks as they finish, including those submitted while iterating, until none is left."""
        ...


class SerialExecutor:
    """Tasks run here, in submission order."""

    workers = 1

    def __init__(self) -> None:
        self._pending: deque[StudyTask] = deque()

    def submit(self, task: StudyTask) -> None:
        self._pending.append(task)

    def finished(self) -> Iterator[Finished]:
        while self._pending:
            task = self._pending.popleft()
            yield Finished(task, run_task(task))


class DaskExecutor:
    """Tasks on a dask.distributed cluster, through its client."""

    def __init__(self, client: Any):
        from distributed import as_completed

        self._client = client
        self._tasks: dict[str, StudyTask] = {}
        self._as_completed = as_completed()
        self.workers = max(1, len(client.scheduler_info().get("workers", {})))

    def submit(self, task: StudyTask) -> None:
        key = f"study-task-{task.task_id}"
        self._tasks[key] = task
        future = self._client.submit(run_task, task, key=key, retries=TASK_RETRIES, pure=False)
        self._as_completed.add(future)

    def finished(self) -> Iterator[Finished]:
        for future in self._as_completed:
            task = self._tasks.pop(future.key)
            if future.status == "finished":
                yield Finished(task, future.result())
            else:
                # Raised more than TASK_RETRIES times, its worker died more often than Dask allows, or the
                # scheduler cancelled it (it lost its client or shut down).
                try:
                    error = future.exception()
                except Exception as cancelled:  # a cancelled future has no exception but raises one
                    error = cancelled
                yield Finished(
                    task, None, f"the cluster could not run this run's task: {type(error).__name__}: {error}"
                )
            future.release()


def default_worker_count() -> int:
    """The cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


@contextmanager
def open_executor(
    scheduler: str | None = None, workers: int | None = None, connect_timeout_s: float = CONNECT_TIMEOUT_S
) -> Iterator[TaskExecutor]:
    """The executor a study runs on, closed (cluster and client) on leaving.

    Parameters
    ----------
    scheduler
        tcp://HOST:PORT of an existing Dask scheduler; None: a LocalCluster in this process.
    workers
        Worker processes of the LocalCluster (default: one per core); 0 or 1 runs the tasks here, serially.
    connect_timeout_s
        How long to wait for the scheduler at `scheduler` to answer.

    Yields
    ------
    TaskExecutor
        A DaskExecutor on the cluster, or a SerialExecutor.

    Raises
    ------
    SchedulerUnreachableError
        No scheduler answers at `scheduler`.
    """
    if scheduler is None and workers is not None and workers <= 1:
        yield SerialExecutor()
        return
    from distributed import Client, LocalCluster

    cluster = None
    client = None
    try:
        if scheduler is not None:
            try:
                client = Client(scheduler, timeout=connect_timeout_s)
            except ValueError as error:  # distributed's address parser
                raise SchedulerUnreachableError(
                    f"--scheduler {scheduler!r} is not a scheduler address ({error}): give tcp://HOST:PORT"
                ) from None
            except (OSError, TimeoutError) as error:
                raise SchedulerUnreachableError(
                    f"no Dask scheduler answers at {scheduler} ({error}): start one with `dask scheduler`, "
                    "and workers with `dask worker tcp://HOST:8786`"
                ) from None
        else:
            cluster = LocalCluster(
                n_workers=workers or default_worker_count(),
                threads_per_worker=1,  # the planner is CPU-bound Python: one run per process at a time
                processes=True,
                host=LOCAL_HOST,
                dashboard_address=None,
                # The scheduler serves HTTP (health, metrics) even without a dashboard, by default on 8787 (taken
                # by any other cluster on the machine): a free loopback port instead.
                scheduler_kwargs={"dashboard_address": f"{LOCAL_HOST}:0"},
                silence_logs=logging.ERROR,
            )
            client = Client(cluster)
        yield DaskExecutor(client)
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()


def failure_result(finished: Finished) -> TaskResult:
    """The error rows standing for a task the cluster could not run."""
    assert finished.failure is not None
    return TaskResult(finished.task.task_id, task_failure_rows(finished.task, finished.failure))
