"""The opt-in ArduPilot mission-storage mode, against AP_Mission's rules and through pymavlink on the wire."""

from __future__ import annotations

import argparse
import json
import math
import time

import pytest

from gcs.commands import sim as sim_command
from links.mavlink_dialect import get_dialect
from sim import mission_items as mi
from sim.ardupilot_storage import packed_loiter_radius_m
from sim.config import SimConfig
from sim.errors import ConfigError
from sim.geodesy import local_to_latlon
from sim.guidance import GuidanceTuning
from sim.kinematics import KinematicState, VehicleLimits
from sim.navigator import Navigator, SpeedChanged
from sim.scenario import parse_scenario
from tests.sim.helpers import ORIGIN, nav_item, scenario_document

d = get_dialect()
CRUISE_UP_M = 100.0  # SimConfig's default initial altitude above the origin
AIRSPEED, GROUND_SPEED = 0.0, 1.0  # DO_CHANGE_SPEED param1


def speed_change(seq: int, speed_type: float, speed_m_s: float) -> mi.MissionItem:
    return mi.MissionItem(seq, mi.FRAME_MISSION, mi.DO_CHANGE_SPEED, 0, 1, speed_type, speed_m_s, -1.0, 0.0, 0, 0, 0.0)


def ap_mission_radius_m(param3: float) -> float:
    """AP_Mission's own arithmetic, written out as in AP_Mission.cpp: uint16 casts, /10 with a flag above 255."""
    radius_m = abs(param3)
    stored = int(radius_m) if radius_m <= 255 else min(int(radius_m) // 10, 255) * 10
    return -float(stored) if param3 < 0 else float(stored)


@pytest.mark.parametrize(
    "param3",
    [
        0.0,
        1.0,
        100.6,
        255.0,
        255.9,
        256.0,
        259.9,
        300.0,
        305.9,
        1234.5,
        2550.0,
        2559.0,
        2600.0,
        9999.0,
        -80.2,
        -257.0,
        -1000.0,
    ],
)
def test_loiter_radius_packing_matches_ap_mission(param3):
    assert packed_loiter_radius_m(param3) == ap_mission_radius_m(param3)


def test_loiter_radius_packing_known_values():
    # Independent of the formula above: whole metres, then 10 m steps, at most 2550 m, sign kept.
    assert [packed_loiter_radius_m(r) for r in (100.6, 255.0, 256.0, 305.9, -257.0, 3000.0)] == [
        100.0,
        255.0,
        250.0,
        300.0,
        -250.0,
        2550.0,
    ]


def test_unknown_mission_storage_is_refused():
    with pytest.raises(ConfigError, match="mission_storage"):
        SimConfig(parse_scenario(scenario_document()), mission_storage="px4")


def _speeds_after(items, ground_speed_is_minimum: bool, cruise_m_s: float = 20.0) -> list[float]:
    navigator = Navigator(
        ORIGIN,
        VehicleLimits(95.0),
        GuidanceTuning(),
        100.0,
        first_flown_seq=1,
        ground_speed_is_minimum=ground_speed_is_minimum,
    )
    navigator.replace_mission(tuple(items))
    navigator.command(KinematicState(0.0, 0.0, math.pi / 2, cruise_m_s, CRUISE_UP_M), 0.0)
    return [event.speed_m_s for event in navigator.drain_events() if isinstance(event, SpeedChanged)]


def test_ground_speed_is_only_a_minimum_and_airspeed_sets_the_cruise():
    home = nav_item(0, mi.NAV_WAYPOINT, 0.0, 0.0)
    far = nav_item(5, mi.NAV_WAYPOINT, 0.0, 5000.0)
    items = [
        home,
        speed_change(1, GROUND_SPEED, 15.0),
        speed_change(2, AIRSPEED, 24.0),
        speed_change(3, GROUND_SPEED, 28.0),
        speed_change(4, AIRSPEED, 22.0),
        far,
    ]
    # 15 ground: the cruise (20) is faster, kept; 24 air: cruise; 28 ground: raises it; 22 air: the floor holds.
    assert _speeds_after(items, ground_speed_is_minimum=True) == [20.0, 24.0, 28.0, 28.0]
    # The default (verbatim) vehicle takes every param2 as the new speed.
    assert _speeds_after(items, ground_speed_is_minimum=False) == [15.0, 24.0, 28.0, 22.0]


def _home_of_uav_1() -> mi.MissionItem:
    """UAV 1 of the default scenario starts at the origin, at CRUISE_UP_M: its home, as ArduPilot returns it."""
    latlon = local_to_latlon(0.0, 0.0, ORIGIN)
    return mi.MissionItem(
        0,
        mi.FRAME_GLOBAL,
        mi.NAV_WAYPOINT,
        0,
        1,
        0.0,
        0.0,
        0.0,
        0.0,
        round(latlon.lat_deg * 1e7),
        round(latlon.lon_deg * 1e7),
        ORIGIN.alt_m + CRUISE_UP_M,
    )


def _loiter_mission() -> list[mi.MissionItem]:
    # Radii exact in float32 (MISSION_ITEM_INT carries float params). Item 0 is not home on purpose: a far
    # waypoint, as a planner that forgot the home slot sends.
    return [
        nav_item(0, mi.NAV_WAYPOINT, 5000.0, 0.0, z=50.0),
        speed_change(1, AIRSPEED, 20.0),
        nav_item(2, mi.NAV_WAYPOINT, 0.0, 500.0),
        nav_item(3, mi.NAV_LOITER_TURNS, 0.0, 1200.0, param1=1.0, param3=305.5),
        nav_item(4, mi.NAV_LOITER_TURNS, 0.0, 2500.0, param1=2.0, param3=-257.25),
        nav_item(5, mi.NAV_LOITER_TURNS, 0.0, 4000.0, param1=3.0, param3=180.5),
        nav_item(6, mi.NAV_WAYPOINT, 0.0, 6000.0),
    ]


@pytest.mark.sitl
def test_download_returns_home_in_item_0_and_packed_loiter_radii(start_sim):
    sim = start_sim(speedup=5.0, mission_storage="ardupilot")
    gcs = start_sim.gcs(sim.port_of(1))
    sent = _loiter_mission()
    assert gcs.upload(1, sent) == d.MAV_MISSION_ACCEPTED
    got = gcs.download(1)
    assert len(got) == len(sent)
    assert got[0] == _home_of_uav_1()  # field by field: frame GLOBAL, NAV_WAYPOINT, home lat/lon, MSL altitude
    radii = {3: 300.0, 4: -250.0, 5: 180.0}
    for item_sent, item_got in zip(sent[1:], got[1:], strict=True):
        assert item_got.param3 == radii.get(item_sent.seq, item_sent.param3), item_sent.seq
        assert item_got == mi.MissionItem(**{**_fields(item_sent), "param3": item_got.param3}), item_sent.seq


def _fields(item: mi.MissionItem) -> dict:
    return {name: getattr(item, name) for name in mi.MissionItem.__slots__}


@pytest.mark.sitl
def test_verbatim_default_stores_item_0_as_sent(start_sim):
    sim = start_sim(speedup=5.0)
    gcs = start_sim.gcs(sim.port_of(1))
    sent = _loiter_mission()
    assert gcs.upload(1, sent) == d.MAV_MISSION_ACCEPTED
    assert gcs.download(1) == sent


@pytest.mark.sitl
@pytest.mark.slow
def test_item_0_is_never_flown_and_set_current_0_means_1(start_sim):
    sim = start_sim(speedup=20.0, mission_storage="ardupilot")
    gcs = start_sim.gcs(sim.port_of(1))
    sent = _loiter_mission()
    assert gcs.upload(1, sent) == d.MAV_MISSION_ACCEPTED
    assert gcs.wait("MISSION_CURRENT", src=1, condition=lambda m: m.seq == 1 and m.total == len(sent)) is not None
    # Item 2 is 500 m north of the start: reached after about 25 s, and it is the first waypoint reached.
    reached = gcs.wait("MISSION_ITEM_REACHED", src=1, timeout_s=10.0)
    assert reached is not None and reached.seq == 2
    snapshot = sim.snapshot(1)
    assert abs(snapshot.state.east_m) < 5.0 and snapshot.state.north_m == pytest.approx(500.0, abs=60.0)
    gcs.mav.mission_set_current_send(1, 1, 0)
    assert gcs.wait("MISSION_CURRENT", src=1, condition=lambda m: m.seq in (0, 1), timeout_s=3.0).seq == 1
    assert gcs.command_long(1, d.MAV_CMD_DO_SET_MISSION_CURRENT, 0).result == d.MAV_RESULT_ACCEPTED
    assert gcs.wait("MISSION_CURRENT", src=1, condition=lambda m: m.seq in (0, 1), timeout_s=3.0).seq == 1
    # Still never item 0: flying to item 2 again, not to the far waypoint sent in item 0 (5 km east).
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline:
        assert sim.snapshot(1).current_seq != 0
        time.sleep(0.05)
    assert sim.snapshot(1).state.east_m < 300.0


@pytest.mark.sitl
@pytest.mark.slow
def test_ground_speed_change_on_the_wire_keeps_the_faster_cruise(start_sim):
    sim = start_sim(speedup=20.0, mission_storage="ardupilot")
    gcs = start_sim.gcs(sim.port_of(1))
    far = nav_item(3, mi.NAV_WAYPOINT, 0.0, 8000.0)
    mission = [
        nav_item(0, mi.NAV_WAYPOINT, 0.0, 0.0),
        speed_change(1, AIRSPEED, 24.0),
        speed_change(2, GROUND_SPEED, 15.0),
        far,
    ]
    assert gcs.upload(1, mission) == d.MAV_MISSION_ACCEPTED
    assert gcs.wait("MISSION_CURRENT", src=1, condition=lambda m: m.seq == 3, timeout_s=5.0) is not None
    assert gcs.wait("VFR_HUD", src=1, condition=lambda m: abs(m.groundspeed - 24.0) < 1e-3) is not None
    time.sleep(0.5)
    assert sim.snapshot(1).state.speed_m_s == pytest.approx(24.0)  # not 15
    faster = [mission[0], speed_change(1, GROUND_SPEED, 28.0), nav_item(2, mi.NAV_WAYPOINT, 0.0, 8000.0)]
    assert gcs.upload(1, faster) == d.MAV_MISSION_ACCEPTED
    assert gcs.wait("VFR_HUD", src=1, condition=lambda m: abs(m.groundspeed - 28.0) < 1e-3) is not None


def test_cli_mission_storage_option_reaches_the_config(tmp_path):
    scenario_path = tmp_path / "scenario.json"
    scenario_path.write_text(json.dumps(scenario_document()))
    parser = argparse.ArgumentParser()
    sim_command.register(parser.add_subparsers())
    chosen = parser.parse_args(["sim", str(scenario_path), "--mission-storage", "ardupilot"])
    assert sim_command.config_from_args(chosen).mission_storage == "ardupilot"
    default = parser.parse_args(["sim", str(scenario_path)])
    assert sim_command.config_from_args(default).mission_storage == "verbatim"
    with pytest.raises(SystemExit):
        parser.parse_args(["sim", str(scenario_path), "--mission-storage", "px4"])
