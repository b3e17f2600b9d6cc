"""The simulator with dynamics=jsbsim: refused envelopes, and a mission uploaded over MAVLink and flown in AUTO."""

from __future__ import annotations

import math

import pytest

from sim import mission_items as mi
from sim.config import SimConfig
from sim.errors import ConfigError, SimulatorError
from sim.jsbsim_models import DynamicsEnvelopeError
from sim.scenario import parse_scenario
from tests.sim.helpers import local_position, nav_item, scenario_document, speed_item

d = pytest.importorskip("pymavlink.dialects.v20.ardupilotmega")


def jsbsim_document(uav_speed_m_s=100.0, turn_radius_m=2000.0, route=None):
    route = route or {
        "start": {"east_m": 0.0, "north_m": -20_000.0, "heading_deg": 0.0},
        "segments": [{"kind": "line", "length_m": 60_000.0}],
    }
    return scenario_document(
        uavs=((1, 0.0, 0.0, 90.0),),
        uav_speed_m_s=uav_speed_m_s,
        turn_radius_m=turn_radius_m,
        mother_speed_m_s=150.0,
        route=route,
    )


@pytest.mark.timeout(10)
def test_unknown_dynamics_is_refused():
    with pytest.raises(ConfigError, match="dynamics must be one of kinematic, jsbsim"):
        SimConfig(parse_scenario(jsbsim_document()), dynamics="x-plane")


@pytest.mark.timeout(10)
@pytest.mark.parametrize(
    ("document", "message"),
    [
        (jsbsim_document(uav_speed_m_s=160.0), r"UAV speed 160.0 m/s is outside the JSBSim T37's envelope \(65-130"),
        (jsbsim_document(turn_radius_m=1000.0), r"UAV turn radius 950 m at 100.0 m/s needs 47.0 deg of bank"),
        (
            jsbsim_document(
                route={
                    "start": {"east_m": 0.0, "north_m": -20_000.0, "heading_deg": 0.0},
                    "segments": [{"kind": "arc", "length_m": 3000.0, "radius_m": 2000.0, "turn": "left"}],
                }
            ),
            r"mother 250 turn radius 1900 m at 150.0 m/s needs 50.4 deg of bank; the JSBSim C130 flies at most 25",
        ),
        (
            {**jsbsim_document(), "wind": {"speed_m_s": 10.0, "mother_speed_type": "ground_speed"}},
            r"mother 250 holding 150 m/s over the ground in a 10 m/s wind needs 140 to 160 m/s of airspeed, outside "
            r"the JSBSim C130's envelope \(80-152 m/s\)",
        ),
    ],
)
def test_scenario_the_models_cannot_fly_is_refused_with_the_reason(document, message):
    scenario = parse_scenario(document)
    with pytest.raises(DynamicsEnvelopeError, match=message) as raised:
        SimConfig(scenario, dynamics="jsbsim")
    assert isinstance(raised.value, SimulatorError)
    SimConfig(scenario)  # the kinematic model flies it


@pytest.mark.sitl
@pytest.mark.timeout(60)
def test_mission_uploaded_over_mavlink_is_flown_in_auto_on_jsbsim(start_sim):
    pytest.importorskip("jsbsim")
    sim = start_sim(jsbsim_document(), speedup=20.0, dynamics="jsbsim")
    gcs = start_sim.gcs(sim.port_of(1))
    # East 3 km, a 90 deg clockwise arc of 2 km radius, south; the second item a speed change.
    items = [
        nav_item(0, mi.NAV_WAYPOINT, 3000.0, 0.0),
        speed_item(1, 110.0),
        nav_item(2, mi.NAV_ARC_WAYPOINT, 5000.0, -2000.0, param1=90.0),
        nav_item(3, mi.NAV_WAYPOINT, 5000.0, -20_000.0),
    ]
    assert gcs.upload(1, items) == d.MAV_MISSION_ACCEPTED
    assert gcs.download(1) == items
    reached = gcs.wait("MISSION_ITEM_REACHED", src=1, timeout_s=20.0, condition=lambda m: m.seq == 2)
    assert reached is not None, "the arc was not reached"
    position = gcs.wait("GLOBAL_POSITION_INT", src=1)
    where = local_position(position.lat / 1e7, position.lon / 1e7)
    # Past the arc's exit, heading south along east = 5000 (to the frame's rounding and the autopilot's error).
    assert where.east_m == pytest.approx(5000.0, abs=20.0)
    assert where.north_m < -2000.0
    assert math.hypot(position.vx, position.vy) / 100.0 == pytest.approx(110.0, abs=2.0)
    heartbeat = gcs.wait("HEARTBEAT", src=1)
    assert heartbeat.custom_mode == 10  # AUTO
