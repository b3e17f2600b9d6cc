"""Scenario parsing (tolerant of extra fields, errors name the field), the mother's route mission, captures."""

from __future__ import annotations

import math

import pytest

from planner.path import Path, Pose, Segment
from sim import mission_items as mi
from sim.aircraft import ROLE_MOTHER, Aircraft
from sim.errors import ScenarioError
from sim.guidance import GuidanceTuning
from sim.kinematics import KinematicState, VehicleLimits
from sim.navigator import Navigator
from sim.recovery import CaptureRules, RecoveryMonitor, closest_approach, load_event_log
from sim.route_mission import route_to_mission
from sim.scenario import parse_scenario
from tests.sim.helpers import ORIGIN, local_position, scenario_document


def test_scenario_reads_the_fields_it_needs_and_ignores_the_rest():
    scenario = parse_scenario(scenario_document(uavs=((3, 10.0, 20.0, 90.0), (7, 0.0, 0.0, 180.0))))
    assert [u.uav_id for u in scenario.uavs] == [3, 7]
    assert scenario.uav_turn_radius_m == 100.0
    assert scenario.origin == ORIGIN
    route = scenario.mother_route
    assert route.start.heading_rad == pytest.approx(0.0)  # compass 90 = east
    assert route.segments[1].curvature_per_m == pytest.approx(1 / 400.0)  # left turn is positive
    assert route.length_m == pytest.approx(5000.0 + 0.5 * math.pi * 400.0)


@pytest.mark.parametrize(
    "mutate, field",
    [
        (lambda d: d["uavs"][0].pop("north_m"), "uavs[0].north_m"),
        (lambda d: d["uavs"][0].update(id=0), "uavs[0].id"),
        (lambda d: d["mother"]["route"]["segments"][1].update(turn="up"), "mother.route.segments[1].turn"),
        (lambda d: d["uav"].update(speed_m_s=-1), "uav.speed_m_s"),
        (lambda d: d.update(recovery=5), "recovery"),
        (lambda d: d["mother"].update(speed_m_s=1e-300), "mother.speed_m_s"),
        (lambda d: d["uav"].update(speed_m_s=3e8), "uav.speed_m_s"),
        (lambda d: d["mother"].update(system_id=250.5), "mother.system_id"),
    ],
)
def test_scenario_errors_name_the_field(mutate, field):
    document = scenario_document()
    mutate(document)
    with pytest.raises(ScenarioError) as error:
        parse_scenario(document)
    assert error.value.field == field


def test_only_the_route_and_the_uavs_are_required_as_in_the_scenario_format():
    from planner.problem import RecoveryParameters

    document = scenario_document()
    minimal = {"mother": {"route": document["mother"]["route"]}, "uavs": document["uavs"]}
    scenario = parse_scenario(minimal)
    defaults = RecoveryParameters()
    assert (scenario.uav_speed_m_s, scenario.uav_turn_radius_m, scenario.mother_speed_m_s, scenario.service_time_s) == (
        defaults.uav_speed_m_s,
        defaults.uav_turn_radius_m,
        defaults.mother_speed_m_s,
        defaults.service_time_s,
    )
    assert scenario.mother_system_id is None
    assert parse_scenario({**minimal, "mother": {**minimal["mother"], "system_id": 250}}).mother_system_id == 250


def test_mother_route_mission_flies_the_route():
    route = Path(Pose(0.0, 0.0, 0.0), (Segment.line(2000.0), Segment.arc(500.0, -1.5 * math.pi), Segment.line(1000.0)))
    items = route_to_mission(route, 30.0, 100.0, ORIGIN)
    assert [item.command for item in items] == [
        mi.DO_CHANGE_SPEED,
        mi.NAV_WAYPOINT,
        mi.NAV_WAYPOINT,
        mi.NAV_ARC_WAYPOINT,
        mi.NAV_ARC_WAYPOINT,
        mi.NAV_WAYPOINT,
    ]
    assert [item.param1 for item in items[3:5]] == pytest.approx([135.0, 135.0])  # right turn = clockwise
    end = route.end
    last = local_position(items[-1].lat_deg, items[-1].lon_deg)
    assert (last.east_m, last.north_m) == pytest.approx((end.east_m, end.north_m), abs=0.02)
    limits = VehicleLimits(0.95 * 500.0)
    mother = Aircraft(
        250,
        ROLE_MOTHER,
        KinematicState(0.0, 0.0, 0.0, 10.0, 100.0),
        limits,
        Navigator(ORIGIN, limits, GuidanceTuning(), 500.0),
    )
    mother.navigator.replace_mission(items)
    samples = route.sample_every(10.0)
    worst_m, t = 0.0, 0.0
    while not mother.navigator.finished and t < 2000:
        mother.step(0.1, t)
        t += 0.1
        worst_m = max(
            worst_m,
            float(
                min(
                    math.hypot(e - mother.state.east_m, n - mother.state.north_m)
                    for e, n in zip(samples.east_m, samples.north_m, strict=True)
                )
            ),
        )
    assert mother.state.speed_m_s == 30.0
    assert mother.navigator.finished
    assert worst_m < 7.0  # sampled every 10 m: half the spacing plus tracking error


def _state(east, north, heading_deg, speed=0.0):
    return KinematicState(east, north, math.radians(heading_deg), speed)


def test_closest_approach_is_found_inside_a_step():
    # UAV passes the mother's position halfway through the step: sampled ends are 50 m away.
    fraction, distance = closest_approach(_state(-50, 0, 0), _state(50, 0, 0), _state(0, 3, 0), _state(0, 3, 0))
    assert fraction == pytest.approx(0.5)
    assert distance == pytest.approx(3.0)


def test_capture_then_mother_busy_then_near_miss_log(tmp_path):
    log = tmp_path / "events.json"
    monitor = RecoveryMonitor(
        CaptureRules(
            capture_radius_m=100.0, heading_tolerance_deg=15.0, near_miss_radius_m=1000.0, service_time_s=60.0
        ),
        log,
    )
    mother = _state(0, 0, 0)
    assert monitor.check(1, _state(-80, 0, 5), _state(-60, 0, 5), mother, mother, 10.0, 0.1)
    # A second UAV at the same place 30 s later: the mother is busy; it leaves without capture.
    assert not monitor.check(2, _state(-50, 0, 0), _state(-40, 0, 0), mother, mother, 40.0, 0.1)
    assert not monitor.check(2, _state(-40, 0, 0), _state(1500, 0, 0), mother, mother, 40.1, 0.1)
    assert not monitor.check(2, _state(1500, 0, 0), _state(1600, 0, 0), mother, mother, 40.2, 0.1)
    # A third one in the zone with a 40 degree heading error.
    assert not monitor.check(3, _state(-90, 0, 40), _state(-80, 0, 40), mother, mother, 200.0, 0.1)
    assert not monitor.check(3, _state(-2000, 0, 40), _state(-2100, 0, 40), mother, mother, 200.1, 0.1)
    events = load_event_log(log)
    assert [(e.kind, e.uav_id) for e in events] == [("capture", 1), ("near_miss", 2), ("near_miss", 3)]
    assert events[0].miss_distance_m == pytest.approx(60.0) and events[0].heading_error_deg == pytest.approx(5.0)
    assert events[1].mother_busy and "mother busy" in events[1].reason
    assert "heading" in events[2].reason and events[2].heading_error_deg == pytest.approx(40.0)
    assert events[0].time_s == pytest.approx(10.1)  # closest at the end of the step
    assert monitor.mother_busy_until_s == pytest.approx(10.1 + 60.0)


def test_positions_beyond_the_local_frame_range_are_still_reported():
    """A vehicle may fly past links.geodesy's 500 km planning guard; its telemetry must not fail."""
    from links.geodesy import GeodeticPoint
    from sim.geodesy import local_to_latlon

    origin = GeodeticPoint(0.0, 0.0, 0.0)
    inside, outside = local_to_latlon(499_000.0, 0.0, origin), local_to_latlon(501_000.0, 0.0, origin)
    metres_per_deg_at_equator = 111_319.49
    assert (outside.lon_deg - inside.lon_deg) * metres_per_deg_at_equator == pytest.approx(2000.0, abs=0.5)


def test_a_route_read_back_from_a_mission_with_its_corner_arcs_is_flown_as_the_route():
    """links.mission_encoding decodes a mission into a route with 1e-13 m arcs of radius 1e-6 m where its legs
    meet (degE7 rounding). Given back to the simulator, they are corners: no zero-length mission items, and
    no 1e-6 m turn radius for the mother (which used to refuse the scenario: 'step_s is too coarse')."""
    from sim.config import SimConfig

    route = Path(Pose(0.0, 0.0, 0.0), (Segment.line(2000.0), Segment.arc(500.0, -1.5 * math.pi), Segment.line(1000.0)))
    with_corners = Path(
        route.start,
        (
            route.segments[0],
            Segment.arc(1e-6, 1.2e-7),
            route.segments[1],
            Segment.arc(1e-6, -0.9e-7),
            route.segments[2],
            Segment.line(0.0),
        ),
    )
    plain_items = route_to_mission(route, 30.0, 100.0, ORIGIN)
    corner_items = route_to_mission(with_corners, 30.0, 100.0, ORIGIN)
    assert [item.command for item in corner_items] == [item.command for item in plain_items]
    for plain, corner in zip(plain_items[1:], corner_items[1:], strict=True):  # after DO_CHANGE_SPEED
        gap = local_position(corner.lat_deg, corner.lon_deg)
        expected = local_position(plain.lat_deg, plain.lon_deg)
        assert math.hypot(gap.east_m - expected.east_m, gap.north_m - expected.north_m) < 1e-3

    document = scenario_document()
    document["mother"]["route"]["segments"][1:1] = [
        {"kind": "arc", "length_m": 1.2e-13, "radius_m": 1e-6, "turn": "left"},
        {"kind": "line", "length_m": 0.0},
    ]
    config = SimConfig(parse_scenario(document))
    assert config.mother_turn_radius_m == pytest.approx(0.95 * 400.0)
