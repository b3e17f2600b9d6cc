"""Injected faults (the scenario's `events`), stepped in process against known answers, and their validation.

The simulator is built (its sockets bound on loopback, free ports) but never talked to: step() is called
directly, so simulated time is exact. Scenario: UAVs at 20 m/s with the planner's R = 100 m (so the LOITER
circle is 100 m, clockwise, centre abeam right); the mother at 30 m/s from (0, -3000) heading east.
"""

from __future__ import annotations

import math

import pytest

from planner.path import Path, Pose, Segment
from sim import mission_items as mi
from sim.aircraft import MODE_AUTO, MODE_LOITER
from sim.config import SimConfig
from sim.errors import ConfigError, ScenarioError
from sim.route_mission import route_to_mission
from sim.scenario import parse_scenario
from sim.simulator import Simulator
from tests.sim.helpers import ORIGIN, nav_item, scenario_document

DT_S = 0.1


def fly_until(simulator: Simulator, time_s: float, each_step=None) -> None:
    """Step until simulated time_s (bounded: time_s / step_s steps)."""
    for _ in range(round((time_s - simulator.time_s) / DT_S)):
        simulator.step()
        if each_step is not None:
            each_step(simulator)


def faults(simulator: Simulator) -> list[tuple[str, int, float]]:
    return [(e.kind, e.uav_id, round(e.time_s, 6)) for e in simulator.recovery.events]


def test_uav_loiter_circles_for_its_duration_then_resumes_its_mission_in_auto(build):
    document = scenario_document(uavs=((1, 0.0, 0.0, 0.0),))
    document["events"] = [{"kind": "uav_loiter", "at_s": 10, "uav_id": 1, "duration_s": 20}]
    simulator = build(document)
    uav = simulator.aircraft[1]
    uav.navigator.replace_mission((nav_item(0, mi.NAV_WAYPOINT, 0.0, 3000.0),))
    modes: list[tuple[float, int, float, float]] = []
    fly_until(simulator, 60.0, lambda s: modes.append((s.time_s, uav.mode, uav.state.east_m, uav.state.north_m)))
    # North at 20 m/s: LOITER entered at (0, 200) heading north, so the circle's centre is (100, 200).
    for time_s, mode, east_m, north_m in modes:
        if time_s <= 10.0 + 1e-9 or time_s > 30.0 + 1e-9:
            assert mode == MODE_AUTO, time_s
        else:
            assert mode == MODE_LOITER, time_s
            assert math.hypot(east_m - 100.0, north_m - 200.0) == pytest.approx(100.0, abs=1.0)
    assert faults(simulator) == [("uav_loiter", 1, 10.0), ("uav_loiter_end", 1, 30.0)]
    # Back in AUTO it restarts its waypoint leg from where it was (ArduPilot's resume): 30 s later it is on the
    # line from there to (0, 3000), heading for the waypoint.
    _, _, east_at_end, north_at_end = next(row for row in modes if row[0] == pytest.approx(30.0))
    assert math.hypot(east_at_end - 100.0, north_at_end - 200.0) == pytest.approx(100.0, abs=1.0)
    line_east, line_north = 0.0 - east_at_end, 3000.0 - north_at_end
    cross_track_m = (
        line_east * (uav.state.north_m - north_at_end) - line_north * (uav.state.east_m - east_at_end)
    ) / math.hypot(line_east, line_north)
    assert abs(cross_track_m) < 5.0
    bearing_to_waypoint = math.atan2(3000.0 - uav.state.north_m, 0.0 - uav.state.east_m)
    assert abs(math.remainder(uav.state.heading_rad - bearing_to_waypoint, 2 * math.pi)) < math.radians(5.0)
    assert uav.navigator.current_seq == 0 and not uav.navigator.finished


def test_loiter_end_leaves_a_mode_a_ground_station_set_meanwhile(build):
    document = scenario_document()
    document["events"] = [{"kind": "uav_loiter", "at_s": 5, "uav_id": 1, "duration_s": 10}]
    simulator = build(document)
    fly_until(simulator, 8.0)
    simulator.aircraft[1].set_mode(7)  # CRUISE, as a ground station's SET_MODE
    fly_until(simulator, 20.0)
    assert simulator.aircraft[1].mode == 7
    assert "mode left as it is (CRUISE)" in simulator.recovery.events[-1].reason


def test_mother_reroute_replaces_her_route_from_her_pose_and_her_mission(build):
    document = scenario_document(uavs=((1, 0.0, 3000.0, 0.0),))
    segments = [
        {"kind": "line", "length_m": 1000},
        {"kind": "arc", "length_m": 0.5 * math.pi * 500, "radius_m": 500, "turn": "right"},
        {"kind": "line", "length_m": 4000},
    ]
    document["events"] = [{"kind": "mother_reroute", "at_s": 50, "segments": segments}]
    simulator = build(document)
    mother = simulator.mother
    fly_until(simulator, 50.0)
    pose = mother.state
    assert (pose.east_m, pose.north_m) == pytest.approx((1500.0, -3000.0), abs=0.5)  # 50 s east at 30 m/s
    simulator.step()
    expected_route = Path(
        Pose(pose.east_m, pose.north_m, pose.heading_rad),
        (Segment.line(1000.0), Segment.arc(500.0, -math.pi / 2), Segment.line(4000.0)),
    )
    assert mother.navigator.mission == route_to_mission(expected_route, 30.0, 100.0, ORIGIN)
    assert mother.navigator.current_seq == 2  # the first leg's end: she starts where she is
    # 1000 m east, a right quarter turn of 500 m, then south: at 50 + (1000 + 785.4 + 1000) / 30 s she is
    # 1000 m down the last leg.
    fly_until(simulator, 50.0 + (1000.0 + 0.5 * math.pi * 500.0 + 1000.0) / 30.0)
    assert (mother.state.east_m, mother.state.north_m) == pytest.approx((3000.0, -4500.0), abs=15.0)
    assert faults(simulator) == [("mother_reroute", 250, 50.0)]


def test_capture_failed_logs_a_reason_and_the_uav_flies_on(build):
    # As in the capture test: UAV 1 600 m ahead of the mother on her line, captured at t = 50 s without the fault.
    document = scenario_document(uavs=((1, 600.0, -3000.0, 90.0),), service_time_s=30.0)
    document["events"] = [{"kind": "capture_failed", "at_s": 0, "uav_id": 1}]
    simulator = build(document)
    fly_until(simulator, 150.0)
    events = simulator.recovery.events
    assert [e.kind for e in events] == ["capture_failed"]
    failed = events[0]
    assert failed.uav_id == 1 and failed.time_s == pytest.approx(50.0, abs=0.15)
    assert failed.miss_distance_m == pytest.approx(100.0, abs=1.5) and "capture_failed" in failed.reason
    uav = simulator.aircraft[1]
    assert not uav.captured and uav.armed and uav.state.speed_m_s == 20.0
    assert uav.state.east_m == pytest.approx(600.0 + 20.0 * 150.0, abs=0.5)  # still holding its course


def test_capture_failed_after_a_capture_changes_nothing(build):
    document = scenario_document(uavs=((1, 600.0, -3000.0, 90.0),), service_time_s=30.0)
    document["events"] = [{"kind": "capture_failed", "at_s": 60, "uav_id": 1}]
    simulator = build(document)
    fly_until(simulator, 80.0)
    assert [e.kind for e in simulator.recovery.events] == ["capture"]
    assert simulator.aircraft[1].captured


def test_uav_join_adds_uavs_at_their_time_that_fly_like_the_others(build):
    document = scenario_document(uavs=((1, 0.0, 0.0, 0.0),))
    document["events"] = [
        {"kind": "uav_join", "at_s": 20, "uavs": [{"id": 31, "east_m": 500, "north_m": 0, "heading_deg": 90}]},
        {"kind": "uav_loiter", "at_s": 30, "uav_id": 31, "duration_s": 5},
    ]
    simulator = build(document)
    assert [address.system_ids for address in simulator.addresses()] == [(1, 250, 31)]
    fly_until(simulator, 19.9)
    assert 31 not in simulator.snapshots()
    fly_until(simulator, 20.1)  # joined at the step starting at 20 s, then flew 0.1 s east
    snapshot = simulator.snapshots()[31]
    assert snapshot.time_s == pytest.approx(20.1) and snapshot.state.east_m == pytest.approx(502.0)
    fly_until(simulator, 30.1)
    assert simulator.aircraft[31].mode == MODE_LOITER
    assert faults(simulator) == [("uav_join", 31, 20.0), ("uav_loiter", 31, 30.0)]


def test_joining_uavs_get_ports_after_the_mother_with_port_per_vehicle(build):
    document = scenario_document(uavs=((1, 0.0, 0.0, 0.0), (2, 10.0, 0.0, 0.0)))
    document["events"] = [
        {"kind": "uav_join", "at_s": 5, "uavs": [{"id": 40, "east_m": 0, "north_m": 0, "heading_deg": 0}]}
    ]
    simulator = build(document, port_per_vehicle_base=0)
    assert [address.system_ids for address in simulator.addresses()] == [(1,), (2,), (250,), (40,)]
    assert simulator.links[3].vehicles == {}
    fly_until(simulator, 5.1)
    assert list(simulator.links[3].vehicles) == [40]


def test_events_with_the_same_time_apply_in_the_listed_order(build):
    document = scenario_document()
    document["events"] = [
        {"kind": "uav_join", "at_s": 10, "uavs": [{"id": 2, "east_m": 0, "north_m": 0, "heading_deg": 0}]},
        {"kind": "uav_loiter", "at_s": 10, "uav_id": 2, "duration_s": 1},
    ]
    simulator = build(document)
    fly_until(simulator, 10.1)
    assert faults(simulator) == [("uav_join", 2, 10.0), ("uav_loiter", 2, 10.0)]


def _join(at_s, *ids):
    return {
        "kind": "uav_join",
        "at_s": at_s,
        "uavs": [{"id": uav_id, "east_m": 0, "north_m": 0, "heading_deg": 0} for uav_id in ids],
    }


@pytest.mark.parametrize(
    "events, field, text",
    [
        ({"kind": "uav_loiter"}, "events", "must be a list"),
        ([5], "events[0]", "JSON object"),
        ([{"kind": "crash", "at_s": 1}], "events[0].kind", "must be one of uav_loiter"),
        ([{"at_s": 1}], "events[0].kind", "must be one of"),
        ([{"kind": "capture_failed", "uav_id": 1}], "events[0].at_s", "missing"),
        ([{"kind": "capture_failed", "at_s": -1, "uav_id": 1}], "events[0].at_s", ">= 0"),
        ([{"kind": "capture_failed", "at_s": "soon", "uav_id": 1}], "events[0].at_s", "finite number"),
        ([{"kind": "capture_failed", "at_s": True, "uav_id": 1}], "events[0].at_s", "finite number"),
        ([{"kind": "capture_failed", "at_s": 0, "uav_id": 99}], "events[0].uav_id", "no UAV 99 in the scenario"),
        ([{"kind": "capture_failed", "at_s": 0, "uav_id": 0}], "events[0].uav_id", "1..254"),
        ([{"kind": "capture_failed", "at_s": 0, "uav": 1}], "events[0].uav", "is not a field of a capture_failed"),
        ([{"kind": "uav_loiter", "at_s": 0, "uav_id": 1}], "events[0].duration_s", "finite number"),
        ([{"kind": "uav_loiter", "at_s": 0, "uav_id": 1, "duration_s": 0}], "events[0].duration_s", "positive"),
        (
            [
                {"kind": "uav_loiter", "at_s": 0, "uav_id": 1, "duration_s": 100},
                {"kind": "uav_loiter", "at_s": 50, "uav_id": 1, "duration_s": 10},
            ],
            "events[1].at_s",
            "still loitering then, from events[0] (until 100 s)",
        ),
        ([{"kind": "uav_link_loss", "at_s": 0, "uav_id": 1}], "events[0].duration_s", "finite number"),
        (
            [
                {"kind": "uav_link_loss", "at_s": 0, "uav_id": 1, "duration_s": 30},
                {"kind": "uav_link_loss", "at_s": 10, "uav_id": 1, "duration_s": 5},
            ],
            "events[1].at_s",
            "still out of radio contact then, from events[0] (until 30 s)",
        ),
        ([{"kind": "mother_reroute", "at_s": 0}], "events[0].segments", "non-empty list"),
        ([{"kind": "mother_reroute", "at_s": 0, "segments": []}], "events[0].segments", "non-empty list"),
        (
            [{"kind": "mother_reroute", "at_s": 0, "segments": [{"kind": "line", "length_m": -5}]}],
            "events[0].segments[0].length_m",
            ">= 0",
        ),
        (
            [{"kind": "mother_reroute", "at_s": 0, "segments": [{"kind": "arc", "length_m": 5, "radius_m": 9}]}],
            "events[0].segments[0].turn",
            "'left' or 'right'",
        ),
        ([{"kind": "uav_join", "at_s": 0, "uavs": []}], "events[0].uavs", "non-empty list"),
        ([_join(0, 1)], "events[0].uavs[0].id", "UAV 1 is already in the scenario's uavs"),
        ([_join(0, 5), _join(9, 6, 5)], "events[1].uavs[1].id", "already in the UAVs joined by events[0]"),
        ([_join(0, 5, 5)], "events[0].uavs", "unique"),
        ([{"kind": "uav_join", "at_s": 0, "uavs": [{"id": 5, "east_m": 0}]}], "events[0].uavs[0].north_m", "finite"),
        # A UAV is known from the event that joins it on, not before.
        (
            [{"kind": "capture_failed", "at_s": 10, "uav_id": 5}, _join(20, 5)],
            "events[0].uav_id",
            "no UAV 5 in the scenario (or joined before at_s)",
        ),
        (
            [{"kind": "uav_loiter", "at_s": 20, "uav_id": 5, "duration_s": 1}, _join(20, 5)],
            "events[0].uav_id",
            "no UAV 5",
        ),
    ],
)
def test_every_event_error_names_its_field(events, field, text):
    document = scenario_document()
    document["events"] = events
    with pytest.raises(ScenarioError) as error:
        parse_scenario(document)
    assert error.value.field == field
    assert text in str(error.value)


def test_a_link_loss_and_a_loiter_may_overlap_on_one_uav():
    document = scenario_document()
    document["events"] = [
        {"kind": "uav_link_loss", "at_s": 0, "uav_id": 1, "duration_s": 30},
        {"kind": "uav_loiter", "at_s": 10, "uav_id": 1, "duration_s": 5},
    ]
    assert [event.kind for event in parse_scenario(document).events] == ["uav_link_loss", "uav_loiter"]


def test_events_given_apart_are_checked_with_the_scenario_ones_under_their_own_name():
    document = scenario_document()
    document["events"] = [_join(0, 5)]
    scenario = parse_scenario(document, [("--event 1", {"kind": "capture_failed", "at_s": 3, "uav_id": 5})])
    assert [event.kind for event in scenario.events] == ["uav_join", "capture_failed"]
    with pytest.raises(ScenarioError) as error:
        parse_scenario(document, [("--event 1", {"kind": "capture_failed", "at_s": 3, "uav_id": 6})])
    assert error.value.field == "--event 1.uav_id"


def test_a_joining_uav_cannot_take_the_mothers_system_id():
    document = scenario_document()
    document["events"] = [_join(0, 250)]
    with pytest.raises(ConfigError, match="joins in flight"):
        SimConfig(parse_scenario(document))


def test_the_mothers_turn_radius_allows_for_the_reroute_arcs():
    document = scenario_document()  # its route's tightest arc is 400 m
    document["events"] = [
        {
            "kind": "mother_reroute",
            "at_s": 0,
            "segments": [{"kind": "arc", "length_m": 100, "radius_m": 300, "turn": "left"}],
        }
    ]
    assert SimConfig(parse_scenario(document)).mother_turn_radius_m == pytest.approx(0.95 * 300.0)
