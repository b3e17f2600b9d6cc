"""Several mothers over MAVLink: each one's route downloaded from her own system id, and a UAV mission naming its
mother (DO_FOLLOW) through MAVSDK's MissionRaw, an independent MAVLink implementation."""

from __future__ import annotations

import math

import pytest

from links.connection import ConnectionSettings, MavlinkConnection
from links.geodesy import LocalFrame
from links.mission_encoding import EncodingOptions, decode_mission, encode_path
from links.mission_items import MAV_CMD_DO_FOLLOW, float32
from links.mission_items import MissionItem as LinksItem
from links.mission_protocol import MissionClient
from links.mother_route import download_mother_route
from links.telemetry import RoleConfig, TelemetryRegistry
from planner.path import Path, Pose, Segment
from sim import mission_items as mi
from tests.sim.helpers import ORIGIN, east_line, mothers_document, wait_until

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(60)]


def _two_mothers() -> dict:
    arc_route = {
        "start": {"east_m": 0.0, "north_m": 5000.0, "heading_deg": 0.0},
        "segments": [
            {"kind": "line", "length_m": 1200.0},
            {"kind": "arc", "length_m": 0.5 * math.pi * 600.0, "radius_m": 600.0, "turn": "right"},
            {"kind": "line", "length_m": 5000.0},
        ],
    }
    return mothers_document(
        ((1, 0.0, -3000.0, 0.0),),
        [
            {"system_id": 250, "route": east_line(-1000.0, 0.0, length_m=8000.0)},
            {"system_id": 251, "speed_m_s": 40.0, "route": arc_route},
        ],
    )


def test_a_ground_station_downloads_each_mothers_route_from_her_own_system_id(start_sim):
    sim = start_sim(_two_mothers(), speedup=5.0)  # one link serving every vehicle
    assert sim.mother_system_ids == (250, 251) and sim.mother_system_id == 250
    frame = LocalFrame(ORIGIN)
    with MavlinkConnection(ConnectionSettings((f"udpout:127.0.0.1:{sim.port_of(251)}",))) as connection:
        registry = TelemetryRegistry(RoleConfig(250)).attach(connection)
        assert registry.wait_for_pose([1, 250, 251], 5.0)  # each heard under her own system id
        routes = {sysid: download_mother_route(MissionClient(connection, sysid), frame) for sysid in (250, 251)}
    legs = {sysid: [s for s in route.path.segments if s.length_m > 1e-3] for sysid, route in routes.items()}
    assert [round(leg.length_m, 1) for leg in legs[250]] == [8000.0]
    assert [round(leg.length_m, 1) for leg in legs[251]] == [1200.0, round(0.5 * math.pi * 600.0, 1), 5000.0]
    assert legs[251][1].radius_m == pytest.approx(600.0, rel=1e-3) and legs[251][1].turn_rad < 0
    assert (routes[250].speed_m_s, routes[251].speed_m_s) == pytest.approx((30.0, 40.0))
    assert (routes[250].path.start.east_m, routes[250].path.start.north_m) == pytest.approx((-1000.0, 0.0), abs=0.02)
    assert (routes[251].path.start.east_m, routes[251].path.start.north_m) == pytest.approx((0.0, 5000.0), abs=0.02)


def test_a_mission_naming_its_mother_goes_through_mavsdk_mission_raw_unchanged(start_sim):
    pytest.importorskip("mavsdk")
    from mavsdk.plugins.mission_raw import MissionRaw

    from tests.sim.test_mavsdk_peer import assert_same_items, mavsdk_ground_station, to_mavsdk

    frame = LocalFrame(ORIGIN)
    path = Path(Pose(0.0, -3000.0, math.pi / 2), (Segment.line(1000.0), Segment.arc(500.0, -1.0), Segment.line(800.0)))
    encoded = encode_path(path, frame, EncodingOptions(speed_m_s=20.0, mother_system_id=251)).items
    assert encoded[1].command == MAV_CMD_DO_FOLLOW
    items = tuple(_sim_item(seq, item) for seq, item in enumerate(encoded))
    sim = start_sim(_two_mothers(), speedup=5.0, port_per_vehicle_base=0)
    with mavsdk_ground_station(sim.port_of(1)) as system:
        assert system.get_system_id() == 1
        mission_raw = MissionRaw(system)
        mission_raw.upload_mission(to_mavsdk(items))
        downloaded = mission_raw.download_mission()
    assert_same_items(downloaded, items)
    assert wait_until(lambda: sim.snapshot(1).mission_count == len(items))
    back = [
        LinksItem(m.command, m.frame, m.param1, m.param2, m.param3, m.param4, m.x, m.y, m.z, m.autocontinue)
        for m in downloaded
    ]
    decoded = decode_mission(back, frame)
    assert decoded.mother_system_id == 251
    assert decoded.path == decode_mission(back[:1] + back[2:], frame).path  # the same path without the item


def _sim_item(seq: int, item: LinksItem) -> mi.MissionItem:
    """The item as MISSION_ITEM_INT carries it (float32 params), so what comes back can be compared exactly."""
    params = (float32(value) for value in item.params())
    return mi.MissionItem(
        seq, item.frame, item.command, int(seq == 0), item.autocontinue, *params, item.x, item.y, float32(item.z)
    )
