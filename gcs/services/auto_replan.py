"""Auto-replan, opt-in (RECOVERY_AUTO_REPLAN, or a plan's auto_replan flag): on the events that change what can
be recovered, replan the active plan and upload the new one, logging event -> decision -> outcome.

Triggers (gcs.services.events): a `miss` (the UAV is re-queued if it can still be reached), a `deviation` into
deviating or off_plan, a `vehicle_seen` UAV the active plan does not hold (the swarm grows), and a
`mother_route_change`: her mission changed (her route is read again), or she left the plan's route (her route
is predicted from her track; with RECOVERY_MOTHER_ROUTE_SOURCE=mission that leaves nothing to plan on).
A replan leaves out the recovered UAVs, keeps those on final approach committed (they keep their missions: they are
not re-uploaded) and plans the rest around them; UAVs in a mode other than AUTO are left to whoever put them there,
and planned again once back in AUTO. Replans are spaced by RECOVERY_AUTO_REPLAN_MIN_INTERVAL_S, and events arriving
meanwhile are folded into the next.

Several mothers (RECOVERY_MOTHER_SYSTEM_IDS): a replan is planned across every mother there is, so a missed UAV is
re-queued on whichever can still recover it, and a joining UAV goes to whichever mother suits. A mother's route
change replans her UAVs and those no mother recovers yet, the other mothers' UAVs keeping their recoveries; only
the route of a mother off hers is predicted from her track. Recoveries committed to a mother no longer there
(stale, or not configured) are planned again on the others (gcs.services.plans).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections.abc import Callable

import anyio.to_thread

from gcs.api.models import LivePlanRequest, PlanRecord, UploadRequest
from gcs.convert import system_id_of
from gcs.core.config import Settings
from gcs.errors import ServiceError
from gcs.services.events import EventLog, ServiceEvent
from gcs.services.fleet_link import ROLE_UAV, VehicleLink
from gcs.services.live_problem import is_plannable, recovered_uav_reasons
from gcs.services.monitor import MISSION_MODE
from gcs.services.mother_route import RouteSource
from gcs.services.plans import PlanService
from gcs.services.uploads import UploadService

log = logging.getLogger(__name__)

_POLL_S = 0.25


class AutoReplanner:
    def __init__(
        self,
        settings: Settings,
        events: EventLog,
        plans: PlanService,
        uploads: UploadService,
        link: VehicleLink,
        active_lineage: Callable[[], list[PlanRecord]],
    ):
        """active_lineage: the plan last started and those it replaced, newest first (blocking: it may read the
        store), the one the execution watcher reads too."""
        self._active_lineage = active_lineage
        self._settings = settings
        self._events = events
        self._plans = plans
        self._uploads = uploads
        self._link = link
        self._task: asyncio.Task[None] | None = None
        self._last_replan_s = -float("inf")

    def start(self) -> None:
        self._task = asyncio.get_running_loop().create_task(self._run(), name="auto-replan")

    async def close(self) -> None:
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task

    async def _run(self) -> None:
        seen = self._events.last_id
        pending: list[ServiceEvent] = []
        # The vehicles the watcher has reported: one it has not yet is left to its vehicle_seen event, so that a
        # UAV joining the swarm is replanned as new, not as one found flying in no plan.
        reported = set(self._link.vehicles())
        while True:
            await asyncio.sleep(_POLL_S)
            fresh = self._events.after(seen)
            if fresh:
                seen = fresh[-1].id
            reported |= {e.data["system_id"] for e in fresh if e.kind == "vehicle_seen" and "system_id" in e.data}
            try:
                lineage = await anyio.to_thread.run_sync(self._active_lineage)
            except Exception:  # a stored plan this version cannot read must not end auto-replanning
                log.exception("auto-replan cannot read the active plan")
                continue
            if not lineage or not self._enabled(lineage[0]):
                pending.clear()
                continue
            pending.extend(event for event in fresh if self._is_trigger(event, lineage))
            for sid in self._flying_outside(lineage):
                already = any(e.data.get("system_id") == sid and e.kind == "vehicle_seen" for e in pending)
                if sid in reported and not already:
                    # Flying in AUTO and in no plan: joined, or back from another station's mode (LOITER, say).
                    back = {"system_id": sid, "role": ROLE_UAV, "mode": MISSION_MODE, "back_in_auto": True}
                    pending.append(self._events.publish("vehicle_seen", back))
            if pending and time.monotonic() - self._last_replan_s >= self._settings.auto_replan_min_interval_s:
                triggers, pending = pending, []
                self._last_replan_s = time.monotonic()
                try:
                    await self.replan(lineage, triggers)
                except Exception:  # one failed replan must not end auto-replanning
                    log.exception("auto-replan of plan %s failed", lineage[0].id)

    def _flying_outside(self, lineage: list[PlanRecord]) -> list[int]:
        """UAVs flying in AUTO, fresh and not recovered, that no plan of the lineage holds."""
        planned = _planned_ids(lineage)
        return [sid for sid in self._flying() if sid not in planned]

    def _flying(self) -> list[int]:
        vehicles = self._link.vehicles()
        recovered = recovered_uav_reasons(vehicles, (c.system_id for c in self._link.recorder.captures()))
        return sorted(
            sid
            for sid, view in vehicles.items()
            if view.role == ROLE_UAV
            and is_plannable(view, self._settings.stale_after_s)
            and view.mode == MISSION_MODE
            and sid not in recovered
        )

    def _enabled(self, record: PlanRecord) -> bool:
        return record.auto_replan if record.auto_replan is not None else self._settings.auto_replan

    def _is_trigger(self, event: ServiceEvent, lineage: list[PlanRecord]) -> bool:
        data = event.data
        plan_ids = {record.id for record in lineage}
        if event.kind == "miss":
            return data.get("plan_id") in plan_ids
        if event.kind == "deviation":
            # Not in AUTO: someone else flies it; it is planned again once back in AUTO (_flying_outside).
            return (
                data.get("plan_id") in plan_ids
                and data.get("state") in ("deviating", "off_plan")
                and data.get("mode") == MISSION_MODE
            )
        if event.kind == "vehicle_seen":
            return (
                data.get("role") == ROLE_UAV
                and not data.get("back_in_auto")
                and data.get("system_id") not in _planned_ids(lineage)
            )
        return event.kind == "mother_route_change"

    async def replan(self, lineage: list[PlanRecord], triggers: list[ServiceEvent]) -> PlanRecord | None:
        """Replan the UAVs the triggers concern and upload their missions alone, the others keeping theirs (all
        of them when the mother's route changed); the new record, or None when there is nothing to replan (the
        outcome is an event either way)."""
        record = lineage[0]
        why = "; ".join(_describe(event) for event in triggers[:5])
        flying = self._flying()
        route_changes = [event for event in triggers if event.kind == "mother_route_change"]
        # She left the plan's route without a new mission: the route she flies is read from her track. With
        # RECOVERY_MOTHER_ROUTE_SOURCE=mission there is none other to plan on.
        off_route = bool(route_changes) and all(event.data.get("cause") == "off_route" for event in route_changes)
        if off_route and self._settings.mother_route_source == "mission":
            outcome = "nothing to replan: she left her mission's route, and RECOVERY_MOTHER_ROUTE_SOURCE=mission"
            self._events.publish("replan", {"replaces": record.id, "reason": why, "outcome": outcome})
            return None
        several = record.plan.mothers_listed
        changed_mothers = {event.data.get("system_id") for event in route_changes}
        # Several mothers: the route of each mother off hers alone is predicted, the others' read as they are.
        route_sources: dict[int, RouteSource] = {}
        if several and off_route:
            route_sources = {sid: "predicted" for sid in changed_mothers if isinstance(sid, int)}
        if route_changes and several and None not in changed_mothers:
            # Her UAVs, and those no mother recovers yet, are planned again across every mother; the others keep
            # their recoveries with theirs.
            affected = _uavs_of_mothers(lineage, changed_mothers, set(flying))
            keep = sorted(_recovered_ids(lineage) - affected)
        elif route_changes:
            affected, keep = set(flying), []
        else:
            # By system id, which every trigger carries (a plan's UAV id may differ from it).
            affected = {event.data["system_id"] for event in triggers if isinstance(event.data.get("system_id"), int)}
            keep = sorted(_recovered_ids(lineage) - affected)
        uav_ids = sorted(affected & set(flying))
        log.info("auto-replan of plan %s: %s -> replanning UAVs %s, keeping %s", record.id, why, uav_ids, keep)
        if not uav_ids:
            self._events.publish("replan", {"replaces": record.id, "reason": why, "outcome": "nothing to replan"})
            return None
        scenario = record.scenario
        request = LivePlanRequest(
            source="live",
            lead_time_s=self._settings.auto_replan_lead_time_s,
            uav_ids=uav_ids,
            keep_uav_ids=keep or None,
            origin=scenario.origin,
            uav=scenario.uav,
            recovery=scenario.recovery,
            solver=scenario.solver,
            refresh_route=bool(route_changes),
            mother_route_source="predicted" if off_route and not route_sources else None,
            replaces=record.id,
            reason=f"auto-replan: {why}"[:500],
        )
        try:
            replanned = await self._plans.create_live(request, route_sources or None)
            upload = self._uploads.active_upload_request or UploadRequest(start=True)
            result = await self._uploads.start(replanned, upload.model_copy(update={"uav_ids": None, "wait": True}))
        except ServiceError as error:
            log.warning("auto-replan of plan %s: %s", record.id, error)
            self._events.publish("replan", {"replaces": record.id, "reason": why, "outcome": f"failed: {error}"})
            return None
        log.info("auto-replan of plan %s: plan %s, upload %s", record.id, replanned.id, result.state)
        return replanned


def _planned_ids(lineage: list[PlanRecord]) -> set[int]:
    return {system_id_of(entry) for record in lineage for entry in record.plan.uavs}


def _uavs_of_mothers(lineage: list[PlanRecord], mother_ids: set[int | None], flying: set[int]) -> set[int]:
    """Of the UAVs flying, those whose newest plan in the lineage gives them to one of mother_ids, or to none (not
    recovered, or in no plan)."""
    mother_of: dict[int, int | None] = {}
    for record in lineage:
        for entry in record.plan.uavs:
            mother_of.setdefault(system_id_of(entry), entry.mother_system_id if entry.recovered else None)
    return {sid for sid in flying if mother_of.get(sid) is None or mother_of.get(sid) in mother_ids}


def _recovered_ids(lineage: list[PlanRecord]) -> set[int]:
    """UAVs whose newest plan in the lineage recovers them."""
    recovered: set[int] = set()
    covered: set[int] = set()
    for record in lineage:
        for entry in record.plan.uavs:
            sid = system_id_of(entry)
            if sid not in covered and entry.recovered:
                recovered.add(sid)
            covered.add(sid)
    return recovered


def _describe(event: ServiceEvent) -> str:
    data = event.data
    if event.kind == "deviation":
        return f"UAV {data.get('uav_id')} {data.get('state')} (event {event.id})"
    if event.kind == "miss":
        return f"UAV {data.get('uav_id')} missed (event {event.id})"
    if event.kind == "vehicle_seen":
        what = "flying in no plan" if data.get("back_in_auto") else "new"
        return f"UAV {data.get('system_id')} {what} (event {event.id})"
    if data.get("cause") == "off_route":
        return f"mother off the planned route, {data.get('cross_track_now_m', 0.0):.0f} m across (event {event.id})"
    return f"mother route changed (event {event.id})"
