"""Missions flown on JSBSim (sim.jsbsim_dynamics, sim.autopilot), measured against the exact geometry.

The aircraft, its Navigator and the JSBSim dynamics, stepped as the simulator steps them (0.1 s), without
sockets. The UAV is JSBSim's T-37 at 100 m/s with the planner's 2 km turn radius (its own 0.95 x 2 km, as the
simulator gives it), the mother JSBSim's C-130 at 150 m/s. Bounds, stated (each met with margin, measured
values in brackets):
- a line captured from a 20 deg heading error: cross-track < 5 m once 8 km along it [< 0.1 m];
- a 90 deg arc of 2 km radius entered from a line: radial error < 20 m over the whole arc [7.3 m], < 5 m after
  its first 30 s [0.6 m];
- a loiter of 2 km radius captured from outside: radial error < 20 m once joined [< 1 m], its turn counted;
- a speed change 100 -> 120 m/s: airspeed within +-1 m/s of 120 within 60 s [~18 s], and stays there;
- trimmed at 100 m/s (T-37) and 150 m/s (C-130), 60 s with no mission: altitude within 2 m, speed within
  1 m/s [5 mm, 1 mm/s].
"""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("jsbsim")

from sim import mission_items as mi  # noqa: E402
from sim.aircraft import ROLE_MOTHER, ROLE_UAV, Aircraft  # noqa: E402
from sim.guidance import GuidanceTuning  # noqa: E402
from sim.jsbsim_dynamics import JsbsimDynamics  # noqa: E402
from sim.jsbsim_models import MOTHER_MODEL, UAV_MODEL  # noqa: E402
from sim.kinematics import KinematicState, VehicleLimits  # noqa: E402
from sim.navigator import ItemReached, Navigator  # noqa: E402
from tests.sim.helpers import ORIGIN, nav_item, speed_item  # noqa: E402

UAV_SPEED_M_S = 100.0
OWN_RADIUS_M = 0.95 * 2000.0
DT_S = 0.1


def jsbsim_aircraft(model=UAV_MODEL, speed_m_s=UAV_SPEED_M_S, heading_rad=0.0, role=ROLE_UAV):
    limits = VehicleLimits(OWN_RADIUS_M)
    navigator = Navigator(ORIGIN, limits, GuidanceTuning(), default_loiter_radius_m=2000.0)
    state = KinematicState(0.0, 0.0, heading_rad, speed_m_s, 100.0)
    dynamics = JsbsimDynamics(model, state, limits, role=role)
    return Aircraft(1, role, state, limits, navigator, dynamics=dynamics)


def fly(aircraft, items, duration_s):
    """Fly for duration_s; rows of (time, east, north, up, airspeed, current seq) and the items reached (time)."""
    aircraft.navigator.replace_mission(tuple(items))
    rows, reached = [], {}
    for index in range(round(duration_s / DT_S)):
        aircraft.step(DT_S, index * DT_S)
        state = aircraft.state
        airspeed = aircraft.dynamics.autopilot_airspeed_m_s()
        seq = aircraft.navigator.current_seq
        rows.append((index * DT_S + DT_S, state.east_m, state.north_m, state.up_m, airspeed, seq))
        for event in aircraft.drain_events():
            if isinstance(event, ItemReached):
                reached[event.seq] = index * DT_S + DT_S
    return np.array(rows), reached


@pytest.mark.timeout(60)
def test_line_is_captured_and_then_flown_within_5_m():
    aircraft = jsbsim_aircraft(heading_rad=math.radians(20.0))
    rows, _ = fly(aircraft, [nav_item(0, mi.NAV_WAYPOINT, 30_000.0, 0.0)], 200.0)
    after_capture = rows[rows[:, 1] > 8000.0]
    assert len(after_capture) > 500
    assert np.max(np.abs(after_capture[:, 2])) < 5.0  # the line is north = 0
    assert np.max(np.abs(rows[:, 3] - 100.0)) < 10.0


@pytest.mark.timeout(60)
def test_arc_of_2_km_radius_is_flown_within_20_m():
    # East to (3000, 0), then 90 deg clockwise about (3000, -2000) to (5000, -2000), then south.
    items = [
        nav_item(0, mi.NAV_WAYPOINT, 3000.0, 0.0),
        nav_item(1, mi.NAV_ARC_WAYPOINT, 5000.0, -2000.0, param1=90.0),
        nav_item(2, mi.NAV_WAYPOINT, 5000.0, -12_000.0),
    ]
    aircraft = jsbsim_aircraft()
    rows, reached = fly(aircraft, items, 110.0)
    assert 0 in reached and 1 in reached
    arc_time_s = 0.5 * math.pi * 2000.0 / UAV_SPEED_M_S
    assert reached[1] - reached[0] == pytest.approx(arc_time_s, abs=3.0)
    on_arc = rows[(rows[:, 0] > reached[0]) & (rows[:, 0] <= reached[1])]
    radial_m = np.hypot(on_arc[:, 1] - 3000.0, on_arc[:, 2] + 2000.0) - 2000.0
    assert np.max(np.abs(radial_m)) < 20.0
    settled = on_arc[:, 0] > reached[0] + 30.0
    assert np.max(np.abs(radial_m[settled])) < 5.0


@pytest.mark.timeout(60)
def test_loiter_of_2_km_radius_is_captured_and_its_turn_counted():
    # One clockwise turn about (6000, -2500), entered from outside (the start is 6.5 km from the centre).
    items = [nav_item(0, mi.NAV_LOITER_TURNS, 6000.0, -2500.0, param1=1.0, param3=2000.0)]
    aircraft = jsbsim_aircraft()
    rows, reached = fly(aircraft, items, 200.0)
    radial_m = np.hypot(rows[:, 1] - 6000.0, rows[:, 2] + 2500.0) - 2000.0
    joined = np.argmax(np.abs(radial_m) < 20.0)
    assert radial_m[joined] < 20.0, "never joined the circle"
    assert 0 in reached
    turn_time_s = 2.0 * math.pi * 2000.0 / UAV_SPEED_M_S
    assert reached[0] - rows[joined, 0] == pytest.approx(turn_time_s, abs=5.0)
    loitering = (rows[:, 0] >= rows[joined, 0]) & (rows[:, 0] <= reached[0])
    assert np.max(np.abs(radial_m[loitering])) < 20.0


@pytest.mark.timeout(60)
def test_speed_change_settles_within_60_s_to_1_m_s():
    items = [speed_item(0, 120.0), nav_item(1, mi.NAV_WAYPOINT, 40_000.0, 0.0)]
    aircraft = jsbsim_aircraft()
    rows, _ = fly(aircraft, items, 120.0)
    within = np.abs(rows[:, 4] - 120.0) <= 1.0
    settled_index = np.argmax(within)
    assert within[settled_index], "never reached 120 m/s"
    assert rows[settled_index, 0] < 60.0
    assert within[settled_index:].all()
    assert np.max(np.abs(rows[:, 3] - 100.0)) < 10.0


@pytest.mark.timeout(60)
@pytest.mark.parametrize(
    ("model", "speed_m_s", "role"), [(UAV_MODEL, 100.0, ROLE_UAV), (MOTHER_MODEL, 150.0, ROLE_MOTHER)]
)
def test_trimmed_aircraft_holds_altitude_and_speed(model, speed_m_s, role):
    aircraft = jsbsim_aircraft(model, speed_m_s, heading_rad=math.radians(30.0), role=role)
    rows = []
    for index in range(600):
        aircraft.step(DT_S, index * DT_S)
        rows.append((aircraft.state.up_m, aircraft.dynamics.autopilot_airspeed_m_s(), aircraft.state.heading_rad))
    table = np.array(rows)
    assert np.max(np.abs(table[:, 0] - 100.0)) < 2.0
    assert np.max(np.abs(table[:, 1] - speed_m_s)) < 1.0
    # No mission: it holds its course, as the kinematic model does.
    assert np.max(np.abs(table[:, 2] - math.radians(30.0))) < math.radians(1.0)
