"""The telemetry registry fed real MAVLink frames (packed and parsed by pymavlink), without sockets."""

import math

import pytest

from links.connection import Received
from links.mavlink_dialect import get_dialect
from links.telemetry import TelemetryRegistry

D = get_dialect()


def _received(message, system_id: int = 5, component_id: int = 1) -> Received:
    sender = D.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
    (parsed,) = D.MAVLink(None).parse_buffer(bytearray(message.pack(sender)))
    return Received(parsed, 0, 0.0, None)


def _heartbeat(vehicle_type: int = 1, autopilot: int = 3):
    return D.MAVLink_heartbeat_message(vehicle_type, autopilot, 0, 0, D.MAV_STATE_ACTIVE, 3)


def _position(north_m_s: float, east_m_s: float, heading_deg: float | None):
    hdg = 65535 if heading_deg is None else round(heading_deg * 100)
    return D.MAVLink_global_position_int_message(
        1000, 473977000, 85456000, 500000, 100000, round(north_m_s * 100), round(east_m_s * 100), 0, hdg
    )


def _pose_after(*messages):
    registry = TelemetryRegistry()
    for message in (_heartbeat(), *messages):
        registry.on_message(_received(message))
    return registry.get(5).pose


def test_course_over_ground_comes_from_the_velocity_and_heading_stays_the_nose():
    # Nose east (hdg 90), crabbing in a wind so the track is north-east: course 45 deg.
    pose = _pose_after(_position(10.0, 10.0, 90.0))
    assert pose.heading_deg == pytest.approx(90.0)
    assert pose.course_deg == pytest.approx(45.0)
    assert pose.ground_speed_m_s == pytest.approx(math.hypot(10.0, 10.0))
    assert pose.course_rad == pytest.approx(math.pi / 4)  # planner convention: CCW from east
    # Due west and due south-south-east: compass degrees in [0, 360).
    assert _pose_after(_position(0.0, -5.0, 10.0)).course_deg == pytest.approx(270.0)
    assert _pose_after(_position(-20.0, 8.0, None)).course_deg == pytest.approx(math.degrees(math.atan2(8.0, -20.0)))


def test_slow_vehicles_take_their_heading_as_course():
    pose = _pose_after(_position(0.5, -0.5, 123.0))  # 0.7 m/s: the velocity's direction is noise
    assert (pose.heading_deg, pose.course_deg) == (pytest.approx(123.0), pytest.approx(123.0))


def test_a_gimbal_heartbeat_changes_neither_the_vehicle_nor_its_mode():
    registry = TelemetryRegistry()
    gimbal = D.MAVLink_heartbeat_message(26, D.MAV_AUTOPILOT_INVALID, 0, 0, D.MAV_STATE_ACTIVE, 3)
    registry.on_message(_received(gimbal, component_id=154))
    assert 5 not in registry.vehicles()  # a gimbal alone is no vehicle
    armed_auto = D.MAVLink_heartbeat_message(
        1, 3, D.MAV_MODE_FLAG_SAFETY_ARMED | D.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 10, D.MAV_STATE_ACTIVE, 3
    )
    registry.on_message(_received(armed_auto))
    registry.on_message(_received(gimbal, component_id=154))
    state = registry.get(5)
    assert (state.component_id, state.vehicle_type, state.autopilot, state.mode, state.armed) == (1, 1, 3, "AUTO", True)
    assert state.link.received == 2  # the gimbal's frames still count for the link


def _state_after(*messages):
    registry = TelemetryRegistry()
    for message in (_heartbeat(), *messages):
        registry.on_message(_received(message))
    return registry.get(5)


def _vfr_hud(airspeed_m_s: float, groundspeed_m_s: float = 0.0):
    return D.MAVLink_vfr_hud_message(airspeed_m_s, groundspeed_m_s, 0, 50, 100.0, 0.0)


@pytest.mark.parametrize(
    ("heading_deg", "airspeed_m_s", "wind_from_deg"), [(0.0, 100.0, 270.0), (90.0, 100.0, 0.0), (225.0, 30.0, 135.0)]
)
def test_the_wind_is_the_ground_velocity_less_the_airspeed_along_the_heading(heading_deg, airspeed_m_s, wind_from_deg):
    # The closed form: air velocity (airspeed along the heading) plus a 10 m/s wind blowing from wind_from_deg.
    heading, towards = math.radians(heading_deg), math.radians(wind_from_deg + 180.0)
    wind_east, wind_north = 10.0 * math.sin(towards), 10.0 * math.cos(towards)
    ground_east = airspeed_m_s * math.sin(heading) + wind_east
    ground_north = airspeed_m_s * math.cos(heading) + wind_north
    state = _state_after(_position(ground_north, ground_east, heading_deg), _vfr_hud(airspeed_m_s))
    assert state.airspeed_m_s == pytest.approx(airspeed_m_s)
    # cm/s velocities and cdeg headings: 0.01 m/s, plus 0.005 deg of the airspeed (0.01 m/s at 100 m/s).
    assert state.wind_m_s() == pytest.approx((wind_east, wind_north), abs=0.02)


def test_no_wind_without_a_reported_heading_an_airspeed_or_a_course():
    assert _state_after(_position(100.0, 0.0, 0.0)).wind_m_s() is None  # no VFR_HUD yet
    assert _state_after(_position(100.0, 0.0, None), _vfr_hud(95.0)).wind_m_s() is None  # heading off the velocity
    assert _state_after(_position(0.5, 0.0, 0.0), _vfr_hud(0.0)).wind_m_s() is None  # on the ground
    assert _state_after(_position(100.0, 0.0, 0.0), _vfr_hud(95.0)).wind_m_s() == pytest.approx((0.0, 5.0))


@pytest.mark.parametrize("airspeed_m_s", [float("nan"), float("inf"), -3.0, 1e9])
def test_an_implausible_airspeed_is_no_airspeed(airspeed_m_s):
    state = _state_after(_position(100.0, 0.0, 0.0), _vfr_hud(95.0), _vfr_hud(airspeed_m_s))
    assert state.airspeed_m_s is None and state.wind_m_s() is None
