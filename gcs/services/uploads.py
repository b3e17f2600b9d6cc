"""Uploading a plan's missions to its UAVs, with progress while it runs and the results persisted.

One upload at a time per plan, and one transfer at a time per vehicle: a second upload that touches any
UAV system id with a transfer in progress (of any plan) is refused, naming them, so two plans' missions can
never interleave on a vehicle. The transfer itself (one thread per vehicle) runs in a worker thread;
progress lands in an in-memory record that GET /plans/{id}/upload reads, and the final record is written to
the store, so results survive a restart. Shutdown (close) waits a bounded time for running uploads, and
records the ones still running as failed, before the links are closed.
"""

from __future__ import annotations

import asyncio
import logging
import threading
import time

import anyio.to_thread

from gcs.api.models import PlanRecord, UploadRecord, UploadRequest, VehicleUploadStatus
from gcs.services.missions import MissionSettings, build_mission
from gcs.services.vehicle_link import (
    LinkUnavailableError,
    TransferOptions,
    UploadOutcome,
    UploadProgress,
    VehicleLink,
)
from gcs.store import Store

log = logging.getLogger(__name__)

DEFAULT_SHUTDOWN_TIMEOUT_S = 10.0
SHUTDOWN_REASON = "the service shut down before this vehicle's upload finished"


class UploadConflictError(RuntimeError):
    """An upload of this plan, or to one of its vehicles, is already running."""


def transfer_options(request: UploadRequest) -> TransferOptions:
    """The item each UAV starts at (None: not started). ArduPilot keeps home in item 0: with a leading home
    item the mission proper begins at 1, and starting at 0 would fly to the placeholder first."""
    start_item = (1 if request.leading_home_item else 0) if request.start else None
    return TransferOptions(start_item=start_item, leading_home_item=request.leading_home_item,
                           loiter_radius_step_m=request.loiter_radius_step_m)


class UploadService:
    def __init__(self, link: VehicleLink, store: Store, default_altitude_m: float,
                 shutdown_timeout_s: float = DEFAULT_SHUTDOWN_TIMEOUT_S):
        self._link = link
        self._store = store
        self._default_altitude_m = default_altitude_m
        self._shutdown_timeout_s = shutdown_timeout_s
        self._lock = threading.Lock()
        self._running: dict[str, UploadRecord] = {}
        # UAV system id -> the plan whose transfer to it is in progress.
        self._busy_systems: dict[int, str] = {}
        # Final records the store could not take (kept so GET still answers until a restart).
        self._unsaved: dict[str, UploadRecord] = {}
        self._tasks: dict[asyncio.Task, str] = {}
        self._closing = False

    def missions_for(self, record: PlanRecord, request: UploadRequest):
        """Built missions per system id. Raises MissionBuildError for a UAV without a path."""
        plan = record.plan
        uav_ids = request.uav_ids if request.uav_ids is not None else [u.id for u in plan.uavs if u.recovered]
        settings = MissionSettings(request.profile, request.altitude_m if request.altitude_m is not None
                                   else self._default_altitude_m, request.leading_home_item, request.chord_tolerance_m,
                                   request.loiter_radius_step_m)
        built = [build_mission(plan, uav_id, settings) for uav_id in uav_ids]
        return {mission.system_id: mission for mission in built}

    async def start(self, record: PlanRecord, request: UploadRequest) -> UploadRecord:
        self._link.require_connection()  # fail at once (LinkUnavailableError) rather than per vehicle
        missions = self.missions_for(record, request)
        initial = UploadRecord(
            plan_id=record.id, state="running", profile=request.profile, start=request.start,
            started_utc_s=time.time(),
            vehicles=[VehicleUploadStatus(uav_id=missions[sid].uav_id, system_id=sid, step="waiting",
                                          items_total=len(missions[sid].items)) for sid in sorted(missions)])
        with self._lock:
            self._claim(record.id, missions)
            self._running[record.id] = initial
            self._unsaved.pop(record.id, None)
        task = asyncio.create_task(self._run(record, request, {sid: m.items for sid, m in missions.items()}))
        self._tasks[task] = record.id
        task.add_done_callback(lambda done: self._tasks.pop(done, None))
        if request.wait:
            return await asyncio.shield(task)
        return initial

    def _claim(self, plan_id: str, missions) -> None:
        """Reserve the plan and its vehicles, or raise UploadConflictError (call with the lock held)."""
        if self._closing:
            raise LinkUnavailableError("the service is shutting down: no new uploads")
        if plan_id in self._running:
            raise UploadConflictError(f"an upload of plan {plan_id} is already running: see GET "
                                      f"/plans/{plan_id}/upload")
        busy = sorted(sid for sid in missions if sid in self._busy_systems)
        if busy:
            holders = sorted({self._busy_systems[sid] for sid in busy})
            raise UploadConflictError(
                f"UAV system ids {', '.join(map(str, busy))} have a mission transfer in progress (plan "
                f"{', '.join(holders)}): wait for it to finish (GET /plans/{holders[0]}/upload)")
        for sid in missions:
            self._busy_systems[sid] = plan_id

    async def _run(self, record: PlanRecord, request: UploadRequest, missions) -> UploadRecord:
        def on_progress(progress: dict[int, UploadProgress]) -> None:
            with self._lock:
                current = self._running.get(record.id)
                if current is None:
                    return
                vehicles = [v.model_copy(update=dict(step=progress[v.system_id].step,
                                                     items_done=progress[v.system_id].items_done,
                                                     attempts=progress[v.system_id].attempt))
                            if v.system_id in progress else v for v in current.vehicles]
                self._running[record.id] = current.model_copy(update={"vehicles": vehicles})

        try:
            try:
                outcomes = await anyio.to_thread.run_sync(self._link.upload, missions, transfer_options(request),
                                                          on_progress)
            except Exception as error:  # the link failed as a whole: every vehicle fails with its reason
                log.exception("plan %s: the upload failed as a whole", record.id)
                outcomes = {sid: _failed(sid, len(items), f"{type(error).__name__}: {error}")
                            for sid, items in missions.items()}
            final = self._final_record(record, outcomes)
            await self._persist(final)
            return final
        finally:
            with self._lock:
                self._running.pop(record.id, None)
                for sid in missions:
                    if self._busy_systems.get(sid) == record.id:
                        del self._busy_systems[sid]

    async def _persist(self, final: UploadRecord) -> None:
        try:
            await anyio.to_thread.run_sync(self._store.save_upload, final.plan_id, time.time(),
                                           final.model_dump(mode="json"))
        except Exception:
            log.exception("plan %s: the upload result could not be stored; it is kept in memory until a restart",
                          final.plan_id)
            with self._lock:
                self._unsaved[final.plan_id] = final

    def _final_record(self, record: PlanRecord, outcomes: dict[int, UploadOutcome]) -> UploadRecord:
        with self._lock:
            current = self._running[record.id]
        vehicles = []
        for status in current.vehicles:
            outcome = outcomes.get(status.system_id) or _failed(status.system_id, status.items_total,
                                                                "no result was reported for this vehicle")
            late = None
            if record.epoch_utc_s is not None and outcome.finished_utc_s is not None:
                late = outcome.finished_utc_s > record.epoch_utc_s
            vehicles.append(status.model_copy(update=dict(
                step=outcome.step, ok=outcome.ok, reason=outcome.reason, attempts=outcome.attempts,
                items_done=outcome.items if outcome.ok else status.items_done, verified=outcome.verified,
                started=outcome.started, duration_s=outcome.duration_s, late=late)))
        good = sum(v.ok for v in vehicles)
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
            log.warning("plan %s: upload still running after %.0f s at shutdown; recorded as failed", plan_id,
                        self._shutdown_timeout_s)
            if current is not None:
                await self._persist(_shut_down(current))
            task.cancel()


def _shut_down(current: UploadRecord) -> UploadRecord:
    """A running upload recorded as failed at shutdown. Each vehicle keeps the step it had reached, so the
    crew knows what it may hold."""
    vehicles = [v.model_copy(update=dict(ok=False, reason=SHUTDOWN_REASON)) for v in current.vehicles]
    return current.model_copy(update=dict(state="failed", finished_utc_s=time.time(), vehicles=vehicles))


def _failed(system_id: int, item_count: int, reason: str) -> UploadOutcome:
    return UploadOutcome(system_id, False, "upload", reason, item_count, 0, False, False, 0.0, None)
