"""Live state -> scenario at the epoch, against closed-form geometry: straight-line prediction, the mother
moved along her route, the route cut at that point, and the refusals that name vehicles."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gcs.api.models import LivePlanRequest
from gcs.schemas import OriginModel
from gcs.services.execution import _lateral_offset_m, _segment_minimum, planned_instant_error
from gcs.services.live_problem import (
    LiveStateError,
    RouteTrackingError,
    build_live_scenario,
    frame_of,
    predict_straight,
    recovered_uav_reasons,
)
from planner.path import Path, Pose, Segment
from tests.gcs.service_helpers import ROLE_MOTHER, view

ORIGIN = OriginModel(lat_deg=45.0, lon_deg=7.0, alt_m=0.0)
EAST_LINE = Path(Pose(0.0, 0.0, 0.0), (Segment.line(300_000.0),))


def test_prediction_holds_the_course():
    assert predict_straight(10.0, 20.0, 90.0, 100.0, 10.0) == pytest.approx((1010.0, 20.0))
    assert predict_straight(10.0, 20.0, 0.0, 100.0, 10.0) == pytest.approx((10.0, 1020.0))
    east, north = predict_straight(0.0, 0.0, 225.0, 50.0, 2.0)
    assert (east, north) == pytest.approx((-100.0 / math.sqrt(2), -100.0 / math.sqrt(2)))


def _at(frame, east_m: float, north_m: float) -> tuple[float, float]:
    lat, lon, _ = frame.to_geodetic(east_m, north_m)
    return float(lat), float(lon)


def _live_in_10_s(vehicles, **request):
    """The live scenario 10 s ahead, from these vehicles, on EAST_LINE."""
    plan_request = LivePlanRequest(source="live", lead_time_s=10.0, origin=ORIGIN, **request)
    return build_live_scenario(plan_request, vehicles, 250, EAST_LINE, 150.0, ORIGIN, 30.0, 3.0)


def _mother_at(frame, east_m: float, north_m: float, heading_deg: float = 90.0):
    """The mother (system 250) at 150 m/s, reported at vehicle time 1000 s."""
    lat, lon = _at(frame, east_m, north_m)
    return view(
        250, role=ROLE_MOTHER, lat_deg=lat, lon_deg=lon, heading_deg=heading_deg, speed_m_s=150.0, pose_utc_s=1000.0
    )


def _uav_at(frame, system_id: int, east_m: float, north_m: float, **state):
    """A UAV flying north at 100 m/s, reported at vehicle time 1000 s unless `state` says otherwise."""
    lat, lon = _at(frame, east_m, north_m)
    return view(
        system_id,
        **({"lat_deg": lat, "lon_deg": lon, "heading_deg": 0.0, "speed_m_s": 100.0, "pose_utc_s": 1000.0} | state),
    )


def test_live_scenario_at_the_epoch():
    frame = frame_of(ORIGIN)
    vehicles = {250: _mother_at(frame, 1500.0, 0.0), 7: _uav_at(frame, 7, 20_000.0, 3000.0, pose_utc_s=1002.0)}
    request = LivePlanRequest(source="live", lead_time_s=60.0, origin=ORIGIN)
    live = build_live_scenario(request, vehicles, 250, EAST_LINE, 150.0, OriginModel(), 30.0, 3.0)
    assert live.epoch_utc_s == pytest.approx(1062.0)  # newest report + lead time
    scenario = live.scenario
    start = scenario.mother.route.start
    # The mother flies 150 m/s for 62 s from 1500 m along her line.
    assert start.east_m == pytest.approx(1500.0 + 150.0 * 62.0, abs=0.01)
    assert start.north_m == pytest.approx(0.0, abs=0.01) and start.heading_deg == pytest.approx(90.0)
    assert scenario.mother.route.length_m == pytest.approx(300_000.0 - 1500.0 - 150.0 * 62.0, abs=0.01)
    (uav,) = scenario.uavs
    assert (uav.id, uav.system_id) == (7, 7)
    # The UAV flies north at 100 m/s for 60 s.
    assert uav.east_m == pytest.approx(20_000.0, abs=0.01) and uav.north_m == pytest.approx(3000.0 + 6000.0, abs=0.01)
    assert scenario.origin == ORIGIN


def test_prediction_follows_the_course_over_ground_not_the_heading():
    # Crabbing in a crosswind: nose at 90 deg, but the aircraft moves along 80 deg.
    frame = frame_of(ORIGIN)
    vehicles = {250: _mother_at(frame, 1500.0, 0.0), 7: _uav_at(frame, 7, 0.0, 0.0, heading_deg=90.0, course_deg=80.0)}
    live = _live_in_10_s(vehicles)
    (uav,) = live.scenario.uavs
    assert uav.heading_deg == pytest.approx(80.0)
    assert uav.east_m == pytest.approx(1000.0 * math.sin(math.radians(80.0)), abs=0.5)
    assert uav.north_m == pytest.approx(1000.0 * math.cos(math.radians(80.0)), abs=0.5)


def test_refusals_name_the_vehicles():
    vehicles = {1: view(1), 2: view(2, age_s=9.0), 250: view(250, role=ROLE_MOTHER)}
    named = LivePlanRequest(source="live", uav_ids=[1, 2])
    with pytest.raises(LiveStateError) as caught:
        build_live_scenario(named, vehicles, 250, EAST_LINE, 150.0, ORIGIN, 30.0, 3.0)
    assert caught.value.stale == (2,) and caught.value.missing == ()
    request = LivePlanRequest(source="live")
    only_stale = {2: view(2, age_s=9.0), 250: view(250, role=ROLE_MOTHER)}
    with pytest.raises(LiveStateError, match="every UAV heard is stale") as caught:
        build_live_scenario(request, only_stale, 250, EAST_LINE, 150.0, ORIGIN, 30.0, 3.0)
    assert caught.value.stale == (2,)
    with pytest.raises(LiveStateError) as caught:
        build_live_scenario(request, {1: view(1)}, 250, EAST_LINE, 150.0, ORIGIN, 30.0, 3.0)
    assert caught.value.missing == (250,) and "mother 250" in str(caught.value)
    with pytest.raises(LiveStateError, match="no UAV has been heard"):
        build_live_scenario(request, {250: view(250, role=ROLE_MOTHER)}, 250, EAST_LINE, 150.0, ORIGIN, 30.0, 3.0)


def test_a_stale_uav_blocks_only_plans_that_name_it():
    # A one-off spoofed HEARTBEAT (UAV 77, no position) and a UAV gone quiet (UAV 2) stay in the registry until
    # they expire; a plan that names no UAVs plans the fresh one and says whom it left out.
    frame = frame_of(ORIGIN)
    vehicles = {
        250: _mother_at(frame, 1500.0, 0.0),
        1: _uav_at(frame, 1, 20_000.0, 3000.0),
        2: _uav_at(frame, 2, 20_000.0, 3000.0, pose_utc_s=990.0, age_s=9.0),
        77: view(77, has_pose=False, pose_utc_s=None),
    }
    live = _live_in_10_s(vehicles)
    assert [uav.id for uav in live.scenario.uavs] == [1]
    assert "left out" in live.scenario.description and "UAV 2" in live.scenario.description
    assert "UAV 77" in live.scenario.description


def test_a_mother_off_or_against_her_route_is_refused():
    frame = frame_of(ORIGIN)
    request = LivePlanRequest(source="live", lead_time_s=10.0, origin=ORIGIN)
    for east_m, north_m, heading_deg, message in ((1500.0, 0.0, 270.0, "against"), (1500.0, 5000.0, 90.0, "5000 m")):
        vehicles = {250: _mother_at(frame, east_m, north_m, heading_deg), 7: _uav_at(frame, 7, 20_000.0, 3000.0)}
        with pytest.raises(RouteTrackingError, match=message):
            build_live_scenario(request, vehicles, 250, EAST_LINE, 150.0, ORIGIN, 30.0, 3.0)


def test_closest_approach_between_samples():
    # Relative track passing 30 m abeam between two samples 200 m apart: the minimum is between them.
    assert _segment_minimum(np.array([-100.0, 100.0]), np.array([30.0, 30.0])) == pytest.approx(30.0)
    assert _segment_minimum(np.array([-300.0, -100.0]), np.array([0.0, 0.0])) == pytest.approx(100.0)


def test_lateral_offset_across_the_mother_heading():
    # Mother heading east (compass 90): the offset across her track is the north component.
    assert _lateral_offset_m(-100.0, 30.0, 90.0) == pytest.approx(30.0)
    # Heading north: the east component.
    assert _lateral_offset_m(-12.0, -95.0, 0.0) == pytest.approx(12.0)
    # Heading north-east: a point straight behind her has no offset.
    assert _lateral_offset_m(-70.0, -70.0, 45.0) == pytest.approx(0.0, abs=1e-9)


def test_recovered_uavs_are_known_by_capture_report_disarm_or_standby():
    vehicles = {
        1: view(1),
        2: view(2),
        3: view(3, armed=False),
        4: view(4, system_status=3),  # MAV_STATE_STANDBY
        250: view(250, role=ROLE_MOTHER, armed=False),  # the mother is never a recovered UAV
    }
    assert recovered_uav_reasons(vehicles, captured_system_ids=[2]) == {
        2: "capture reported",
        3: "disarmed",
        4: "in STANDBY",
    }


def test_a_live_replan_leaves_recovered_uavs_out_unless_named():
    frame = frame_of(ORIGIN)
    vehicles = {250: _mother_at(frame, 1500.0, 0.0)}
    for sid in (1, 2, 3):
        vehicles[sid] = _uav_at(frame, sid, 20_000.0 + 3000.0 * sid, 3000.0)
    recovered = {2: "capture reported", 3: "disarmed"}
    request = LivePlanRequest(source="live", lead_time_s=10.0, origin=ORIGIN)
    live = build_live_scenario(request, vehicles, 250, EAST_LINE, 150.0, ORIGIN, 30.0, 3.0, recovered)
    assert [uav.id for uav in live.scenario.uavs] == [1]
    assert "already recovered or committed: UAV 2 (capture reported), UAV 3 (disarmed)" in live.scenario.description
    # Named, a UAV is planned as asked: one relaunched after its capture.
    named = LivePlanRequest(source="live", lead_time_s=10.0, origin=ORIGIN, uav_ids=[1, 2])
    live = build_live_scenario(named, vehicles, 250, EAST_LINE, 150.0, ORIGIN, 30.0, 3.0, recovered)
    assert [uav.id for uav in live.scenario.uavs] == [1, 2]
    assert "UAV 2" not in live.scenario.description and "UAV 3 (disarmed)" in live.scenario.description


def test_a_swarm_all_recovered_is_409_saying_so():
    vehicles = {1: view(1, armed=False), 250: view(250, role=ROLE_MOTHER)}
    with pytest.raises(LiveStateError, match=r"every UAV heard is already recovered \(UAV 1 \(disarmed\)\)"):
        build_live_scenario(
            LivePlanRequest(source="live"), vehicles, 250, EAST_LINE, 150.0, ORIGIN, 30.0, 3.0, {1: "disarmed"}
        )


def _eastward_track(until_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A UAV flying east at 100 m/s along north = 0, sampled every second from t = 0."""
    times = np.arange(0.0, until_s + 0.5, 1.0)
    return times, 100.0 * times, np.zeros_like(times), np.full_like(times, 100.0)


def test_the_error_at_the_planned_instant_splits_along_and_across_the_mothers_heading():
    # At t = 10 s the UAV is at (1000, 0); the planned point is 5 m ahead and 3 m north of it. The mother
    # flies east, so north is to her left: the UAV is 5 m behind (along -5) and 3 m to her right (+3).
    error = planned_instant_error(_eastward_track(20.0), None, 10.0, 1005.0, 3.0, 90.0)
    assert error is not None
    assert (error.along_track_m, error.cross_track_m) == pytest.approx((-5.0, 3.0))
    assert error.distance_m == pytest.approx(math.hypot(5.0, 3.0))
    # Heading north instead, the same offsets turn: east of the track is her right.
    error = planned_instant_error(_eastward_track(20.0), None, 10.0, 1000.0, -4.0, 0.0)
    assert (error.along_track_m, error.cross_track_m) == pytest.approx((4.0, 0.0))


def test_a_capture_just_before_the_planned_instant_carries_the_last_velocity_on():
    # Captured at 8 s (the samples after it ride on the mother and are ignored): carried on to 10 s.
    track = _eastward_track(20.0)
    error = planned_instant_error(track, 8.0, 10.0, 1000.0, 0.0, 90.0)
    assert error is not None and error.distance_m == pytest.approx(0.0, abs=1e-9)
    # More than 10 s short of the instant, or an instant before the track: no figure rather than a guess.
    assert planned_instant_error(track, 8.0, 19.0, 1900.0, 0.0, 90.0) is None
    assert planned_instant_error(track, None, -1.0, 0.0, 0.0, 90.0) is None


def test_a_final_approach_on_an_arc_is_carried_on_along_the_arc():
    # A left turn of radius 2 km at 100 m/s around (0, 0), starting due north of it heading west (compass 270):
    # captured at 8 s, the planned instant 10.5 s later is on the same circle, where a straight line misses by
    # v^2 t^2 / 2R = 5 * 2.5^2 = 15.6 m.
    radius_m, speed_m_s = 2000.0, 100.0
    times = np.arange(0.0, 20.5, 1.0)
    angle = math.pi / 2 + speed_m_s / radius_m * times  # math angle of the position, counter-clockwise
    track = (times, radius_m * np.cos(angle), radius_m * np.sin(angle), np.full_like(times, speed_m_s))
    planned_s = 10.5
    point_angle = math.pi / 2 + speed_m_s / radius_m * planned_s
    point = (radius_m * math.cos(point_angle), radius_m * math.sin(point_angle))
    error = planned_instant_error(track, 8.0, planned_s, point[0], point[1], 270.0)
    assert error is not None and error.distance_m < 0.05


def test_reports_from_after_the_vehicles_clock_now_are_another_flights():
    # A simulator restarted faster than real time into a kept database: the kept capture and samples are
    # stamped later than the clock now, so they are not this flight's.
    from gcs.services.execution import _ThisFlight
    from gcs.services.fleet_link import CaptureReport, TrackSample

    class Kept:
        def track(self, system_id, since_utc_s=-math.inf):
            return [
                TrackSample(utc_s=t, lat_deg=45.0, lon_deg=7.0, heading_deg=0.0, ground_speed_m_s=100.0)
                for t in (990.0, 1000.0, 1004.0, 2000.0)
            ]

        def captures(self):
            return [
                CaptureReport(system_id=7, utc_s=1003.0, text="captured"),
                CaptureReport(system_id=7, utc_s=1800.0, text="captured"),
            ]

        def vehicle_now_utc_s(self, system_id):
            return 1000.0

    flight = _ThisFlight(Kept(), now_utc_s=1000.0)
    assert [s.utc_s for s in flight.track(7)] == [990.0, 1000.0, 1004.0]
    assert [c.utc_s for c in flight.captures()] == [1003.0]
    assert [c.utc_s for c in _ThisFlight(Kept(), now_utc_s=None).captures()] == [1003.0, 1800.0]


def test_a_replan_keeps_the_recoveries_on_final_approach_committed():
    from types import SimpleNamespace

    from gcs.services.live_problem import committed_recoveries

    # Epoch 1000 s; planned recoveries at +30 s (UAV 1), +55 s (UAV 2), +200 s (UAV 3), +5 s (UAV 4, captured),
    # UAV 5 overdue at -20 s, UAV 6 not recovered. The clock says 1000 s: UAVs 1 and 2 are within 60 s.
    planned = ((1, 30.0), (2, 55.0), (3, 200.0), (4, 5.0), (5, -20.0), (6, None))
    uavs = [SimpleNamespace(id=uid, system_id=None, recovered=t is not None, recovery_time_s=t) for uid, t in planned]
    record = SimpleNamespace(epoch_utc_s=1000.0, plan=SimpleNamespace(uavs=uavs))
    vehicles = {uid: view(uid, pose_utc_s=1000.0) for uid, _ in planned}
    committed = committed_recoveries(record, vehicles, {4: "capture reported"}, commit_window_s=60.0)
    assert committed == {1: 1030.0, 2: 1055.0}
    assert committed_recoveries(record, vehicles, {}, commit_window_s=0.0) == {}
    assert committed_recoveries(SimpleNamespace(epoch_utc_s=None, plan=record.plan), vehicles, {}, 60.0) == {}
