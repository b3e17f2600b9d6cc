"""Flown missions against closed-form geometry (no sockets: the aircraft, navigator and kinematics only).

Vehicle: 20 m/s, own minimum turn radius 95 m (0.95 x the planner's 100 m), step 0.1 s.
Tolerances, stated: on a circle that the vehicle can fly (radius >= its own), the flown radius stays
within 0.5 m and positions match the closed-form circle within 2 m; a square of waypoints is flown
within 0.5 m of the closed-form rounded square (fly-by fillets of 1.05 x the own radius) and finished
within one step of its length over the speed.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.path import Path, Pose, Segment
from sim import mission_items as mi
from sim.aircraft import MODE_CRUISE, MODE_LOITER, ROLE_UAV, Aircraft
from sim.guidance import GuidanceTuning
from sim.kinematics import KinematicState, VehicleLimits, step
from sim.navigator import FLY_BY_RADIUS_FACTOR, ItemReached, Navigator
from tests.sim.helpers import ORIGIN, nav_item, speed_item

SPEED_M_S = 20.0
OWN_RADIUS_M = 95.0
DT_S = 0.1


def make_aircraft(east_m=-200.0, north_m=0.0, heading_rad=0.0):
    limits = VehicleLimits(OWN_RADIUS_M)
    navigator = Navigator(ORIGIN, limits, GuidanceTuning(), default_loiter_radius_m=200.0)
    return Aircraft(1, ROLE_UAV, KinematicState(east_m, north_m, heading_rad, SPEED_M_S, 100.0), limits, navigator)


def fly(aircraft, items, max_time_s=2000.0, until_finished=True):
    """Fly and record (time, east, north, heading, current seq) each step, and where each item was reached."""
    aircraft.navigator.replace_mission(tuple(items))
    rows, reached = [], {}
    t = 0.0
    while t < max_time_s and not (until_finished and aircraft.navigator.finished):
        aircraft.step(DT_S, t)
        t += DT_S
        state = aircraft.state
        rows.append((t, state.east_m, state.north_m, state.heading_rad, aircraft.navigator.current_seq))
        for event in aircraft.drain_events():
            if isinstance(event, ItemReached):
                reached[event.seq] = (t, state.east_m, state.north_m, state.heading_rad)
    return np.array(rows), reached


def test_straight_flight_without_mission_holds_initial_course_exactly():
    aircraft = make_aircraft(0.0, 0.0, math.radians(30.0))
    for index in range(1000):
        aircraft.step(DT_S, index * DT_S)
    expected_m = SPEED_M_S * 100.0
    assert aircraft.state.east_m == pytest.approx(expected_m * math.cos(math.radians(30)), abs=1e-6)
    assert aircraft.state.north_m == pytest.approx(expected_m * math.sin(math.radians(30)), abs=1e-6)


def test_kinematics_clamp_turn_rate_to_the_own_radius_and_integrate_the_arc_exactly():
    limits = VehicleLimits(OWN_RADIUS_M)
    state = KinematicState(0.0, 0.0, 0.0, SPEED_M_S)
    for _ in range(300):
        state = step(state, commanded_turn_rate_rad_s=10.0, commanded_up_m=0.0, limits=limits, dt_s=DT_S)
        assert state.turn_rate_rad_s == pytest.approx(SPEED_M_S / OWN_RADIUS_M)
        # Turning left at the limit from the origin heading east: the centre is (0, R).
        assert math.hypot(state.east_m, state.north_m - OWN_RADIUS_M) == pytest.approx(OWN_RADIUS_M, abs=1e-9)


def test_square_of_waypoints_is_flown_by_with_tangent_fillets():
    """Closed form: corners cut by arcs of radius 1.05 r tangent to both edges (fly-by waypoints)."""
    side = 1000.0
    corners = [(0.0, 0.0), (side, 0.0), (side, side), (0.0, side), (0.0, 0.0)]
    items = [nav_item(seq, mi.NAV_WAYPOINT, east, north) for seq, (east, north) in enumerate(corners)]
    track, reached = fly(make_aircraft(), items)
    assert sorted(reached) == [0, 1, 2, 3, 4]
    fillet_m = FLY_BY_RADIUS_FACTOR * OWN_RADIUS_M
    quarter = Segment.arc(fillet_m, math.pi / 2)  # counter-clockwise square: left turns
    expected = Path(
        Pose(-200.0, 0.0, 0.0),
        (
            Segment.line(200.0 + side - fillet_m),
            quarter,
            Segment.line(side - 2 * fillet_m),
            quarter,
            Segment.line(side - 2 * fillet_m),
            quarter,
            Segment.line(side - fillet_m),
        ),
    )
    # The vehicle holds course after the last waypoint; the track ends a step or two past it.
    samples = Path(expected.start, expected.segments + (Segment.line(10.0),)).sample_every(0.5)
    points = np.column_stack([samples.east_m, samples.north_m])
    deviation = [float(np.min(np.hypot(*(points - row[1:3]).T))) for row in track]
    assert max(deviation) < 0.5
    # Each corner is passed at the fillet's distance r (sqrt 2 - 1) from it, and reported reached where
    # its fillet starts, r before it. Events are seen after the step that follows the detection, so
    # positions and times below are known to two steps.
    for east, north in corners[1:4]:
        closest = np.min(np.hypot(track[:, 1] - east, track[:, 2] - north))
        assert closest == pytest.approx(fillet_m * (math.sqrt(2) - 1), abs=0.5)
    for seq in (1, 2, 3):
        _t, e, n, _h = reached[seq]
        assert math.hypot(e - corners[seq][0], n - corners[seq][1]) == pytest.approx(fillet_m, abs=2 * SPEED_M_S * DT_S)
    # Constant speed: the last waypoint is passed at the closed-form path length over the speed (two
    # steps of event latency, plus 0.1 s for the fillets flown up to 0.5 m wide).
    assert reached[4][0] == pytest.approx(expected.length_m / SPEED_M_S, abs=2 * DT_S + 0.1)


def test_reversal_is_flown_by_overshooting_not_by_an_impossible_fillet():
    items = [
        nav_item(0, mi.NAV_WAYPOINT, 0.0, 0.0),
        nav_item(1, mi.NAV_WAYPOINT, 1000.0, 0.0),
        nav_item(2, mi.NAV_WAYPOINT, 0.0, 0.0),
    ]
    track, reached = fly(make_aircraft(), items)
    assert math.hypot(reached[1][1] - 1000.0, reached[1][2]) < 5.0  # passes the waypoint itself
    assert track[:, 1].max() > 1000.0 + 0.9 * OWN_RADIUS_M  # then turns round at its own radius


@pytest.mark.parametrize(
    "arc_angle_deg, exit_point, centre, next_point",
    [
        (90.0, (500.0, -500.0), (0.0, -500.0), (500.0, -1500.0)),  # clockwise quarter, centre on the right
        (-270.0, (-500.0, 500.0), (0.0, 500.0), (-500.0, -1000.0)),  # counter-clockwise three quarters
    ],
)
def test_arc_waypoint_matches_the_closed_form_circle(arc_angle_deg, exit_point, centre, next_point):
    radius = 500.0
    items = [
        nav_item(0, mi.NAV_WAYPOINT, 0.0, 0.0),
        nav_item(1, mi.NAV_ARC_WAYPOINT, *exit_point, param1=arc_angle_deg),
        nav_item(2, mi.NAV_WAYPOINT, *next_point),
    ]
    track, reached = fly(make_aircraft(), items)
    on_arc = track[:, 4] == 1
    t, east, north = track[on_arc, 0], track[on_arc, 1], track[on_arc, 2]
    distance = np.hypot(east - centre[0], north - centre[1])
    assert np.max(np.abs(distance - radius)) < 0.5
    # Closed form: uniform motion round the centre from the arc's start (0, 0), in the arc's sense. The
    # vehicle starts 200 m west of (0, 0) heading east on the first leg, so it is there at t = 10 s.
    t_start = 200.0 / SPEED_M_S
    sense = -1.0 if arc_angle_deg > 0 else 1.0
    start_bearing = math.atan2(0.0 - centre[1], 0.0 - centre[0])
    bearing = start_bearing + sense * SPEED_M_S * (t - t_start) / radius
    expected_east = centre[0] + radius * np.cos(bearing)
    expected_north = centre[1] + radius * np.sin(bearing)
    assert np.max(np.hypot(east - expected_east, north - expected_north)) < 2.0
    arc_time_s = math.radians(abs(arc_angle_deg)) * radius / SPEED_M_S
    assert reached[1][0] - t_start == pytest.approx(arc_time_s, abs=0.3)
    _t, e, n, heading = reached[1]
    assert math.hypot(e - exit_point[0], n - exit_point[1]) < 5.0
    assert (
        math.degrees(
            abs(
                math.remainder(
                    heading - (start_bearing + sense * math.radians(abs(arc_angle_deg)) + sense * math.pi / 2),
                    2 * math.pi,
                )
            )
        )
        < 1.0
    )


def test_loiter_turns_fly_the_circle_for_the_given_turns():
    radius, turns = 300.0, 2.0
    centre = (0.0, -radius)  # heading east at (0, 0): tangent to a clockwise circle centred south
    items = [
        nav_item(0, mi.NAV_WAYPOINT, 0.0, 0.0),
        nav_item(1, mi.NAV_LOITER_TURNS, *centre, param1=turns, param3=radius),
        nav_item(2, mi.NAV_WAYPOINT, 2000.0, 0.0),
    ]
    track, reached = fly(make_aircraft(), items)
    on_circle = track[:, 4] == 1
    t, east, north = track[on_circle, 0], track[on_circle, 1], track[on_circle, 2]
    assert np.max(np.abs(np.hypot(east - centre[0], north - centre[1]) - radius)) < 0.5
    t_start = 200.0 / SPEED_M_S  # at (0, 0), as in the arc test
    bearing = math.pi / 2 - SPEED_M_S * (t - t_start) / radius
    expected = np.column_stack([centre[0] + radius * np.cos(bearing), centre[1] + radius * np.sin(bearing)])
    assert np.max(np.hypot(east - expected[:, 0], north - expected[:, 1])) < 2.0
    assert reached[1][0] - t_start == pytest.approx(turns * 2 * math.pi * radius / SPEED_M_S, abs=0.3)
    assert math.hypot(reached[1][1], reached[1][2]) < 5.0  # leaves where it entered


def test_counter_clockwise_loiter_with_negative_radius():
    radius = 300.0
    items = [
        nav_item(0, mi.NAV_WAYPOINT, 0.0, 0.0),
        nav_item(1, mi.NAV_LOITER_TURNS, 0.0, radius, param1=1.0, param3=-radius),
    ]
    track, _reached = fly(make_aircraft(), items)
    on_circle = track[:, 4] == 1
    assert np.max(np.abs(np.hypot(track[on_circle, 1], track[on_circle, 2] - radius) - radius)) < 0.5
    assert np.all(track[on_circle, 2] >= -0.5)  # stays on the north side: it turned left


def test_circle_tighter_than_the_vehicle_can_turn_is_not_faked():
    """A 50 m loiter with a 95 m own radius: the flown circle is the vehicle's, not the commanded one."""
    items = [
        nav_item(0, mi.NAV_WAYPOINT, 0.0, 0.0),
        nav_item(1, mi.NAV_LOITER_TURNS, 0.0, -50.0, param1=1.0, param3=50.0),
    ]
    track, _ = fly(make_aircraft(), items, max_time_s=120.0, until_finished=False)
    on_circle = track[:, 4] == 1
    distance = np.hypot(track[on_circle, 1], track[on_circle, 2] + 50.0)
    assert np.max(distance) > 50.0 + 30.0
    heading_steps = np.abs(np.remainder(np.diff(track[:, 3]) + math.pi, 2 * math.pi) - math.pi)
    assert np.max(heading_steps) <= SPEED_M_S / OWN_RADIUS_M * DT_S + 1e-9


def test_change_speed_item_then_holds_course_after_the_last_item():
    items = [speed_item(0, 25.0), nav_item(1, mi.NAV_WAYPOINT, 0.0, 0.0), nav_item(2, mi.NAV_WAYPOINT, 0.0, 1000.0)]
    aircraft = make_aircraft(0.0, -500.0, math.pi / 2)
    track, reached = fly(aircraft, items)
    assert aircraft.state.speed_m_s == 25.0
    assert reached[2][0] == pytest.approx(1500.0 / 25.0, abs=0.2)
    heading_after = aircraft.state.heading_rad
    for index in range(200):
        aircraft.step(DT_S, 100.0 + index * DT_S)
    assert aircraft.state.heading_rad == pytest.approx(heading_after, abs=1e-12)
    assert aircraft.state.north_m == pytest.approx(
        reached[2][2] + 25.0 * (track[-1, 0] - reached[2][0]) + 25.0 * 20.0, abs=3.0
    )


def test_cruise_mode_holds_heading_even_with_a_mission():
    aircraft = make_aircraft(0.0, 0.0, 0.0)
    aircraft.navigator.replace_mission((nav_item(0, mi.NAV_WAYPOINT, 0.0, 1000.0),))
    assert aircraft.set_mode(MODE_CRUISE)
    for index in range(100):
        aircraft.step(DT_S, index * DT_S)
    assert aircraft.state.north_m == pytest.approx(0.0, abs=1e-9)
    assert aircraft.state.east_m == pytest.approx(200.0, abs=1e-6)


def test_zeroed_item_means_own_position_so_a_mavsdk_style_clear_is_harmless():
    aircraft = make_aircraft(0.0, 0.0, 0.0)
    zeroed = mi.MissionItem(0, 0, mi.NAV_WAYPOINT, 0, 0, 0.0, 0.0, 0.0, 0.0, 0, 0, 0.0)
    _track, reached = fly(aircraft, [zeroed], max_time_s=10.0)
    assert 0 in reached and aircraft.navigator.finished
    assert aircraft.state.north_m == pytest.approx(0.0, abs=1e-9)


def test_loiter_mode_circles_clockwise_through_the_entry_point():
    aircraft = make_aircraft(0.0, 0.0, 0.0)  # heading east: the clockwise circle is centred 200 m south
    assert aircraft.set_mode(MODE_LOITER)
    distances = []
    for index in range(2000):
        aircraft.step(DT_S, index * DT_S)
        distances.append(math.hypot(aircraft.state.east_m, aircraft.state.north_m + 200.0))
    assert max(abs(d - 200.0) for d in distances) < 0.5
