"""JSBSim in a steady wind (sim.jsbsim_dynamics with sim.wind's WindField), against the wind triangle.

A T-37 at 100 m/s airspeed flies a line east (north = 0) in a 10 m/s wind, stepped as the simulator steps it
(0.1 s). The wind triangle gives the answers: across the line (from the north) the aircraft crabs asin(10/100) =
5.74 deg into the wind and makes good sqrt(100^2 - 10^2) = 99.50 m/s; along it, 90 m/s against and 110 m/s with
it. Bounds, stated (measured values in brackets):
- cross-track < 5 m once 8 km along the line [< 0.01 m; 0.7 m at most while it first crabs];
- ground speed, from the state and from the distance flown, within 0.5 m/s of the triangle's [< 0.001 m/s];
- airspeed within 1 m/s of 100 [< 0.001 m/s]; the reported heading within 0.5 deg of the crab [< 0.001 deg].
And the simulator hands the scenario's wind to every JSBSim aircraft: the mother (C-130, 150 m/s) flies her route
line in a 10 m/s crosswind within 5 m of it [2.6 m, while she first crabs], at the triangle's ground speed and
crab within 0.5 m/s and 0.5 deg [< 0.001 of each].
"""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("jsbsim")

from sim import mission_items as mi  # noqa: E402
from sim.aircraft import ROLE_UAV, Aircraft  # noqa: E402
from sim.config import SimConfig  # noqa: E402
from sim.guidance import GuidanceTuning  # noqa: E402
from sim.jsbsim_dynamics import JsbsimDynamics  # noqa: E402
from sim.jsbsim_models import UAV_MODEL  # noqa: E402
from sim.kinematics import KinematicState, VehicleLimits  # noqa: E402
from sim.navigator import Navigator  # noqa: E402
from sim.scenario import parse_scenario  # noqa: E402
from sim.simulator import Simulator  # noqa: E402
from sim.wind import WindField  # noqa: E402
from tests.sim.helpers import ORIGIN, nav_item, scenario_document  # noqa: E402

AIRSPEED_M_S = 100.0
WIND_M_S = 10.0
DT_S = 0.1


def fly_east_in_wind(from_deg: float, duration_s: float = 150.0) -> tuple[np.ndarray, Aircraft]:
    """Rows of (time, east, north, ground speed, airspeed, heading) flying the line north = 0 eastwards."""
    limits = VehicleLimits(0.95 * 2000.0)
    navigator = Navigator(ORIGIN, limits, GuidanceTuning(), default_loiter_radius_m=2000.0)
    wind = WindField(WIND_M_S, from_deg)
    state = KinematicState(0.0, 0.0, 0.0, AIRSPEED_M_S, 100.0)
    dynamics = JsbsimDynamics(UAV_MODEL, state, limits, wind=wind, role=ROLE_UAV)
    aircraft = Aircraft(1, ROLE_UAV, state, limits, navigator, dynamics=dynamics, wind=wind)
    navigator.replace_mission((nav_item(0, mi.NAV_WAYPOINT, 40_000.0, 0.0),))
    rows = []
    for index in range(round(duration_s / DT_S)):
        aircraft.step(DT_S, index * DT_S)
        flown = aircraft.state
        rows.append(
            (
                index * DT_S + DT_S,
                flown.east_m,
                flown.north_m,
                flown.ground_speed_m_s,
                dynamics.autopilot_airspeed_m_s(),
                flown.heading_rad,
            )
        )
    return np.array(rows), aircraft


@pytest.mark.timeout(60)
@pytest.mark.parametrize(
    ("from_deg", "ground_speed_m_s", "crab_deg"),
    [
        (0.0, math.sqrt(AIRSPEED_M_S**2 - WIND_M_S**2), math.degrees(math.asin(WIND_M_S / AIRSPEED_M_S))),
        (90.0, AIRSPEED_M_S - WIND_M_S, 0.0),
        (270.0, AIRSPEED_M_S + WIND_M_S, 0.0),
    ],
    ids=["crosswind-from-north", "headwind", "tailwind"],
)
def test_line_in_a_10_m_s_wind_keeps_its_track_at_the_wind_triangles_ground_speed(from_deg, ground_speed_m_s, crab_deg):
    rows, aircraft = fly_east_in_wind(from_deg)
    along = rows[rows[:, 1] > 8000.0]
    assert len(along) > 300
    assert np.max(np.abs(along[:, 2])) < 5.0, "off the line in the wind"
    assert np.max(np.abs(along[:, 3] - ground_speed_m_s)) < 0.5
    # The distance flown says the same as the reported ground speed.
    made_good_m_s = (along[-1, 1] - along[0, 1]) / (along[-1, 0] - along[0, 0])
    assert made_good_m_s == pytest.approx(ground_speed_m_s, abs=0.5)
    assert np.max(np.abs(along[:, 4] - AIRSPEED_M_S)) < 1.0
    # Heading is air-relative (sim.kinematics): into a wind from the north, the nose points left of east.
    assert np.max(np.abs(np.degrees(along[:, 5]) - crab_deg)) < 0.5
    final = aircraft.state
    assert (final.wind_east_m_s, final.wind_north_m_s) == pytest.approx(tuple(WindField(WIND_M_S, from_deg).steady))


def _simulator(wind: dict | None) -> Simulator:
    document = scenario_document(
        uavs=((1, 0.0, 0.0, 90.0),),
        uav_speed_m_s=AIRSPEED_M_S,
        turn_radius_m=2000.0,
        mother_speed_m_s=150.0,
        route={
            "start": {"east_m": 0.0, "north_m": -20_000.0, "heading_deg": 0.0},
            "segments": [{"kind": "line", "length_m": 60_000.0}],
        },
    )
    if wind is not None:
        document["wind"] = wind
    config = SimConfig(
        parse_scenario(document), link_urls=("udpin:127.0.0.1:0",), speedup=0.0, duration_s=60.0, dynamics="jsbsim"
    )
    return Simulator(config)


@pytest.mark.timeout(60)
def test_simulator_flies_its_jsbsim_aircraft_in_the_scenarios_wind():
    simulator = _simulator({"speed_m_s": WIND_M_S, "from_deg": 270.0})  # blowing east, across the mother's route
    try:
        for aircraft in simulator.aircraft.values():
            assert aircraft.dynamics.wind is simulator.config.scenario.wind
        mother_tracks = []
        while simulator.time_s < 60.0 - 1e-9:
            simulator.step()
            mother_tracks.append(simulator.mother.state.east_m)
        mother = simulator.mother.state
    finally:
        simulator.close()
    # Her route is the line east = 0, northwards: she crabs west into the wind and holds it.
    assert np.max(np.abs(mother_tracks)) < 5.0
    assert mother.ground_speed_m_s == pytest.approx(math.sqrt(150.0**2 - WIND_M_S**2), abs=0.5)
    assert math.degrees(mother.heading_rad) == pytest.approx(90.0 + math.degrees(math.asin(WIND_M_S / 150.0)), abs=0.5)


@pytest.mark.timeout(30)
def test_calm_scenario_gives_jsbsim_no_wind():
    simulator = _simulator(None)
    try:
        assert all(aircraft.dynamics.wind is None for aircraft in simulator.aircraft.values())
    finally:
        simulator.close()
