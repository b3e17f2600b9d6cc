"""Before the plan's epoch a UAV is not on its path yet: it is `awaiting_epoch`, judged only on its capture and
its link, and from the epoch on by the same rules as ever. Closed-form: the hand-made plan's UAV 1 (system id
11) starts its path at (20 km, 0) heading east at the epoch (a left loop of radius 2122 m, centred 2122 m north
of the start); before it, it flies its own track, straight north into that start from 40 km south of it, at
right angles to its path, as a UAV whose pre-plan track turned does."""

from __future__ import annotations

import dataclasses
import math

import pytest

from gcs.convert import path_from_model
from gcs.scenario_io import parse_scenario
from gcs.services.events import EventLog
from gcs.services.execution import execution_report
from gcs.services.fleet_link import CaptureReport, TrackSample
from gcs.services.live_problem import frame_of
from gcs.services.monitor import MonitorThresholds, PathDeviation, monitor_state, path_deviation
from gcs.services.watcher import ExecutionWatcher
from tests.gcs.conftest import hand_made_scenario_data
from tests.gcs.flight_tracks import EPOCH_UTC_S, plan_record
from tests.gcs.service_helpers import view

LEAD_TIME_S = 400.0
MOTHER_ID = 200
UAV_ID, UAV_SYSTEM_ID = 1, 11
UAV_SPEED_M_S = 100.0
THRESHOLDS = MonitorThresholds()


@pytest.fixture(scope="module")
def record():
    made = plan_record(parse_scenario(hand_made_scenario_data()), LEAD_TIME_S)
    entry = next(e for e in made.plan.uavs if e.id == UAV_ID)
    assert entry.recovered and entry.path is not None
    start = entry.path.start
    assert (start.east_m, start.north_m, start.heading_deg) == (20_000.0, 0.0, 90.0)
    return made


def straight_north(t: float) -> tuple[float, float]:
    """Into the path's start from the south (40 km south of it when the plan is made), and on past it: never on
    the path."""
    return 20_000.0, UAV_SPEED_M_S * t


def on_the_path_from_the_epoch(record):
    """Straight north into the start before the epoch, then on its planned path."""
    entry = next(e for e in record.plan.uavs if e.id == UAV_ID)
    path = path_from_model(entry.path)

    def where(t: float) -> tuple[float, float]:
        if t < 0:
            return straight_north(t)
        at = path.sample([UAV_SPEED_M_S * t])
        return float(at.east_m[0]), float(at.north_m[0])

    return where


class _Flying:
    """The recorder's view, once a second from the plan's making (epoch - lead) to now_s: the mother east on her
    route (straight back along it before the epoch), UAV 1 at where(t)."""

    def __init__(self, record, now_s: float, where, captured_s: float | None = None):
        frame = frame_of(record.plan.origin)
        self._tracks: dict[int, list[TrackSample]] = {MOTHER_ID: [], UAV_SYSTEM_ID: []}
        self._captures = [] if captured_s is None else [CaptureReport(UAV_SYSTEM_ID, EPOCH_UTC_S + captured_s, "x")]
        for step in range(int(now_s + LEAD_TIME_S) + 1):
            t = step - LEAD_TIME_S
            (uav_east_m, uav_north_m), (next_east_m, next_north_m) = where(t), where(t + 1.0)
            uav_heading_deg = math.degrees(math.atan2(next_east_m - uav_east_m, next_north_m - uav_north_m)) % 360.0
            for system_id, (east_m, north_m), heading_deg in (
                (MOTHER_ID, (150.0 * t, 0.0), 90.0),
                (UAV_SYSTEM_ID, (uav_east_m, uav_north_m), uav_heading_deg),
            ):
                lat_deg, lon_deg, _ = frame.to_geodetic(east_m, north_m)
                speed = 150.0 if system_id == MOTHER_ID else UAV_SPEED_M_S
                self._tracks[system_id].append(TrackSample(EPOCH_UTC_S + t, lat_deg, lon_deg, heading_deg, speed))

    def track(self, system_id, since_utc_s=-math.inf):
        return [s for s in self._tracks.get(system_id, []) if s.utc_s >= since_utc_s]

    def captures(self):
        return self._captures

    def vehicle_now_utc_s(self, system_id):
        return self._tracks[MOTHER_ID][-1].utc_s


def _uav(record, flying, mode: str = "AUTO", stale: bool = False):
    vehicles = {UAV_SYSTEM_ID: dataclasses.replace(view(UAV_SYSTEM_ID), mode=mode, stale=stale)}
    report = execution_report(record, flying, MOTHER_ID, vehicles, THRESHOLDS)
    return next(u for u in report.uavs if u.id == UAV_ID)


@pytest.mark.parametrize("now_s", [-390.0, -200.0, -6.0])
def test_a_uav_flying_straight_to_its_start_before_the_epoch_is_awaiting_it_not_off_plan(record, now_s):
    uav = _uav(record, _Flying(record, now_s, straight_north))
    assert uav.state == "awaiting_epoch" and uav.status == "pending"
    # No figure against a path it is not on yet.
    assert uav.along_track_time_error_s is None and uav.cross_track_now_m is None
    # What the rule of the epoch on would say there (the false alarm): 100 m/s * |t| to the right of the start
    # heading, beyond the off-plan 500 m.
    entry = next(e for e in record.plan.uavs if e.id == UAV_ID)
    assert entry.path is not None
    judged = path_deviation(path_from_model(entry.path), UAV_SPEED_M_S, now_s, *straight_north(now_s))
    assert judged.cross_track_m == pytest.approx(-UAV_SPEED_M_S * now_s, abs=1e-6)
    assert (
        monitor_state(captured=False, missed=False, stale=False, mode="AUTO", deviation=judged, thresholds=THRESHOLDS)
        == "off_plan"
    )


def test_before_the_epoch_its_mode_is_not_judged_but_its_link_is(record):
    flying = _Flying(record, -100.0, straight_north)
    # Uploaded without start (or its upload not reached yet), it still flies its own mission in its own mode.
    assert _uav(record, flying, mode="LOITER").state == "awaiting_epoch"
    assert _uav(record, flying, stale=True).state == "lost"


def test_from_the_epoch_on_the_same_rules_as_before(record):
    # 10 s after the epoch, still going north: 1000 m north of the start, inside the loop, whose nearest point is
    # the start: 1000 m to its left (cross -1000 m), 10 s behind the plan's 1000 m along it. To 1 cm across (the
    # samples go through latitude and longitude) and 0.05 s along: the projection is refined on the chord to the
    # path's next 10 m sample, which turns 0.27 deg, so 1000 m off it projects 2.4 m along.
    off = _uav(record, _Flying(record, 10.0, straight_north))
    assert off.state == "off_plan"
    assert off.cross_track_now_m == pytest.approx(-1000.0, abs=0.01)
    assert off.along_track_time_error_s == pytest.approx(-10.0, abs=0.05)
    assert off.state == monitor_state(
        captured=False,
        missed=False,
        stale=False,
        mode="AUTO",
        deviation=PathDeviation(off.along_track_time_error_s, off.cross_track_now_m),
        thresholds=THRESHOLDS,
    )
    on_path = _Flying(record, 10.0, on_the_path_from_the_epoch(record))
    on = _uav(record, on_path)
    assert on.state == "on_track"
    assert (on.along_track_time_error_s, on.cross_track_now_m) == pytest.approx((0.0, 0.0), abs=0.01)
    assert _uav(record, on_path, mode="LOITER").state == "off_plan"


def test_a_capture_report_is_a_capture_before_the_epoch_too(record):
    assert _uav(record, _Flying(record, -50.0, straight_north, captured_s=-60.0)).state == "captured"


def test_the_watcher_says_nothing_while_the_swarm_awaits_the_epoch_and_begins_on_track(record):
    def deviations(where) -> list[tuple[str | None, str]]:
        log = EventLog(None)
        flying = {"now": _Flying(record, -300.0, where)}

        class Tracks:
            def __getattr__(self, name):
                return getattr(flying["now"], name)

        vehicles = {UAV_SYSTEM_ID: view(UAV_SYSTEM_ID)}
        watcher = ExecutionWatcher(log, lambda: vehicles, Tracks(), lambda: [record], MOTHER_ID, THRESHOLDS)
        for now_s in (-300.0, -100.0, -1.0, 5.0, 20.0):
            flying["now"] = _Flying(record, now_s, where)
            watcher.check()
        return [
            (e.data["previous"], e.data["state"])
            for e in log.after(0)
            if e.kind == "deviation" and e.data["uav_id"] == UAV_ID
        ]

    # Awaiting the epoch, then on its path from it: as planned, no news.
    assert deviations(on_the_path_from_the_epoch(record)) == []
    # Not on its path at the epoch: off_plan from the first look after it, news once.
    assert deviations(straight_north) == [("awaiting_epoch", "off_plan")]
