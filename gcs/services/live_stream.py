"""The live-only events of GET /events?live=true: telemetry snapshots and execution updates.

They share the stream with the stored events (gcs.services.events) so that a client, the console, needs one
connection for everything, but they are computed afresh for each stream at a rate and are never stored: 31
vehicles at 5 Hz would put 450 000 rows a day in the events table and drown the events worth replaying.
So a live event has no id (`id: null` in its data, no SSE `id:` line), a client's Last-Event-ID is left as the
last stored event, and a reconnect replays stored events only; the next snapshot brings it up to date.

- `telemetry`: every vehicle heard, in one message: role, mode, position in latitude/longitude and in the
  service's local plane (RECOVERY_ORIGIN_*), heading, course, speed, vehicle time, age and staleness.
- `execution`: the active plan (the last uploaded with start) and the plans it replaced, each UAV by the
  newest plan that holds it, with the execution monitor's state and its errors along and across track now, as
  the execution watcher last looked at it (gcs.services.execution.lineage_execution, shared, not computed
  again), and `mother` / `mothers` as in GET /plans/{id}/execution; `plan_id` null and no UAVs before anything
  was started.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from gcs.schemas import JsonObject
from gcs.services.execution import LineageExecution
from gcs.services.fleet_link import VehicleView
from gcs.services.metrics import is_stale
from links.geodesy import GeodesyError, GeodeticPoint, LocalFrame

LiveEventKind = Literal["telemetry", "execution"]


@dataclass(frozen=True)
class LiveEvent:
    """An event of the stream that is not stored: it has no id."""

    kind: LiveEventKind
    utc_s: float  # ground time it was computed
    data: JsonObject

    def to_json(self) -> JsonObject:
        return {"id": None, "kind": self.kind, "utc_s": self.utc_s, "data": self.data}


def _rounded(value: float | None, digits: int) -> float | None:
    # Centimetres and 1e-7 degrees (1 cm) are what telemetry resolves: the rest only lengthens the message.
    return None if value is None else round(value, digits)


def vehicle_snapshot(view: VehicleView, stale_after_s: float, local_m: tuple[float, float] | None = None) -> JsonObject:
    """One vehicle as a telemetry snapshot carries it (the fields of GET /vehicles that move); local_m is its
    (east_m, north_m) in the service's plane, None when it has no position or is too far from the origin."""
    east_m, north_m = local_m if local_m is not None else (None, None)
    return {
        "system_id": view.system_id,
        "role": view.role,
        "mode": view.mode,
        "armed": view.armed,
        "lat_deg": _rounded(view.lat_deg, 7),
        "lon_deg": _rounded(view.lon_deg, 7),
        "alt_m": _rounded(view.alt_m, 2),
        "east_m": _rounded(east_m, 2),
        "north_m": _rounded(north_m, 2),
        "heading_deg": _rounded(view.heading_deg, 2),
        "course_deg": _rounded(view.course_deg, 2),
        "ground_speed_m_s": _rounded(view.ground_speed_m_s, 2),
        "vehicle_utc_s": _rounded(view.pose_utc_s, 3),
        "age_s": round(view.age_s, 3),
        "stale": is_stale(view, stale_after_s),
        "mission_current_seq": view.mission_current_seq,
        "mission_total_items": view.mission_total_items,
    }


def local_positions(views: Sequence[VehicleView], frame: LocalFrame) -> list[tuple[float, float] | None]:
    """Each vehicle's (east_m, north_m) in the frame, in one vectorised projection; None for a vehicle without a
    position or too far from the origin (then the others are projected one by one, so that it hides nobody)."""
    placed = [view for view in views if view.lat_deg is not None and view.lon_deg is not None]
    positions: dict[int, tuple[float, float] | None] = {}
    try:
        east, north, _up = frame.to_local(
            np.array([view.lat_deg for view in placed], dtype=float),
            np.array([view.lon_deg for view in placed], dtype=float),
        )
        positions = {view.system_id: (float(e), float(n)) for view, e, n in zip(placed, east, north, strict=True)}
    except GeodesyError:
        for view in placed:
            try:
                local = frame.point_to_local(GeodeticPoint(float(view.lat_deg or 0.0), float(view.lon_deg or 0.0)))
                positions[view.system_id] = (local.east_m, local.north_m)
            except GeodesyError:
                positions[view.system_id] = None
    return [positions.get(view.system_id) for view in views]


class LiveFeed:
    """Computes the live events from the link's vehicles and the active plans, for every stream. Thread-safe:
    each stream calls it from its own worker thread; an event computed less than half its period ago is handed
    to the next stream that asks rather than computed again, so streams that ask at about the same time share
    one computation."""

    def __init__(
        self,
        vehicles: Callable[[], Mapping[int, VehicleView]],
        frame: LocalFrame,
        stale_after_s: float,
        current_execution: Callable[[], LineageExecution],
        telemetry_rate_hz: float,
        execution_rate_hz: float,
    ):
        self._vehicles = vehicles
        self._frame = frame
        self._stale_after_s = stale_after_s
        self._current_execution = current_execution
        self.telemetry_period_s = 1.0 / telemetry_rate_hz
        self.execution_period_s = 1.0 / execution_rate_hz
        self._locks: dict[LiveEventKind, threading.Lock] = {
            "telemetry": threading.Lock(),
            "execution": threading.Lock(),
        }
        self._latest: dict[LiveEventKind, tuple[float, LiveEvent]] = {}  # kind -> (monotonic s, event)

    def _shared(self, kind: LiveEventKind, period_s: float, compute: Callable[[], LiveEvent]) -> LiveEvent:
        with self._locks[kind]:  # held while computing: a second stream waits for the event rather than redo it
            now_s = time.monotonic()
            cached = self._latest.get(kind)
            if cached is not None and now_s - cached[0] < period_s / 2:
                return cached[1]
            event = compute()
            self._latest[kind] = (now_s, event)
            return event

    def telemetry(self) -> LiveEvent:
        """Every vehicle heard, by system id."""
        return self._shared("telemetry", self.telemetry_period_s, self._telemetry)

    def execution(self) -> LiveEvent:
        """The active plan's execution, each UAV by the newest plan of its lineage that holds it (as the
        execution watcher looks at it)."""
        return self._shared("execution", self.execution_period_s, self._execution)

    def _telemetry(self) -> LiveEvent:
        views = sorted(self._vehicles().values(), key=lambda view: view.system_id)
        local = local_positions(views, self._frame)
        snapshots = [vehicle_snapshot(view, self._stale_after_s, at) for view, at in zip(views, local, strict=True)]
        return LiveEvent("telemetry", time.time(), {"vehicles": snapshots})

    def _execution(self) -> LiveEvent:
        execution = self._current_execution()
        data: JsonObject = {
            "plan_id": execution.plan_id,
            "epoch_utc_s": execution.epoch_utc_s,
            "vehicle_time_s": execution.vehicle_time_s,
            "uavs": [{"plan_id": plan_id, **uav.model_dump(mode="json")} for plan_id, uav in execution.uavs],
            # The mother against the active plan's route; several mothers: each against her own (else null).
            "mother": None if execution.mother is None else execution.mother.model_dump(mode="json"),
            "mothers": [mother.model_dump(mode="json") for mother in execution.mothers] or None,
        }
        return LiveEvent("execution", time.time(), data)
