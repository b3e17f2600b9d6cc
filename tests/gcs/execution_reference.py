"""The execution report as gcs.services.execution computed it before it kept anything between looks (b876338):
every look converts every track afresh, sample by sample from the source. Kept as the reference that the
report must equal (tests/gcs/test_execution_reference.py) and as the peer of bench/bench_execution.py; only the
monitor's rules (gcs.services.monitor) are shared, and its rule before the epoch is applied here too.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from gcs.api.models import ExecutionOut, ExecutionStatus, MotherExecution, PlanRecord, UavExecution
from gcs.convert import path_from_model, system_id_of
from gcs.schemas import MotherRouteModel, PlanModel, UavPlanModel
from gcs.services.fleet_link import CaptureReport, TrackSample, VehicleView
from gcs.services.live_problem import frame_of
from gcs.services.monitor import MonitorState, MonitorThresholds, PathDeviation, monitor_state, path_deviation
from links.geodesy import LocalFrame


class TrackSource(Protocol):
    """Where tracks come from: the link's TrackRecorder, or TrackArchive (the recorder plus what the store
    kept from before a restart)."""

    def track(self, system_id: int, since_utc_s: float = ...) -> list[TrackSample]: ...

    def captures(self) -> list[CaptureReport]: ...

    def vehicle_now_utc_s(self, system_id: int) -> float | None: ...


class _ThisFlight:
    """A TrackSource without what is stamped after the vehicles' clock now (_FUTURE_SLACK_S)."""

    def __init__(self, source: TrackSource, now_utc_s: float | None):
        self._source = source
        self._until_utc_s = None if now_utc_s is None else now_utc_s + _FUTURE_SLACK_S

    def track(self, system_id: int, since_utc_s: float = -math.inf) -> list[TrackSample]:
        samples = self._source.track(system_id, since_utc_s)
        until = self._until_utc_s
        return samples if until is None else [s for s in samples if s.utc_s <= until]

    def captures(self) -> list[CaptureReport]:
        until = self._until_utc_s
        reports = self._source.captures()
        return reports if until is None else [c for c in reports if c.utc_s <= until]

    def vehicle_now_utc_s(self, system_id: int) -> float | None:
        return self._source.vehicle_now_utc_s(system_id)


# Samples before the capture over which the miss distance is looked for.
_MISS_WINDOW_S = 60.0
_AIRBORNE_MIN_SPEED_M_S = 1.0
# The longest a track is carried on past its last airborne sample to reach the planned instant.
_EXTRAPOLATE_MAX_S = 10.0
# Samples and capture reports stamped later than the vehicles' clock now (plus this) come from another run of
# that clock (a simulator restarted, faster than real time, into a kept database): they are not this flight's.
_FUTURE_SLACK_S = 5.0

# A vehicle's track in the local plane, one entry per sample: (utc_s, east_m, north_m, and ground_speed_m_s for a
# UAV or heading_deg for the mother).
_Track = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def _local_track(frame: LocalFrame, samples: Sequence[TrackSample]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    times = np.array([s.utc_s for s in samples], dtype=float)
    if not samples:
        return times, np.zeros(0), np.zeros(0)
    east, north, _ = frame.to_local(np.array([s.lat_deg for s in samples]), np.array([s.lon_deg for s in samples]))
    return times, np.atleast_1d(east), np.atleast_1d(north)


def _segment_minimum(rel_east: np.ndarray, rel_north: np.ndarray) -> float:
    """Smallest distance on the straight relative motion between consecutive relative positions."""
    distances = np.hypot(rel_east, rel_north)
    best = float(np.min(distances))
    if len(rel_east) < 2:
        return best
    d_e, d_n = np.diff(rel_east), np.diff(rel_north)
    span = d_e * d_e + d_n * d_n
    with np.errstate(invalid="ignore", divide="ignore"):
        fraction = np.clip(-(rel_east[:-1] * d_e + rel_north[:-1] * d_n) / np.where(span > 0, span, 1.0), 0.0, 1.0)
    closest = np.hypot(rel_east[:-1] + fraction * d_e, rel_north[:-1] + fraction * d_n)
    return min(best, float(np.min(closest)))


def _lateral_offset_m(rel_east: float, rel_north: float, mother_heading_deg: float) -> float:
    """|component of the relative position across the mother's heading| (compass degrees)."""
    heading = math.radians(mother_heading_deg)
    along_east, along_north = math.sin(heading), math.cos(heading)
    return abs(rel_east * along_north - rel_north * along_east)


@dataclass(frozen=True)
class PlannedInstantError:
    """The UAV at its planned recovery instant against its planned meeting point (metres)."""

    along_track_m: float  # along the mother's heading, positive ahead of the point
    cross_track_m: float  # across it, positive to her right
    distance_m: float


def planned_instant_error(
    track: _Track,
    until_utc_s: float | None,
    planned_utc_s: float,
    point_east_m: float,
    point_north_m: float,
    mother_heading_deg: float,
) -> PlannedInstantError | None:
    """The error at the planned instant from the UAV's airborne samples (up to until_utc_s, its capture); None
    when the track does not reach the instant, or stops more than _EXTRAPOLATE_MAX_S before it."""
    times, east, north, speed = track
    keep = speed > _AIRBORNE_MIN_SPEED_M_S
    if until_utc_s is not None:
        keep &= times <= until_utc_s
    t, e, n = times[keep], east[keep], north[keep]
    if len(t) < 2 or planned_utc_s < t[0] or planned_utc_s > t[-1] + _EXTRAPOLATE_MAX_S:
        return None
    if planned_utc_s <= t[-1]:
        at_east, at_north = float(np.interp(planned_utc_s, t, e)), float(np.interp(planned_utc_s, t, n))
    else:
        carried = _carried_on(t, e, n, planned_utc_s - t[-1])
        if carried is None:
            return None
        at_east, at_north = carried
    heading = math.radians(mother_heading_deg)
    along_east, along_north = math.sin(heading), math.cos(heading)
    d_east, d_north = at_east - point_east_m, at_north - point_north_m
    along = d_east * along_east + d_north * along_north
    # Compass headings turn clockwise, so (cos, -sin) of the heading points to the right of the track.
    cross = d_east * along_north - d_north * along_east
    return PlannedInstantError(along_track_m=along, cross_track_m=cross, distance_m=math.hypot(d_east, d_north))


def _carried_on(t: np.ndarray, e: np.ndarray, n: np.ndarray, ahead_s: float) -> tuple[float, float] | None:
    """The last sample carried on ahead_s at its speed and turn rate (from the last three samples, else two):
    a final approach is an arc of the turn radius, and a straight extrapolation of one would miss it by
    v^2 t^2 / 2R, 15 m after 2.5 s at 100 m/s and 2 km."""
    step_s = t[-1] - t[-2]
    if step_s <= 0:
        return None
    d_east, d_north = e[-1] - e[-2], n[-1] - n[-2]
    speed_m_s = math.hypot(d_east, d_north) / step_s
    course_rad = math.atan2(d_east, d_north)  # compass: clockwise from north
    turn_rate_rad_s = 0.0
    if len(t) >= 3 and t[-2] > t[-3]:
        before_rad = math.atan2(e[-2] - e[-3], n[-2] - n[-3])
        change_rad = (course_rad - before_rad + math.pi) % (2.0 * math.pi) - math.pi
        turn_rate_rad_s = change_rad / (0.5 * (t[-1] - t[-3]))
    # The chord between the last two samples points along the course half a step back: start from there.
    course_rad += turn_rate_rad_s * 0.5 * step_s
    if abs(turn_rate_rad_s) < 1e-9:
        return (
            float(e[-1] + speed_m_s * math.sin(course_rad) * ahead_s),
            float(n[-1] + speed_m_s * math.cos(course_rad) * ahead_s),
        )
    radius_m = speed_m_s / turn_rate_rad_s
    end_rad = course_rad + turn_rate_rad_s * ahead_s
    return (
        float(e[-1] + radius_m * (math.cos(course_rad) - math.cos(end_rad))),
        float(n[-1] + radius_m * (math.sin(end_rad) - math.sin(course_rad))),
    )


def _relative_track(
    uav: _Track, mother: _Track, until_utc_s: float | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """UAV minus mother at the UAV's airborne sample times inside the mother's track."""
    (tu, eu, nu, speed), (tm, em, nm, _heading) = uav, mother
    keep = speed > _AIRBORNE_MIN_SPEED_M_S
    if until_utc_s is not None:
        keep &= tu <= until_utc_s
    if len(tm) >= 2:
        keep &= (tu >= tm[0]) & (tu <= tm[-1])
    else:
        keep &= False
    t = tu[keep]
    return t, eu[keep] - np.interp(t, tm, em), nu[keep] - np.interp(t, tm, nm)


def _uav_execution(
    record: PlanRecord,
    epoch: float,
    entry: UavPlanModel,
    frame: LocalFrame,
    recorder: TrackSource,
    captures: list[CaptureReport],
    mother: _Track,
    now_s: float | None,
    view: VehicleView | None,
    thresholds: MonitorThresholds,
) -> UavExecution:
    """epoch is the record's epoch_utc_s, known for this report; view is the vehicle's live state (None: not
    heard now, or a report without live state)."""
    sid = system_id_of(entry)
    planned_time = entry.recovery_time_s if entry.recovered else None
    since = epoch - (record.lead_time_s or 0.0)
    capture = next((c for c in captures if c.system_id == sid and c.utc_s >= since), None)
    samples = recorder.track(sid, since)
    if not samples:
        return UavExecution(
            id=entry.id,
            system_id=sid,
            mother_system_id=entry.mother_system_id,
            planned_recovered=entry.recovered,
            planned_time_s=planned_time,
            captured=capture is not None,
            status="no telemetry",
            state=("captured" if capture is not None else "lost") if entry.recovered else None,
        )
    tu, eu, nu = _local_track(frame, samples)
    speed = np.array([s.ground_speed_m_s for s in samples])
    capture_utc = capture.utc_s if capture else None
    t, rel_e, rel_n = _relative_track((tu, eu, nu, speed), mother, capture_utc)
    closest = _segment_minimum(rel_e, rel_n) if len(t) else None
    miss: float | None = None
    capture_time: float | None = None
    time_error: float | None = None
    point_error: float | None = None
    lateral: float | None = None
    if capture is not None:
        capture_utc = capture.utc_s  # as above, now known to be a time
        capture_time = capture_utc - epoch
        time_error = capture_time - planned_time if planned_time is not None else None
        window = t >= capture_utc - _MISS_WINDOW_S
        if np.count_nonzero(window) >= 1:
            we, wn, wt = rel_e[window], rel_n[window], t[window]
            if len(wt) >= 2 and wt[-1] > wt[-2]:
                # Carry the last relative motion on to the capture report: the capture happened in between.
                rate_e = (we[-1] - we[-2]) / (wt[-1] - wt[-2])
                rate_n = (wn[-1] - wn[-2]) / (wt[-1] - wt[-2])
                dt = min(capture_utc - wt[-1], wt[-1] - wt[-2])
                we = np.append(we, we[-1] + rate_e * dt)
                wn = np.append(wn, wn[-1] + rate_n * dt)
            miss = _segment_minimum(we, wn)
            closest = miss if closest is None else min(closest, miss)
            tm, heading = mother[0], mother[3]
            if len(tm):
                nearest = int(np.argmin(np.abs(tm - capture_utc)))
                lateral = _lateral_offset_m(float(we[-1]), float(wn[-1]), float(heading[nearest]))
        tm, em, nm, _heading = mother
        if entry.recovery_pose is not None and len(tm) >= 2:
            point_error = math.hypot(
                float(np.interp(capture_utc, tm, em)) - entry.recovery_pose.east_m,
                float(np.interp(capture_utc, tm, nm)) - entry.recovery_pose.north_m,
            )
    instant: PlannedInstantError | None = None
    tm, heading = mother[0], mother[3]
    if planned_time is not None and entry.recovery_pose is not None and len(tm):
        planned_utc = epoch + planned_time
        mother_heading = float(heading[int(np.argmin(np.abs(tm - planned_utc)))])
        instant = planned_instant_error(
            (tu, eu, nu, speed),
            capture_utc,
            planned_utc,
            entry.recovery_pose.east_m,
            entry.recovery_pose.north_m,
            mother_heading,
        )
    status: ExecutionStatus
    missed = (
        capture is None
        and now_s is not None
        and planned_time is not None
        and now_s > planned_time + thresholds.missed_after_s
    )
    if capture is not None:
        status = "captured"
    elif not entry.recovered:
        status = "not planned"
    elif missed:
        status = "missed"
    else:
        status = "pending"
    deviation: PathDeviation | None = None
    state: MonitorState | None = None
    if entry.recovered:
        # The one change since b876338, the monitor's rule before the epoch (gcs.services.monitor).
        before_epoch = capture is None and float(tu[-1]) < epoch
        if capture is None and not before_epoch and entry.path is not None and speed[-1] > _AIRBORNE_MIN_SPEED_M_S:
            deviation = path_deviation(
                path_from_model(entry.path),
                record.plan.uav.speed_m_s,
                float(tu[-1]) - epoch,
                float(eu[-1]),
                float(nu[-1]),
            )
        state = monitor_state(
            captured=capture is not None,
            missed=missed,
            stale=view is None or view.stale,
            mode=view.mode if view is not None else None,
            deviation=deviation,
            thresholds=thresholds,
            before_epoch=before_epoch,
        )
    return UavExecution(
        id=entry.id,
        system_id=sid,
        mother_system_id=entry.mother_system_id,
        planned_recovered=entry.recovered,
        planned_time_s=planned_time,
        captured=capture is not None,
        capture_time_s=capture_time,
        time_error_s=time_error,
        miss_distance_m=miss,
        lateral_offset_m=lateral,
        closest_approach_m=closest,
        recovery_point_error_m=point_error,
        along_track_error_m=instant.along_track_m if instant else None,
        cross_track_error_m=instant.cross_track_m if instant else None,
        error_at_planned_instant_m=instant.distance_m if instant else None,
        status=status,
        state=state,
        mode=view.mode if view is not None else None,
        along_track_time_error_s=deviation.along_track_time_s if deviation else None,
        cross_track_now_m=deviation.cross_track_m if deviation else None,
    )


def execution_report(
    record: PlanRecord,
    recorder: TrackSource,
    mother_system_id: int,
    vehicles: Mapping[int, VehicleView] | None = None,
    thresholds: MonitorThresholds | None = None,
) -> ExecutionOut:
    """How the plan is being flown, per UAV (module docstring); with `vehicles` (the live states), each planned
    UAV's monitor state too (gcs.services.monitor). Without them (a report from the archive alone) a UAV not
    captured is `lost`."""
    thresholds = thresholds or MonitorThresholds()
    vehicles = vehicles or {}
    plan = record.plan
    if record.epoch_utc_s is None:
        # An explicit scenario has no vehicle-time epoch, so telemetry cannot be set against it.
        uavs = [
            UavExecution(
                id=e.id,
                system_id=system_id_of(e),
                mother_system_id=e.mother_system_id,
                planned_recovered=e.recovered,
                planned_time_s=e.recovery_time_s,
                captured=False,
                status="no telemetry",
            )
            for e in plan.uavs
        ]
        return ExecutionOut(
            plan_id=record.id,
            epoch_utc_s=None,
            vehicle_time_s=None,
            captured=0,
            planned_recovered=plan.recovered,
            uavs=uavs,
        )
    frame = frame_of(plan.origin)
    since = record.epoch_utc_s - (record.lead_time_s or 0.0)
    # Every mother of the plan, the first first: her clock is the report's; each UAV is judged against its own.
    planned_mothers = _planned_mothers(plan, mother_system_id)
    mother_id = planned_mothers[0][0]
    now_utc = recorder.vehicle_now_utc_s(mother_id)
    now_s = None if now_utc is None else now_utc - record.epoch_utc_s
    flight = _ThisFlight(recorder, now_utc)
    tracks: dict[int, _Track] = {}
    for planned_id, _route, _speed in planned_mothers:
        samples = flight.track(planned_id, since)
        tracks[planned_id] = (*_local_track(frame, samples), np.array([s.heading_deg for s in samples]))
    mother = tracks[mother_id]
    captures = flight.captures()
    uavs = [
        _uav_execution(
            record,
            record.epoch_utc_s,
            entry,
            frame,
            flight,
            captures,
            tracks.get(entry.mother_system_id or mother_id, mother),
            now_s,
            vehicles.get(system_id_of(entry)),
            thresholds,
        )
        for entry in plan.uavs
    ]
    judged = {
        planned_id: _mother_execution(record, planned_id, route, speed_m_s, tracks[planned_id], thresholds)
        for planned_id, route, speed_m_s in planned_mothers
    }
    return ExecutionOut(
        plan_id=record.id,
        epoch_utc_s=record.epoch_utc_s,
        vehicle_time_s=now_s,
        captured=sum(u.captured for u in uavs),
        planned_recovered=plan.recovered,
        uavs=uavs,
        mother=judged[mother_id],
        mothers=None if plan.mothers is None else [m for m in judged.values() if m is not None],
    )


def _planned_mothers(plan: PlanModel, mother_system_id: int) -> list[tuple[int, MotherRouteModel, float]]:
    """(system id, route, speed) of each of the plan's mothers, the first first; one mother without a system id
    is the service's (RECOVERY_MOTHER_SYSTEM_ID)."""
    if plan.mothers is not None:
        return [(m.system_id, m.route, m.speed_m_s) for m in plan.mothers]
    assert plan.mother is not None, "a plan has `mother` or `mothers` (PlanModel)"
    return [(plan.mother.system_id or mother_system_id, plan.mother.route, plan.mother.speed_m_s)]


def _mother_execution(
    record: PlanRecord,
    mother_id: int,
    route: MotherRouteModel,
    speed_m_s: float,
    mother: _Track,
    thresholds: MonitorThresholds,
) -> MotherExecution | None:
    """Her latest sample against her planned route, once the plan has begun (before it, the route's start is
    still ahead of her)."""
    times, east, north, _heading = mother
    if not len(times) or record.epoch_utc_s is None or times[-1] < record.epoch_utc_s:
        return None
    deviation = path_deviation(
        path_from_model(route),
        speed_m_s,
        float(times[-1]) - record.epoch_utc_s,
        float(east[-1]),
        float(north[-1]),
    )
    return MotherExecution(
        system_id=mother_id,
        on_route=thresholds.mother_on_route(deviation),
        along_track_time_error_s=deviation.along_track_time_s,
        cross_track_now_m=deviation.cross_track_m,
    )


@dataclass(frozen=True)
class LineageExecution:
    """The execution of the active plan and of the plans it replaced, as one swarm: each UAV by the newest plan
    of the lineage that holds it (a replan leaves the UAVs it keeps to the plans before it)."""

    plan_id: str | None  # the active plan; None before any was started
    epoch_utc_s: float | None
    vehicle_time_s: float | None  # the mother's clock, s from the active plan's epoch
    uavs: tuple[tuple[str, UavExecution], ...]  # (the plan that holds it, its execution), by UAV id
    mother: MotherExecution | None  # her against the active plan's route
    # Several mothers: each judged against her route in the active plan (the first is `mother`); one: empty.
    mothers: tuple[MotherExecution, ...] = ()


def lineage_execution(
    records: Sequence[PlanRecord],
    recorder: TrackSource,
    mother_system_id: int,
    vehicles: Mapping[int, VehicleView],
    thresholds: MonitorThresholds,
) -> LineageExecution:
    """records: the active plan first, then the plans it replaced, newest first."""
    watched: list[tuple[str, UavExecution]] = []
    covered: set[int] = set()
    vehicle_time_s: float | None = None
    mother: MotherExecution | None = None
    mothers: tuple[MotherExecution, ...] = ()
    for index, record in enumerate(records):
        if record.epoch_utc_s is not None:
            report = execution_report(record, recorder, mother_system_id, vehicles, thresholds)
            if index == 0:
                vehicle_time_s, mother = report.vehicle_time_s, report.mother
                mothers = tuple(report.mothers or ())
            watched.extend((record.id, uav) for uav in report.uavs if uav.id not in covered)
        covered |= {entry.id for entry in record.plan.uavs}
    return LineageExecution(
        plan_id=records[0].id if records else None,
        epoch_utc_s=records[0].epoch_utc_s if records else None,
        vehicle_time_s=vehicle_time_s,
        uavs=tuple(sorted(watched, key=lambda held: held[1].id)),
        mother=mother,
        mothers=mothers,
    )
