"""Uploading a plan's missions to its UAVs, with progress while it runs and the results persisted.

One upload at a time per plan, and one transfer at a time per vehicle: a second upload that touches any
UAV system id with a transfer in progress (of any plan) is refused, naming them, so two plans' missions can
never interleave on a vehicle. Missions are built off the event loop (MissionBuilder), sizes checked first.
The transfer itself (one thread per vehicle) runs in a worker thread; progress lands in an in-memory record
that GET /plans/{id}/upload reads.

Persistence, so that a crash loses nothing: the upload is recorded as `running` in the store before its
first MAVLink byte (if the store refuses, nothing is sent: 503), its progress is written at most once a
second while it runs, and the final record replaces it. A record still `running` when the service starts
was cut short by a crash or a kill: recover_interrupted() marks it `interrupted`, each vehicle keeping the
step it had reached. Shutdown (close) waits a bounded time for running uploads, and records the ones still
running as failed, before the links are closed.
"""

from __future__ import annotations

import asyncio
import logging
import threading
import time
from collections.abc import Iterable
from typing import ClassVar

import anyio.to_thread

from gcs.api.models import PlanRecord, UploadRecord, UploadRequest, VehicleUploadStatus
from gcs.errors import ServiceError
from gcs.services.events import EventLog
from gcs.services.fleet_link import LinkUnavailableError, VehicleLink
from gcs.services.missions import (
    BuiltMission,
    MissionBuilder,
    MissionEncodingError,
    MissionSettings,
    system_id_of,
    uav_plan,
)
from gcs.store import Store, StoreError
from links.mission_items import MissionItem
from links.mission_upload import UploadOptions, UploadStep, VehicleProgress, VehicleUploadResult

log = logging.getLogger(__name__)

DEFAULT_SHUTDOWN_TIMEOUT_S = 10.0
SHUTDOWN_REASON = "the service shut down before this vehicle's upload finished"
INTERRUPTED_REASON = (
    "the service stopped (a crash or a kill) while this vehicle's upload ran: what the vehicle "
    "holds is unknown; upload the plan again"
)
# Progress is written to the store at most this often while an upload runs.
PROGRESS_SAVE_PERIOD_S = 1.0


class UploadConflictError(ServiceError, RuntimeError):
    """An upload of this plan, or to one of its vehicles, is already running."""

    http_status: ClassVar[int] = 409


class PlanExpiredError(ServiceError, RuntimeError):
    """A live plan uploaded after its epoch, without allow_late: its paths start from where the UAVs were
    predicted to be at the epoch, which they have flown past: 409, saying how late."""

    http_status: ClassVar[int] = 409

    def __init__(self, plan_id: str, late_s: float):
        super().__init__(
            f"plan {plan_id} is {late_s:.1f} s past its epoch (vehicle time): its UAVs have flown past its start "
            "poses; plan again from live telemetry, or upload with allow_late: true"
        )
        self.late_s = late_s

    def detail(self) -> object:
        return {"kind": self.kind, "late_s": round(self.late_s, 3)}


def upload_options(request: UploadRequest) -> UploadOptions:
    """How the request's missions are sent: started or not (links picks the first item after a leading home
    item), and verified as encoded (the home placeholder, the loiter radius step)."""
    return UploadOptions.starting(
        request.start, leading_home_item=request.leading_home_item, loiter_radius_step_m=request.loiter_radius_step_m
    )


class UploadService:
    def __init__(
        self,
        link: VehicleLink,
        store: Store,
        default_altitude_m: float,
        shutdown_timeout_s: float = DEFAULT_SHUTDOWN_TIMEOUT_S,
        builder: MissionBuilder | None = None,
        events: EventLog | None = None,
    ):
        self._link = link
        self._store = store
        self._events = events
        # The plan whose missions were last started on its UAVs: the one the execution monitor watches.
        self._active_plan_id: str | None = None
        self._active_request: UploadRequest | None = None  # how it was uploaded: a replan is uploaded alike
        self._builder = builder or MissionBuilder()
        self._default_altitude_m = default_altitude_m
        self._shutdown_timeout_s = shutdown_timeout_s
        self._lock = threading.Lock()
        self._running: dict[str, UploadRecord] = {}
        # UAV system id -> the plan whose transfer to it is in progress.
        self._busy_systems: dict[int, str] = {}
        # Final records the store could not take (kept so GET still answers until a restart).
        self._unsaved: dict[str, UploadRecord] = {}
        self._tasks: dict[asyncio.Task[UploadRecord], str] = {}
        self._writers: dict[str, _ProgressWriter] = {}
        self._closing = False

    async def missions_for(self, record: PlanRecord, request: UploadRequest) -> dict[int, BuiltMission]:
        """Built missions per system id, off the event loop. MissionBuildError (404) for a UAV without a path,
        MissionTooLargeError (422) for an oversized mission, MissionBuildTimeoutError (504)."""
        plan = record.plan
        uav_ids = request.uav_ids if request.uav_ids is not None else [u.id for u in plan.uavs if u.recovered]
        altitude_m = request.altitude_m if request.altitude_m is not None else self._default_altitude_m
        settings = MissionSettings(
            profile=request.profile,
            altitude_m=altitude_m,
            leading_home_item=request.leading_home_item,
            chord_tolerance_m=request.chord_tolerance_m,
            loiter_radius_step_m=request.loiter_radius_step_m,
            speed_type=request.speed_type,
        )
        # A UAV id doubles as its system id when none is given, and ids go far beyond MAVLink's one byte.
        unaddressable = [uav_id for uav_id in uav_ids if not 1 <= system_id_of(uav_plan(plan, uav_id)) <= 255]
        if unaddressable:
            raise MissionEncodingError(
                f"no MAVLink system id (1 to 255) for UAV ids {', '.join(map(str, unaddressable))}: a UAV id is "
                "its system id unless uavs[i].system_id is given, so give those UAVs one in the scenario"
            )
        built = await self._builder.build(plan, uav_ids, settings)
        return {mission.system_id: mission for mission in built}

    def recover_interrupted(self) -> list[str]:
        """Mark uploads a crash left `running` as `interrupted` (call once at start-up); their plan ids."""
        recovered = []
        for document in self._store.uploads_in_state("running"):
            record = UploadRecord.model_validate(document)
            vehicles = [
                v.model_copy(update=dict(ok=False, reason=INTERRUPTED_REASON)) if v.ok is None else v
                for v in record.vehicles
            ]
            interrupted = record.model_copy(update=dict(state="interrupted", vehicles=vehicles))
            self._store.save_upload(record.plan_id, time.time(), interrupted.model_dump(mode="json"))
            log.warning("plan %s: its upload was cut short by a crash or kill; recorded as interrupted", record.plan_id)
            recovered.append(record.plan_id)
        return recovered

    async def start(self, record: PlanRecord, request: UploadRequest) -> UploadRecord:
        self._link.require_connection()  # fail at once (LinkUnavailableError) rather than per vehicle
        missions = await self.missions_for(record, request)
        if not request.allow_late:
            self._refuse_if_expired(record, missions)
        initial = UploadRecord(
            plan_id=record.id,
            state="running",
            profile=request.profile,
            start=request.start,
            started_utc_s=time.time(),
            vehicles=[
                VehicleUploadStatus(
                    uav_id=missions[sid].uav_id,
                    system_id=sid,
                    step=UploadStep.WAITING,
                    items_total=len(missions[sid].items),
                )
                for sid in sorted(missions)
            ],
        )
        with self._lock:
            self._claim(record.id, missions)
            self._running[record.id] = initial
            self._unsaved.pop(record.id, None)
        self._writers[record.id] = _ProgressWriter(self._store, record.id)
        try:
            # Recorded before the first MAVLink byte: a crash from here on leaves a record to mark interrupted.
            await anyio.to_thread.run_sync(
                self._store.save_upload, record.id, time.time(), initial.model_dump(mode="json")
            )
        except StoreError as error:
            self._release(record.id, missions)
            self._writers.pop(record.id, None)
            raise StoreError(f"the upload was not started, because its record could not be stored: {error}") from error
        task = asyncio.create_task(self._run(record, request, {sid: m.items for sid, m in missions.items()}))
        self._tasks[task] = record.id
        task.add_done_callback(lambda done: self._tasks.pop(done, None))
        if request.wait:
            return await asyncio.shield(task)
        return initial

    def _refuse_if_expired(self, record: PlanRecord, system_ids: Iterable[int]) -> None:
        """PlanExpiredError when the vehicles' clocks (the newest of them) are past a live plan's epoch. A plan
        from a scenario has no epoch; vehicles whose clock is unknown cannot say, and do not refuse."""
        if record.epoch_utc_s is None:
            return
        clocks = [self._link.recorder.vehicle_now_utc_s(sid) for sid in system_ids]
        known = [clock for clock in clocks if clock is not None]
        if known and max(known) > record.epoch_utc_s:
            raise PlanExpiredError(record.id, max(known) - record.epoch_utc_s)

    def _claim(self, plan_id: str, missions: Iterable[int]) -> None:
        """Reserve the plan and its vehicles, or raise UploadConflictError (call with the lock held)."""
        if self._closing:
            raise LinkUnavailableError("the service is shutting down: no new uploads")
        if plan_id in self._running:
            raise UploadConflictError(
                f"an upload of plan {plan_id} is already running: see GET /plans/{plan_id}/upload"
            )
        busy = sorted(sid for sid in missions if sid in self._busy_systems)
        if busy:
            holders = sorted({self._busy_systems[sid] for sid in busy})
            raise UploadConflictError(
                f"UAV system ids {', '.join(map(str, busy))} have a mission transfer in progress (plan "
                f"{', '.join(holders)}): wait for it to finish (GET /plans/{holders[0]}/upload)"
            )
        for sid in missions:
            self._busy_systems[sid] = plan_id

    def _release(self, plan_id: str, missions: Iterable[int]) -> None:
        with self._lock:
            self._running.pop(plan_id, None)
            for sid in missions:
                if self._busy_systems.get(sid) == plan_id:
                    del self._busy_systems[sid]

    async def _run(
        self, record: PlanRecord, request: UploadRequest, missions: dict[int, tuple[MissionItem, ...]]
    ) -> UploadRecord:
        writer = self._writers[record.id]

        def on_progress(progress: dict[int, VehicleProgress]) -> None:
            # Called on the link's progress thread, never the event loop: writing to the store here is fine.
            with self._lock:
                current = self._running.get(record.id)
                if current is None:
                    return
                vehicles = [
                    v.model_copy(
                        update=dict(
                            step=progress[v.system_id].step,
                            items_done=progress[v.system_id].items_done,
                            attempts=progress[v.system_id].attempt,
                        )
                    )
                    if v.system_id in progress
                    else v
                    for v in current.vehicles
                ]
                current = current.model_copy(update={"vehicles": vehicles})
                self._running[record.id] = current
            writer.save_progress(current)

        try:
            finished_utc_s: dict[int, float | None] = {}
            try:
                results = await anyio.to_thread.run_sync(
                    self._link.upload, missions, upload_options(request), on_progress
                )
                # The vehicles' clocks as their uploads end: whether each finished after the plan's epoch.
                finished_utc_s = {sid: self._link.recorder.vehicle_now_utc_s(sid) for sid in results}
            except Exception as error:  # the link failed as a whole: every vehicle fails with its reason
                log.exception("plan %s: the upload failed as a whole", record.id)
                results = {
                    sid: _failed(sid, len(items), f"{type(error).__name__}: {error}") for sid, items in missions.items()
                }
            final = self._final_record(record, results, finished_utc_s)
            await anyio.to_thread.run_sync(writer.finish)
            await self._persist(final)
            if request.start and final.state in ("done", "partial"):
                with self._lock:
                    self._active_plan_id = record.id
                    self._active_request = request
            if self._events is not None:
                self._events.publish(
                    "upload",
                    {
                        "plan_id": record.id,
                        "state": final.state,
                        "start": request.start,
                        "uploaded_uavs": [v.uav_id for v in final.vehicles if v.ok],
                        "failed_uavs": [v.uav_id for v in final.vehicles if not v.ok],
                    },
                )
            return final
        finally:
            self._release(record.id, missions)
            self._writers.pop(record.id, None)

    @property
    def active_upload_request(self) -> UploadRequest | None:
        with self._lock:
            return self._active_request

    @property
    def active_plan_id(self) -> str | None:
        """The plan last uploaded with start that reached its vehicles (done or partial), since the service
        started."""
        with self._lock:
            return self._active_plan_id

    async def _persist(self, final: UploadRecord) -> None:
        try:
            await anyio.to_thread.run_sync(
                self._store.save_upload, final.plan_id, time.time(), final.model_dump(mode="json")
            )
        except Exception:
            log.exception(
                "plan %s: the upload result could not be stored; it is kept in memory until a restart", final.plan_id
            )
            with self._lock:
                self._unsaved[final.plan_id] = final

    def _final_record(
        self, record: PlanRecord, results: dict[int, VehicleUploadResult], finished_utc_s: dict[int, float | None]
    ) -> UploadRecord:
        with self._lock:
            current = self._running[record.id]
        vehicles = []
        for status in current.vehicles:
            result = results.get(status.system_id) or _failed(
                status.system_id, status.items_total, "no result was reported for this vehicle"
            )
            finished_s = finished_utc_s.get(status.system_id)
            late = None
            if record.epoch_utc_s is not None and finished_s is not None:
                late = finished_s > record.epoch_utc_s
            vehicles.append(
                status.model_copy(
                    update=dict(
                        step=result.step,
                        ok=result.ok,
                        reason=result.reason,
                        attempts=result.attempts,
                        items_done=result.items if result.ok else status.items_done,
                        verified=result.verified,
                        started=result.started,
                        duration_s=result.duration_s,
                        late=late,
                    )
                )
            )
        good = sum(1 for v in vehicles if v.ok)
        state = "done" if good == len(vehicles) else ("failed" if good == 0 else "partial")
        return current.model_copy(update=dict(state=state, finished_utc_s=time.time(), vehicles=vehicles))

    async def status(self, plan_id: str) -> UploadRecord | None:
        with self._lock:
            known = self._running.get(plan_id) or self._unsaved.get(plan_id)
        if known is not None:
            return known
        document = await anyio.to_thread.run_sync(self._store.upload, plan_id)
        return None if document is None else UploadRecord.model_validate(document)

    async def close(self) -> None:
        """Refuse new uploads, wait up to the shutdown timeout for the running ones, and record any still
        running as failed (their vehicles' state is unknown) before the caller closes the links."""
        with self._lock:
            self._closing = True
        tasks = list(self._tasks)
        if not tasks:
            return
        _done, pending = await asyncio.wait(tasks, timeout=self._shutdown_timeout_s)
        for task in pending:
            plan_id = self._tasks.get(task)
            with self._lock:
                current = self._running.get(plan_id) if plan_id else None
            log.warning(
                "plan %s: upload still running after %.0f s at shutdown; recorded as failed",
                plan_id,
                self._shutdown_timeout_s,
            )
            if plan_id is not None and current is not None:
                writer = self._writers.get(plan_id)
                if writer is not None:
                    await anyio.to_thread.run_sync(writer.finish)
                await self._persist(_shut_down(current))
            task.cancel()


class _ProgressWriter:
    """Writes one running upload's progress to the store, at most once per PROGRESS_SAVE_PERIOD_S and only
    when it changed. finish() stops it: once the final record is written, no late progress write may
    replace it (progress arrives on the link's thread, the final record on the event loop's)."""

    def __init__(self, store: Store, plan_id: str):
        self._store = store
        self._plan_id = plan_id
        self._lock = threading.Lock()
        self._saved_at_s = time.monotonic()
        self._saved_steps: list[tuple[UploadStep, int, int]] | None = None
        self._finished = False

    def save_progress(self, current: UploadRecord) -> None:
        steps = [(v.step, v.items_done, v.attempts) for v in current.vehicles]
        if steps == self._saved_steps or time.monotonic() - self._saved_at_s < PROGRESS_SAVE_PERIOD_S:
            return
        with self._lock:
            if self._finished:
                return
            self._saved_at_s, self._saved_steps = time.monotonic(), steps
            try:
                self._store.save_upload(self._plan_id, time.time(), current.model_dump(mode="json"))
            except StoreError:
                log.warning(
                    "plan %s: upload progress could not be stored (the final record will be tried)",
                    self._plan_id,
                    exc_info=True,
                )

    def finish(self) -> None:
        with self._lock:
            self._finished = True


def _shut_down(current: UploadRecord) -> UploadRecord:
    """A running upload recorded as failed at shutdown. Each vehicle keeps the step it had reached, so the
    crew knows what it may hold."""
    vehicles = [v.model_copy(update=dict(ok=False, reason=SHUTDOWN_REASON)) for v in current.vehicles]
    return current.model_copy(update=dict(state="failed", finished_utc_s=time.time(), vehicles=vehicles))


def _failed(system_id: int, item_count: int, reason: str) -> VehicleUploadResult:
    """The result of a vehicle links never reported on (the link failed as a whole, or no result came)."""
    return VehicleUploadResult.failed(system_id, UploadStep.UPLOAD, reason, item_count)
