"""Uploading a plan's missions to its UAVs, with progress while it runs and the results persisted.

One upload at a time per plan, and one transfer at a time per vehicle: a second upload that touches any
UAV system id with a transfer in progress (of any plan) is refused, naming them, so two plans' missions can
never interleave on a vehicle. The transfer itself (links' concurrent upload, one thread per vehicle)
runs in a worker thread; progress lands in an in-memory record that GET /plans/{id}/upload reads, and
the final record is written to the store, so results survive a restart.
"""

from __future__ import annotations

import asyncio
import threading
import time

import anyio.to_thread

from gcs.api.models import PlanRecord, UploadRecord, UploadRequest, VehicleUploadStatus
from gcs.services.missions import MissionSettings, build_mission
from gcs.services.vehicle_link import UploadOutcome, UploadProgress, VehicleLink
from gcs.store import Store


class UploadConflictError(RuntimeError):
    """An upload of this plan, or to one of its vehicles, is already running."""


def start_item(request: UploadRequest) -> int | None:
    """The item each UAV starts at (None: not started). ArduPilot keeps home in item 0: with a leading home
    item the mission proper begins at 1, and starting at 0 would fly to the placeholder first."""
    if not request.start:
        return None
    return 1 if request.leading_home_item else 0


class UploadService:
    def __init__(self, link: VehicleLink, store: Store, default_altitude_m: float):
        self._link = link
        self._store = store
        self._default_altitude_m = default_altitude_m
        self._lock = threading.Lock()
        self._running: dict[str, UploadRecord] = {}
        # UAV system id -> the plan whose transfer to it is in progress.
        self._busy_systems: dict[int, str] = {}
        self._tasks: set[asyncio.Task] = set()

    def missions_for(self, record: PlanRecord, request: UploadRequest):
        """Built missions per system id. Raises MissionBuildError for a UAV without a path."""
        plan = record.plan
        uav_ids = request.uav_ids if request.uav_ids is not None else [u.id for u in plan.uavs if u.recovered]
        settings = MissionSettings(request.profile, request.altitude_m if request.altitude_m is not None
                                   else self._default_altitude_m, request.leading_home_item, request.chord_tolerance_m)
        built = [build_mission(plan, uav_id, settings) for uav_id in uav_ids]
        return {mission.system_id: mission for mission in built}

    async def start(self, record: PlanRecord, request: UploadRequest) -> UploadRecord:
        self._link.require_connection()  # fail at once (LinkUnavailableError) rather than per vehicle
        missions = self.missions_for(record, request)
        uav_of = {sid: mission.uav_id for sid, mission in missions.items()}
        initial = UploadRecord(
            plan_id=record.id, state="running", profile=request.profile, start=request.start,
            started_utc_s=time.time(),
            vehicles=[VehicleUploadStatus(uav_id=uav_of[sid], system_id=sid, step="waiting",
                                          items_total=len(missions[sid].items)) for sid in sorted(missions)])
        with self._lock:
            self._claim(record.id, missions)
            self._running[record.id] = initial
        task = asyncio.create_task(self._run(record, request, {sid: m.items for sid, m in missions.items()}, uav_of))
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)
        if request.wait:
            return await asyncio.shield(task)
        return initial

    def _claim(self, plan_id: str, missions) -> None:
        """Reserve the plan and its vehicles, or raise UploadConflictError (call with the lock held)."""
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

    async def _run(self, record: PlanRecord, request: UploadRequest, missions, uav_of) -> UploadRecord:
        def on_progress(progress: dict[int, UploadProgress]) -> None:
            with self._lock:
                current = self._running[record.id]
                vehicles = [v.model_copy(update=dict(step=progress[v.system_id].step,
                                                     items_done=progress[v.system_id].items_done,
                                                     attempts=progress[v.system_id].attempt))
                            for v in current.vehicles]
                self._running[record.id] = current.model_copy(update={"vehicles": vehicles})

        try:
            outcomes = await anyio.to_thread.run_sync(self._link.upload, missions, start_item(request), on_progress)
        except Exception as error:  # the link failed as a whole: every vehicle fails with its reason
            outcomes = {sid: UploadOutcome(sid, False, "upload", str(error), len(items), 0, False, False, 0.0, None)
                        for sid, items in missions.items()}
        try:
            final = self._final_record(record, outcomes, uav_of)
            await anyio.to_thread.run_sync(self._store.save_upload, record.id, time.time(),
                                           final.model_dump(mode="json"))
            return final
        finally:
            with self._lock:
                self._running.pop(record.id, None)
                for sid in missions:
                    if self._busy_systems.get(sid) == record.id:
                        del self._busy_systems[sid]

    def _final_record(self, record: PlanRecord, outcomes: dict[int, UploadOutcome], uav_of) -> UploadRecord:
        with self._lock:
            current = self._running[record.id]
        vehicles = []
        for status in current.vehicles:
            outcome = outcomes[status.system_id]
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
            running = self._running.get(plan_id)
        if running is not None:
            return running
        document = await anyio.to_thread.run_sync(self._store.upload, plan_id)
        return None if document is None else UploadRecord.model_validate(document)

    async def close(self) -> None:
        for task in list(self._tasks):
            task.cancel()
