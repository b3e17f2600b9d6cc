"""Wind in the kinematic model, against closed forms (no sockets: aircraft, navigator, kinematics and wind only).

Vehicle: the paper's UAV, 100 m/s airspeed, own minimum turn radius 1900 m (0.95 x the planner's 2 km), step 0.1 s.
Stated bounds: on a straight leg in a 10 m/s crosswind, entered uncrabbed, the track is at most 40 m off during the
entry transient and, once it is over (120 s), within 0.01 m of the line, the heading is crabbed by asin(10/100)
within 0.01 deg and the ground speed is sqrt(100^2 - 10^2) within 1 mm/s; with the wind along the leg a 20 km leg
takes 20000 / 90 or 20000 / 110 s within one step. Calm air: the same flight, state for state, as on commit
961fd36, before wind existed.
"""

from __future__ import annotations

import hashlib
import math
import struct

import pytest

from gcs.cli import build_parser
from gcs.commands.sim import config_from_args
from sim import mission_items as mi
from sim.aircraft import ROLE_UAV, Aircraft
from sim.errors import ScenarioError
from sim.guidance import GuidanceTuning
from sim.kinematics import KinematicState, VehicleLimits, ground_speed_on_course_m_s, heading_for_course, step
from sim.navigator import Navigator
from sim.recovery import heading_error_deg
from sim.scenario import parse_scenario
from sim.wind import CALM, NO_WIND, DrydenGusts, WindField, WindVelocity
from tests.sim.helpers import ORIGIN, fly_mission, lines_arcs_loiter_mission, nav_item, scenario_document

SPEED_M_S = 100.0
OWN_RADIUS_M = 1900.0
DT_S = 0.1


def make_aircraft(
    wind: WindField, east_m=0.0, north_m=0.0, heading_rad=0.0, speed_m_s=SPEED_M_S, radius_m=OWN_RADIUS_M
):
    limits = VehicleLimits(radius_m)
    navigator = Navigator(ORIGIN, limits, GuidanceTuning(), default_loiter_radius_m=2000.0)
    state = KinematicState(east_m, north_m, heading_rad, speed_m_s, 100.0)
    return Aircraft(1, ROLE_UAV, state, limits, navigator, wind=wind)


def test_steady_wind_blows_from_its_compass_direction():
    assert tuple(WindField(10.0, 270.0).at(0.0, 0.0, 0.0)) == pytest.approx((10.0, 0.0), abs=1e-12)  # from the west
    assert tuple(WindField(10.0, 0.0).at(5.0, 1e4, -3e3)) == pytest.approx((0.0, -10.0), abs=1e-12)  # a north wind
    assert tuple(WindField(10.0, 135.0).at(0.0, 0.0, 0.0)) == pytest.approx((-10 / 2**0.5, 10 / 2**0.5))
    assert NO_WIND.is_calm and NO_WIND.at(1.0, 2.0, 3.0) == CALM


def test_the_wind_triangle_closed_forms():
    # Course east, wind from the north (blowing south, to the right of the course): head left of the course.
    state = KinematicState(0.0, 0.0, 0.0, SPEED_M_S, wind_east_m_s=0.0, wind_north_m_s=-10.0)
    assert heading_for_course(state, 0.0) == pytest.approx(math.asin(0.1))
    assert ground_speed_on_course_m_s(state, 0.0) == pytest.approx(math.sqrt(100.0**2 - 10.0**2))
    assert ground_speed_on_course_m_s(state, math.pi / 2) == pytest.approx(90.0)  # northbound: a 10 m/s headwind
    assert ground_speed_on_course_m_s(state, -math.pi / 2) == pytest.approx(110.0)
    # One straight step: the air-relative displacement plus the wind's drift; the state keeps the wind.
    after = step(state, 0.0, 100.0, VehicleLimits(OWN_RADIUS_M), 2.0, WindVelocity(3.0, -4.0))
    assert (after.east_m, after.north_m) == pytest.approx((206.0, -8.0))
    assert (after.ground_east_m_s, after.ground_north_m_s, after.ground_speed_m_s) == pytest.approx(
        (103.0, -4.0, math.hypot(103.0, 4.0))
    )
    assert after.course_rad == pytest.approx(math.atan2(-4.0, 103.0)) and after.heading_rad == 0.0


def test_a_crosswind_is_crabbed_into_and_the_ground_track_kept():
    wind = WindField(10.0, 0.0)  # from the north, across an eastbound leg
    aircraft = make_aircraft(wind)  # on the line, heading along it: not crabbed yet
    rows, reached = fly_mission(aircraft, [nav_item(0, mi.NAV_WAYPOINT, 30_000.0, 0.0)], max_time_s=400.0)
    assert 0 in reached
    # The entry transient: the drift while the heading converges on the crab (time constant L / 4v = 4.75 s).
    assert max(abs(s.north_m) for _t, s in rows) < 40.0
    settled = [(t, s) for t, s in rows if t >= 120.0]
    assert max(abs(s.north_m) for _t, s in settled) < 0.01
    crab_deg = math.degrees(math.asin(10.0 / 100.0))
    assert max(abs(math.degrees(s.heading_rad) - crab_deg) for _t, s in settled) < 0.01
    expected_ground_speed = math.sqrt(100.0**2 - 10.0**2)
    assert max(abs(s.ground_speed_m_s - expected_ground_speed) for _t, s in settled) < 1e-3
    assert max(abs(math.degrees(s.course_rad)) for _t, s in settled) < 0.01  # course over ground: along the line
    (t0, s0), (t1, s1) = settled[0], settled[-1]
    assert (s1.east_m - s0.east_m) / (t1 - t0) == pytest.approx(expected_ground_speed, abs=1e-3)


@pytest.mark.parametrize(("from_deg", "ground_speed_m_s"), [(90.0, 90.0), (270.0, 110.0)])
def test_a_head_or_tail_wind_changes_the_ground_speed_and_the_time_along_a_leg(from_deg, ground_speed_m_s):
    aircraft = make_aircraft(WindField(10.0, from_deg))
    _rows, reached = fly_mission(aircraft, [nav_item(0, mi.NAV_WAYPOINT, 20_000.0, 0.0)], max_time_s=400.0)
    assert reached[0] == pytest.approx(20_000.0 / ground_speed_m_s, abs=DT_S)
    assert aircraft.state.ground_speed_m_s == pytest.approx(ground_speed_m_s)
    assert abs(aircraft.state.north_m) < 0.01 and abs(aircraft.state.heading_rad) < 1e-5


def _radial_errors_after_a_turn_m(wind: WindField, radius_m: float) -> list[float]:
    """Loiter three turns about (0, radius) from its southernmost point, heading east (on the circle, counter-
    clockwise), and return the distances outside the ground circle (negative: inside) after the first turn."""
    aircraft = make_aircraft(wind)
    item = nav_item(0, mi.NAV_LOITER_TURNS, 0.0, radius_m, param1=3.0, param3=-radius_m)
    rows, _reached = fly_mission(aircraft, [item], max_time_s=6.0 * math.pi * radius_m / 90.0 + 200.0)
    first_turn_s = rows[-1][0] / 3.0
    return [math.hypot(s.east_m, s.north_m - radius_m) - radius_m for t, s in rows if t > first_turn_s]


def test_a_circle_is_held_over_the_ground_in_wind_only_where_the_turn_rate_allows():
    # Holding a ground circle of radius R takes a heading rate Vg^2 / (R Va): downwind, (100 + 10)^2 / (R 100).
    # Within the vehicle's limit 100 / 1900 for R = 3 km (0.040 rad/s), beyond it for R = 2 km (0.061 rad/s).
    wind = WindField(10.0, 300.0)
    assert max(map(abs, _radial_errors_after_a_turn_m(NO_WIND, 2000.0))) < 0.05
    assert max(map(abs, _radial_errors_after_a_turn_m(wind, 3000.0))) < 0.5
    # At 2 km: pushed outside downwind (by about 400 m), brought back upwind; never cutting inside.
    errors_m = _radial_errors_after_a_turn_m(wind, 2000.0)
    assert max(errors_m) > 100.0 and min(errors_m) > -10.0


def _flight_digest(wind: WindField | None) -> str:
    limits = VehicleLimits(95.0)
    navigator = Navigator(ORIGIN, limits, GuidanceTuning(), default_loiter_radius_m=200.0)
    state = KinematicState(-200.0, 0.0, 0.3, 20.0, 100.0)
    aircraft = (
        Aircraft(1, ROLE_UAV, state, limits, navigator)
        if wind is None
        else Aircraft(1, ROLE_UAV, state, limits, navigator, wind=wind)
    )
    navigator.replace_mission(lines_arcs_loiter_mission())
    digest = hashlib.sha256()
    for index in range(6000):
        aircraft.step(0.1, index * 0.1)
        s = aircraft.state
        fields = (s.east_m, s.north_m, s.heading_rad, s.speed_m_s, s.up_m, s.turn_rate_rad_s, s.climb_rate_m_s)
        digest.update(struct.pack("<7d", *fields))
    return digest.hexdigest()


# The same 600 s flight (speed change, lines, an arc, loiter turns, a waypoint), state by state, digested by this
# very code on commit 961fd36, before the model knew of wind.
_CALM_DIGEST_BEFORE_WIND = "474660d16ad17bd4363313d6ec26c11e021d51cd8889756f7e18debdc7eb9050"


def test_calm_air_flies_bit_for_bit_as_before_wind_existed():
    assert _flight_digest(None) == _CALM_DIGEST_BEFORE_WIND
    assert _flight_digest(WindField(0.0, 123.0)) == _CALM_DIGEST_BEFORE_WIND
    assert _flight_digest(WindField(1.0, 123.0)) != _CALM_DIGEST_BEFORE_WIND  # and the digest does see wind


def test_a_uav_and_its_mother_on_one_ground_track_crab_alike_within_the_heading_tolerance():
    # The capture rule compares headings (air-relative: the capture happens in the air mass, where the relative
    # velocity of the two is the difference of their air velocities). On one ground track in a 10 m/s crosswind
    # the 100 m/s UAV crabs asin(0.1), the 150 m/s mother asin(1/15): 1.9 deg apart, far inside the 15 deg.
    uav = KinematicState(0.0, 0.0, 0.0, 100.0, wind_east_m_s=0.0, wind_north_m_s=-10.0)
    mother = KinematicState(0.0, 0.0, 0.0, 150.0, wind_east_m_s=0.0, wind_north_m_s=-10.0)
    crabbed_uav = KinematicState(0.0, 0.0, heading_for_course(uav, 0.0), 100.0)
    crabbed_mother = KinematicState(0.0, 0.0, heading_for_course(mother, 0.0), 150.0)
    expected_deg = math.degrees(math.asin(10 / 100) - math.asin(10 / 150))
    assert heading_error_deg(crabbed_uav, crabbed_mother) == pytest.approx(expected_deg)
    assert expected_deg < 2.0


def _document_with_wind(wind) -> dict:
    document = scenario_document()  # UAVs at 20 m/s, the mother at 30 m/s
    document["wind"] = wind
    return document


def test_the_scenario_wind_block_and_its_errors_name_the_field():
    scenario = parse_scenario(
        _document_with_wind({"speed_m_s": 5, "from_deg": -90, "gusts": {"intensity": "light", "seed": 3}})
    )
    assert scenario.wind.speed_m_s == 5.0 and scenario.wind.from_deg == 270.0
    assert scenario.wind.gusts == DrydenGusts.of_intensity("light", seed=3)
    assert parse_scenario(scenario_document()).wind == NO_WIND
    cases = {
        "wind": "x",
        "wind.speed_m_s": {"speed_m_s": -1},
        "wind.from_deg": {"speed_m_s": 1, "from_deg": "north"},
        "wind.spead_m_s": {"spead_m_s": 3},
        "wind.gusts": {"speed_m_s": 1, "gusts": {"intensity": "light", "sigma_m_s": 1.0}},
        "wind.gusts.intensity": {"speed_m_s": 1, "gusts": {"intensity": "gale"}},
        "wind.gusts.sigma_m_s": {"speed_m_s": 1, "gusts": {"sigma_m_s": 0}},
        "wind.gusts.seed": {"speed_m_s": 1, "gusts": {"sigma_m_s": 1.0, "seed": -2}},
    }
    for field, wind in cases.items():
        with pytest.raises(ScenarioError) as caught:
            parse_scenario(_document_with_wind(wind))
        assert caught.value.field == field, (field, str(caught.value))
    with pytest.raises(ScenarioError, match="uav.speed_m_s = 20") as caught:
        parse_scenario(_document_with_wind({"speed_m_s": 25}))  # faster than the UAVs: they could not fly upwind
    assert caught.value.field == "wind.speed_m_s"


def test_the_wind_flags_replace_the_scenario_wind(tmp_path):
    import json

    file = tmp_path / "scenario.json"
    file.write_text(json.dumps(_document_with_wind({"speed_m_s": 5, "from_deg": 10})))
    parser = build_parser()
    assert config_from_args(parser.parse_args(["sim", str(file)])).scenario.wind == WindField(5.0, 10.0)
    flags = ["--wind-m-s", "8", "--wind-from-deg", "-45", "--gusts", "moderate", "--gust-seed", "4"]
    wind = config_from_args(parser.parse_args(["sim", str(file), *flags])).scenario.wind
    assert wind == WindField(8.0, 315.0, DrydenGusts.of_intensity("moderate", seed=4))
    for bad in (["--wind-from-deg", "10"], ["--wind-m-s", "8", "--gust-seed", "1"], ["--wind-m-s", "40"]):
        with pytest.raises(ScenarioError):
            config_from_args(parser.parse_args(["sim", str(file), *bad]))
