"""A ground speed held in wind (DO_CHANGE_SPEED param1 = 1), against closed forms: no sockets, except where the
simulator is built (stepped in process).

Vehicle: the paper's UAV, 100 m/s, own minimum turn radius 1900 m at that speed (0.95 x the planner's 2 km), bank-
limited (VehicleLimits.reference_speed_m_s), step 0.1 s. Stated bounds: on a 20 km line in a 10 m/s head, tail or
crosswind the ground speed is 100 m/s within 1 mm/s once settled and the leg takes 200 s within two steps, at the
wind triangle's airspeed; on a 2 km ground circle in 10 m/s of wind the vehicle stays within 5 m of it once on it
(2.8 m measured) and each lap takes 2 pi 2000 / 100 s within 0.5 s (held as an airspeed instead, the same circle
cannot be held: test_wind's 400 m); in calm air a ground speed flies the same states as that airspeed, bit for bit.
"""

from __future__ import annotations

import math

import pytest

from sim import mission_items as mi
from sim.aircraft import ROLE_UAV, Aircraft
from sim.errors import ScenarioError
from sim.guidance import GuidanceTuning
from sim.kinematics import KinematicState, VehicleLimits
from sim.navigator import Navigator
from sim.scenario import parse_scenario
from sim.wind import NO_WIND, WindField
from tests.sim.helpers import ORIGIN, fly_mission, nav_item, scenario_document

SPEED_M_S = 100.0
OWN_RADIUS_M = 1900.0
DT_S = 0.1
SPEED_TYPE_AIR, SPEED_TYPE_GROUND = 0.0, 1.0


def speed_change(seq: int, speed_type: float, speed_m_s: float) -> mi.MissionItem:
    return mi.MissionItem(seq, mi.FRAME_MISSION, mi.DO_CHANGE_SPEED, 0, 1, speed_type, speed_m_s, -1.0, 0.0, 0, 0, 0.0)


def make_aircraft(wind: WindField, heading_rad: float = 0.0) -> Aircraft:
    limits = VehicleLimits(OWN_RADIUS_M, reference_speed_m_s=SPEED_M_S)
    navigator = Navigator(ORIGIN, limits, GuidanceTuning(), default_loiter_radius_m=2000.0)
    return Aircraft(1, ROLE_UAV, KinematicState(0.0, 0.0, heading_rad, SPEED_M_S, 100.0), limits, navigator, wind=wind)


def test_the_bank_limited_turn_is_the_radius_at_its_reference_speed_and_tighter_slower():
    limits = VehicleLimits(OWN_RADIUS_M, reference_speed_m_s=SPEED_M_S)
    assert limits.max_turn_rate_rad_s(SPEED_M_S) == SPEED_M_S / OWN_RADIUS_M  # bit for bit: calm flights unchanged
    # The same lateral acceleration (100^2 / 1900) at 90 m/s: a radius of 90^2 / (100^2 / 1900) = 1539 m.
    assert 90.0 / limits.max_turn_rate_rad_s(90.0) == pytest.approx(1539.0)
    assert VehicleLimits(OWN_RADIUS_M).max_turn_rate_rad_s(90.0) == 90.0 / OWN_RADIUS_M


@pytest.mark.parametrize(
    ("from_deg", "airspeed_m_s"),
    [(90.0, 110.0), (270.0, 90.0), (0.0, math.hypot(100.0, 10.0))],
    ids=["headwind", "tailwind", "crosswind"],
)
def test_a_ground_speed_is_held_on_a_line_at_the_wind_triangles_airspeed(from_deg, airspeed_m_s):
    aircraft = make_aircraft(WindField(10.0, from_deg))
    items = [speed_change(0, SPEED_TYPE_GROUND, SPEED_M_S), nav_item(1, mi.NAV_WAYPOINT, 20_000.0, 0.0)]
    rows, reached = fly_mission(aircraft, items, max_time_s=400.0)
    settled = [s for t, s in rows if t >= 120.0]
    assert max(abs(s.ground_speed_m_s - SPEED_M_S) for s in settled) < 1e-3
    assert max(abs(s.speed_m_s - airspeed_m_s) for s in settled) < 1e-3
    # The crosswind's entry transient costs it a few metres; the time is the ground speed's, within a step or so.
    assert reached[1] == pytest.approx(20_000.0 / SPEED_M_S, abs=2 * DT_S)


def _laps(speed_type: float, wind: WindField, radius_m: float = 2000.0):
    """Three counter-clockwise loiter turns about (0, radius), entered on the circle: (radial errors after the first
    turn, the time of each lap once on the circle, from the times it crosses due south of the centre going east)."""
    aircraft = make_aircraft(wind)
    items = [
        speed_change(0, speed_type, SPEED_M_S),
        nav_item(1, mi.NAV_LOITER_TURNS, 0.0, radius_m, param1=3.0, param3=-radius_m),
    ]
    rows, _reached = fly_mission(aircraft, items, max_time_s=3.5 * 2 * math.pi * radius_m / 90.0)
    first_lap_s = 2 * math.pi * radius_m / SPEED_M_S
    errors = [math.hypot(s.east_m, s.north_m - radius_m) - radius_m for t, s in rows if t > first_lap_s]
    crossings = [
        t0 + (t1 - t0) * (-a.east_m) / (b.east_m - a.east_m)
        for (t0, a), (t1, b) in zip(rows, rows[1:], strict=False)
        if a.east_m < 0.0 <= b.east_m and b.north_m < radius_m
    ]
    return errors, [later - earlier for earlier, later in zip(crossings, crossings[1:], strict=False)]


def test_a_ground_circle_is_held_in_wind_on_its_schedule_when_the_ground_speed_is_held():
    wind = WindField(10.0, 300.0)
    errors_m, laps_s = _laps(SPEED_TYPE_GROUND, wind)
    assert max(map(abs, errors_m)) < 5.0  # measured 2.8 m inside at most
    assert len(laps_s) >= 2
    assert max(abs(lap - 2 * math.pi * 2000.0 / SPEED_M_S) for lap in laps_s) < 0.5
    # Held as an airspeed, the same circle is flown off its ground track and schedule.
    air_errors_m, _air_laps_s = _laps(SPEED_TYPE_AIR, wind)
    assert max(air_errors_m) > 100.0


def test_in_calm_air_a_ground_speed_flies_exactly_as_that_airspeed():
    items = [nav_item(1, mi.NAV_WAYPOINT, 5000.0, 3000.0), nav_item(2, mi.NAV_ARC_WAYPOINT, 9000.0, 3000.0, 90.0)]
    flights = []
    for speed_type in (SPEED_TYPE_AIR, SPEED_TYPE_GROUND):
        rows, _reached = fly_mission(make_aircraft(NO_WIND), [speed_change(0, speed_type, 120.0), *items], 300.0)
        flights.append([state for _t, state in rows])
    assert flights[0] == flights[1] and flights[0][-1].speed_m_s == 120.0


def test_an_airspeed_change_ends_a_held_ground_speed():
    aircraft = make_aircraft(WindField(10.0, 90.0))
    items = [
        speed_change(0, SPEED_TYPE_GROUND, SPEED_M_S),
        nav_item(1, mi.NAV_WAYPOINT, 10_000.0, 0.0),
        speed_change(2, SPEED_TYPE_AIR, 95.0),
        nav_item(3, mi.NAV_WAYPOINT, 20_000.0, 0.0),
    ]
    rows, reached = fly_mission(aircraft, items, max_time_s=400.0)
    assert [s.speed_m_s for t, s in rows if t < reached[1] - 1.0][-1] == pytest.approx(110.0)
    assert aircraft.state.speed_m_s == 95.0 and aircraft.state.ground_speed_m_s == pytest.approx(85.0)


def test_mothers_hold_their_route_speed_over_the_ground_when_the_scenario_says_so(build):
    def mother_after_60_s(mother_speed_type: str | None) -> KinematicState:
        document = scenario_document(
            uav_speed_m_s=100.0,
            turn_radius_m=2000.0,
            mother_speed_m_s=150.0,
            route={
                "start": {"east_m": 0.0, "north_m": 0.0, "heading_deg": 0.0},
                "segments": [{"kind": "line", "length_m": 60_000.0}],
            },
        )
        document["wind"] = {"speed_m_s": 10.0, "from_deg": 0.0}  # her headwind
        if mother_speed_type is not None:
            document["wind"]["mother_speed_type"] = mother_speed_type
        simulator = build(document, duration_s=60.0)
        assert simulator.mother.navigator.mission[0].param1 == (1.0 if mother_speed_type == "ground_speed" else 0.0)
        while simulator.time_s < 60.0 - 1e-9:
            simulator.step()
        return simulator.mother.state

    held = mother_after_60_s("ground_speed")
    assert held.ground_speed_m_s == pytest.approx(150.0, abs=1e-6) and held.speed_m_s == pytest.approx(160.0)
    assert held.north_m == pytest.approx(60 * 150.0, abs=1.0)
    assert mother_after_60_s(None).north_m == pytest.approx(60 * 140.0, abs=1.0)  # airspeed, the default


def test_a_mother_speed_type_that_is_neither_is_refused_naming_the_field():
    document = scenario_document()
    document["wind"] = {"speed_m_s": 5.0, "mother_speed_type": "mach"}
    with pytest.raises(ScenarioError, match=r"wind\.mother_speed_type.*airspeed, ground_speed.*'mach'"):
        parse_scenario(document)
