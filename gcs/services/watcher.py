"""The execution watcher: a background thread that turns what the link hears into events (gcs.services.events).

Once a period it compares the vehicles heard, the mothers' missions and the active plan's execution report
(gcs.services.execution, with the monitor's states; each UAV by the newest plan that holds it, the active
one or those it replaced) with what it saw before, and publishes the changes:
vehicle_seen / vehicle_lost, mother_route_change (a mother's mission's item count changed, `cause`
mission_changed; or she left the active plan's route beyond the monitor's thresholds, `cause` off_route, once
per plan and mother), and for the active plan's UAVs capture, miss and deviation (a monitor state other than
on_track or awaiting_epoch, a change of its mode, and the return to either; with several mothers each names
the UAV's, mother_system_id). The first look at a plan reports only what is not on_track or awaiting_epoch, so
that a restart does not repeat a swarm's worth of news, and a UAV going from awaiting_epoch to on_track at the
epoch is no news either; states are kept across replans, so a capture is reported once.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Mapping, Sequence

from gcs.api.models import MotherExecution, PlanRecord, UavExecution
from gcs.services.events import EventLog
from gcs.services.execution import ExecutionCache, LineageExecution, lineage_execution
from gcs.services.fleet_link import ROLE_MOTHER, VehicleView
from gcs.services.local_tracks import TrackSource
from gcs.services.monitor import MonitorThresholds

log = logging.getLogger(__name__)

# Wall seconds between looks: a simulator at 10x flies 2.5 s in one.
DEFAULT_PERIOD_S = 0.25
# The monitor states of a UAV flying as planned: the first look at a plan, and a change among them, is no news.
_AS_PLANNED = ("awaiting_epoch", "on_track")


class ExecutionWatcher:
    def __init__(
        self,
        events: EventLog,
        vehicles: Callable[[], Mapping[int, VehicleView]],
        tracks: TrackSource,
        active_plans: Callable[[], Sequence[PlanRecord]],
        mother_system_id: int,
        thresholds: MonitorThresholds,
        period_s: float = DEFAULT_PERIOD_S,
    ):
        self._events = events
        self._vehicles = vehicles
        # The tracks in the plans' local planes and the plans' paths, kept from look to look: each look converts
        # only the samples that are new.
        self._tracks = ExecutionCache(tracks)
        self._looking = threading.Lock()  # one computation at a time: the thread's look, or a stream's
        self._active_plans = active_plans
        self._mother_system_id = mother_system_id
        self._thresholds = thresholds
        self._period_s = period_s
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._heard: dict[int, bool] = {}  # system id -> stale
        self._mother_items: dict[int, int] = {}  # each mother's system id -> her mission's item count
        self._states: dict[int, tuple[str, str | None]] = {}  # UAV id -> (monitor state, mode)
        # Each mother's system id -> the plan whose route she was last reported off.
        self._mother_off_route_of: dict[int, str] = {}
        self._latest: tuple[float, LineageExecution] | None = None  # (monotonic s, the last look's execution)

    def start(self) -> None:
        self._thread = threading.Thread(target=self._run, name="execution-watcher", daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(5.0)

    def _run(self) -> None:
        while not self._stop.wait(self._period_s):
            started_s = time.monotonic()
            try:
                self.check()
            except Exception:  # one bad look must not end the watching
                log.exception("the execution watcher failed once; it goes on")
            took_s = time.monotonic() - started_s
            if took_s > 4 * self._period_s:
                log.warning("the execution watcher took %.2f s for one look (period %.2f s)", took_s, self._period_s)

    def check(self) -> None:
        """One look (the thread calls it every period; tests call it directly)."""
        vehicles = dict(self._vehicles())
        self._check_vehicles(vehicles)
        # Every mother heard: the link gives each of RECOVERY_MOTHER_SYSTEM_IDS the role mother.
        for view in vehicles.values():
            if view.role == ROLE_MOTHER:
                self._check_mother_route(view)
        records = self._active_plans()
        if not records:
            return
        execution = self._execution(records, vehicles)
        self._latest = (time.monotonic(), execution)
        if execution.plan_id is not None:
            # Several mothers: each against her own route in the plan; one: `mother` alone.
            for mother in execution.mothers or (execution.mother,):
                self._check_mother_on_route(execution.plan_id, mother)
        self._check_plan(list(execution.uavs))

    def current_execution(self) -> LineageExecution:
        """The active lineage's execution now: the last look's when it is at most two periods old (the live
        stream shares it rather than compute it again), else computed afresh (no events)."""
        latest = self._latest
        if latest is not None and time.monotonic() - latest[0] <= 2 * self._period_s:
            return latest[1]
        return self._execution(self._active_plans(), dict(self._vehicles()))

    def _execution(self, records: Sequence[PlanRecord], vehicles: Mapping[int, VehicleView]) -> LineageExecution:
        with self._looking:
            execution = lineage_execution(records, self._tracks, self._mother_system_id, vehicles, self._thresholds)
            self._tracks.end_look()
            return execution

    def _check_vehicles(self, vehicles: Mapping[int, VehicleView]) -> None:
        for sid, view in vehicles.items():
            before = self._heard.get(sid)
            if before is None or (before and not view.stale):
                self._events.publish("vehicle_seen", {"system_id": sid, "role": view.role, "mode": view.mode})
            elif not before and view.stale:
                self._events.publish("vehicle_lost", {"system_id": sid, "role": view.role, "age_s": view.age_s})
            self._heard[sid] = view.stale
        for sid in [sid for sid in self._heard if sid not in vehicles]:
            if not self._heard.pop(sid):
                self._events.publish("vehicle_lost", {"system_id": sid, "expired": True})

    def _check_mother_route(self, mother: VehicleView) -> None:
        if mother.mission_total_items is None:
            return
        items = mother.mission_total_items
        before = self._mother_items.get(mother.system_id)
        if before is not None and items != before:
            self._events.publish(
                "mother_route_change",
                {"system_id": mother.system_id, "cause": "mission_changed", "items_before": before, "items_now": items},
            )
        self._mother_items[mother.system_id] = items

    def _check_mother_on_route(self, plan_id: str, mother: MotherExecution | None) -> None:
        """Once per active plan: she has left the route it was made on (flown by hand, or not as predicted)."""
        if mother is None:
            return
        if mother.on_route:
            if self._mother_off_route_of.get(mother.system_id) == plan_id:
                del self._mother_off_route_of[mother.system_id]  # back on it: leaving it again is news again
            return
        if self._mother_off_route_of.get(mother.system_id) == plan_id:
            return
        self._mother_off_route_of[mother.system_id] = plan_id
        self._events.publish(
            "mother_route_change",
            {
                "system_id": mother.system_id,
                "cause": "off_route",
                "plan_id": plan_id,
                "along_track_time_error_s": mother.along_track_time_error_s,
                "cross_track_now_m": mother.cross_track_now_m,
            },
        )

    def _check_plan(self, watched: list[tuple[str, UavExecution]]) -> None:
        """watched: (the plan that holds the UAV, its execution), for the active plan and those it replaced.
        States are kept across replans: a UAV captured under the first plan is not news again under the next."""
        for plan_id, uav in watched:
            if uav.state is None:
                continue
            seen = self._states.get(uav.id)
            now = (uav.state, uav.mode)
            self._states[uav.id] = now
            # A change of mode is news too: off_plan in LOITER and off_plan back in AUTO call for different things.
            # Waiting for the epoch, then on track from it, is the plan going as planned: not news.
            if now == seen or (uav.state in _AS_PLANNED and (seen is None or seen[0] in _AS_PLANNED)):
                continue
            before = seen[0] if seen is not None else None
            data = {
                "plan_id": plan_id,
                "uav_id": uav.id,
                "system_id": uav.system_id,
                "state": uav.state,
                "previous": before,
                "mode": uav.mode,
                "along_track_time_error_s": uav.along_track_time_error_s,
                "cross_track_now_m": uav.cross_track_now_m,
            }
            if uav.mother_system_id is not None:
                # Several mothers: which one the UAV flies to (a plan for one mother names none).
                data["mother_system_id"] = uav.mother_system_id
            if uav.state == "captured":
                data |= {"time_error_s": uav.time_error_s, "error_at_planned_instant_m": uav.error_at_planned_instant_m}
                self._events.publish("capture", data)
            elif uav.state == "missed":
                self._events.publish("miss", data)
            else:
                self._events.publish("deviation", data)
