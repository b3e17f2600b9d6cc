"""Injected faults seen over MAVLink from the running simulator, and the `recovery sim` flags that add them.

Telemetry is sped up (HEARTBEAT and GLOBAL_POSITION_INT every 50 ms of wall time), so at speedup 10 a
message is at most 0.5 s of simulated time behind the state it reports; every time below is simulated time
read from the vehicles' own time_boot_ms, so the checks do not depend on the machine's speed.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from pathlib import Path as FilePath

import pytest

from links.connection import ConnectionSettings, MavlinkConnection
from links.geodesy import LocalFrame
from links.mavlink_dialect import get_dialect
from links.mission_protocol import MissionClient
from links.mother_route import download_mother_route
from links.telemetry import RoleConfig, TelemetryRegistry
from sim import mission_items as mi
from sim.aircraft import MODE_AUTO, MODE_LOITER
from sim.recovery import load_event_log
from sim.vehicle_link import TelemetryRates
from tests.sim.helpers import ORIGIN, local_position, nav_item, scenario_document, speed_item, wait_until

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(60)]
d = get_dialect()
REPO = FilePath(__file__).resolve().parents[2]
FAST_TELEMETRY = TelemetryRates(heartbeat_s=0.05, global_position_int_s=0.05)


def listen(gcs, until_sim_s: float, timeout_s: float = 15.0, types=("HEARTBEAT", "GLOBAL_POSITION_INT")):
    """(sim time of the sender's latest GLOBAL_POSITION_INT, message) for everything heard until a vehicle
    reports until_sim_s or timeout_s of wall time passes."""
    heard = []
    latest_s: dict[int, float] = {}
    deadline = time.monotonic() + timeout_s
    last_beat = 0.0
    while time.monotonic() < deadline:
        if time.monotonic() - last_beat > 0.5:
            gcs.heartbeat()  # a udpin link answers only peers it keeps hearing from
            last_beat = time.monotonic()
        msg = gcs.connection.recv_match(type=list(types), blocking=True, timeout=0.1)
        if msg is None:
            continue
        src = msg.get_srcSystem()
        if msg.get_type() == "GLOBAL_POSITION_INT":
            latest_s[src] = msg.time_boot_ms / 1000.0
        heard.append((latest_s.get(src), msg))
        if max(latest_s.values(), default=0.0) >= until_sim_s:
            break
    return heard


def test_uav_loiter_is_seen_in_heartbeats_and_positions_then_auto_resumes_the_mission(start_sim):
    document = scenario_document(uavs=((1, 0.0, 0.0, 0.0),))
    document["events"] = [{"kind": "uav_loiter", "at_s": 10, "uav_id": 1, "duration_s": 20}]
    sim = start_sim(document, speedup=10.0, telemetry=FAST_TELEMETRY)
    gcs = start_sim.gcs(sim.port_of(1))
    mission = (speed_item(0, 20.0, current=1), nav_item(1, mi.NAV_WAYPOINT, 0.0, 5000.0))
    assert gcs.upload(1, mission) == d.MAV_MISSION_ACCEPTED
    assert sim.sim_time_s < 8.0  # the mission is flown before the fault
    heard = [(t, msg) for t, msg in listen(gcs, 62.0) if msg.get_srcSystem() == 1 and t is not None]
    modes = [(t, msg.custom_mode) for t, msg in heard if msg.get_type() == "HEARTBEAT"]
    # Each heartbeat left at most 0.5 s after its time stamp: 1 s of slack either side of the switches.
    assert {mode for t, mode in modes if t < 9.0} == {MODE_AUTO}
    assert {mode for t, mode in modes if 11.0 < t < 29.0} == {MODE_LOITER}
    assert {mode for t, mode in modes if t > 31.0} == {MODE_AUTO}
    assert max(t for t, _ in modes) >= 61.0
    positions = [
        (msg.time_boot_ms / 1000.0, local_position(msg.lat / 1e7, msg.lon / 1e7), msg.hdg / 100.0)
        for _t, msg in heard
        if msg.get_type() == "GLOBAL_POSITION_INT"
    ]
    # North at 20 m/s, LOITER from (0, 200): a clockwise circle of R = 100 m about (100, 200) for 20 s.
    on_circle = [p for t, p, _ in positions if 10.2 <= t <= 30.0]
    assert len(on_circle) > 10
    assert all(math.hypot(p.east_m - 100.0, p.north_m - 200.0) == pytest.approx(100.0, abs=1.5) for p in on_circle)
    # Back in AUTO it flies for its waypoint again, straight from where it left the circle (30 s later, as in
    # the in-process test, it has turned about and is on that line).
    _t, last, heading_deg = positions[-1]
    bearing_deg = math.degrees(math.atan2(0.0 - last.east_m, 5000.0 - last.north_m)) % 360.0
    assert abs((heading_deg - bearing_deg + 180.0) % 360.0 - 180.0) < 5.0
    kinds = [(e.kind, e.time_s) for e in sim.events()]
    assert kinds == [("uav_loiter", pytest.approx(10.0)), ("uav_loiter_end", pytest.approx(30.0))]


def test_mother_reroute_is_in_a_fresh_download_of_her_mission(start_sim):
    segments = [
        {"kind": "line", "length_m": 1500.0},
        {"kind": "arc", "length_m": 0.5 * math.pi * 800.0, "radius_m": 800.0, "turn": "right"},
        {"kind": "line", "length_m": 6000.0},
    ]
    document = scenario_document()
    document["events"] = [{"kind": "mother_reroute", "at_s": 20, "segments": segments}]
    sim = start_sim(document, speedup=10.0, mother_system_id=250)
    frame = LocalFrame(ORIGIN)
    with MavlinkConnection(ConnectionSettings((f"udpout:127.0.0.1:{sim.port_of(250)}",))) as connection:
        registry = TelemetryRegistry(RoleConfig(250)).attach(connection)
        assert registry.wait_for_pose([250], 5.0)
        before = download_mother_route(MissionClient(connection, 250), frame)
        assert sim.sim_time_s < 20.0
        assert wait_until(lambda: sim.sim_time_s > 21.0, timeout_s=10.0)
        # MISSION_CURRENT reports the new mission: its first leg (item 2) of 5 items.
        assert wait_until(lambda: registry.get(250).mission.total_items == 5, timeout_s=5.0)
        assert registry.get(250).mission.current_seq == 2
        after = download_mother_route(MissionClient(connection, 250), frame)
    # Where legs meet the decoded route holds 1e-6 m corners (links.mission_encoding): the legs are the rest.
    legs = [segment for segment in after.path.segments if segment.length_m > 1e-3]
    assert [round(leg.length_m, 1) for leg in legs] == [1500.0, round(0.5 * math.pi * 800.0, 1), 6000.0]
    assert [round(s.length_m, 1) for s in before.path.segments if s.length_m > 1e-3] == [3000.0, 628.3, 2000.0]
    # From her pose at 20 s: 600 m east of her start, heading east, then a right turn of radius 800 m.
    assert (after.path.start.east_m, after.path.start.north_m) == pytest.approx((600.0, -3000.0), abs=1.0)
    assert legs[1].radius_m == pytest.approx(800.0, rel=1e-3) and legs[1].turn_rad < 0
    assert after.item_count == 5 and after.speed_m_s == pytest.approx(30.0)
    [reroute] = sim.events()
    assert (reroute.kind, reroute.uav_id, reroute.time_s) == ("mother_reroute", 250, pytest.approx(20.0))


def test_failed_capture_is_logged_with_a_reason_and_the_uav_stays_airborne(start_sim, tmp_path):
    document = scenario_document(uavs=((1, 600.0, -3000.0, 90.0),), service_time_s=30.0)
    document["events"] = [{"kind": "capture_failed", "at_s": 0, "uav_id": 1}]
    log = tmp_path / "events.json"
    sim = start_sim(document, speedup=40.0, event_log_path=str(log))
    gcs = start_sim.gcs(sim.port_of(1))
    assert wait_until(lambda: sim.sim_time_s > 60.0, timeout_s=10.0)
    [failed] = sim.events()
    assert failed.kind == "capture_failed" and failed.time_s == pytest.approx(50.0, abs=0.15)
    assert "capture_failed" in failed.reason and failed.miss_distance_m == pytest.approx(100.0, abs=1.5)
    assert [(e.kind, e.reason) for e in load_event_log(log)] == [(failed.kind, failed.reason)]
    heartbeat = gcs.wait("HEARTBEAT", src=1)
    assert heartbeat is not None and heartbeat.base_mode & d.MAV_MODE_FLAG_SAFETY_ARMED
    assert heartbeat.system_status == d.MAV_STATE_ACTIVE
    position = gcs.wait("GLOBAL_POSITION_INT", src=1)
    assert position is not None and math.hypot(position.vx, position.vy) == pytest.approx(2000.0, abs=1.0)
    assert not sim.snapshot(1).captured


def test_joined_uavs_are_heard_with_their_system_ids_after_at_s_only_and_take_missions(start_sim):
    document = scenario_document(uavs=((1, 0.0, 0.0, 0.0),))
    joining = [{"id": 31, "east_m": 500.0, "north_m": 0.0, "heading_deg": 90.0}, {"id": 32, "east_m": -500.0}]
    joining[1].update(north_m=0.0, heading_deg=0.0)
    document["events"] = [{"kind": "uav_join", "at_s": 15, "uavs": joining}]
    sim = start_sim(document, speedup=10.0, telemetry=FAST_TELEMETRY)
    assert sim.addresses()[0].system_ids == (1, 250, 31, 32)
    gcs = start_sim.gcs(sim.port_of(31))
    heard = listen(gcs, 25.0)
    first_heard_s = {}
    for _t, msg in heard:
        first_heard_s.setdefault(msg.get_srcSystem(), msg)
    assert {1, 250, 31, 32} <= set(first_heard_s)
    assert min(msg.time_boot_ms for t, msg in heard if msg.get_type() == "GLOBAL_POSITION_INT") < 10_000
    for sysid in (31, 32):
        own = [msg for _t, msg in heard if msg.get_srcSystem() == sysid and msg.get_type() == "GLOBAL_POSITION_INT"]
        assert own and min(msg.time_boot_ms for msg in own) >= 15_000
        # Nothing from it before UAV 1 had reported 15 s.
        index = next(i for i, (_t, msg) in enumerate(heard) if msg.get_srcSystem() == sysid)
        assert max(t for t, msg in heard[:index] if msg.get_srcSystem() == 1 and t is not None) >= 14.5
    position = local_position(own[0].lat / 1e7, own[0].lon / 1e7)
    assert position.east_m == pytest.approx(-500.0, abs=1.0)  # UAV 32 starts where its join put it
    mission = (speed_item(0, 25.0, current=1), nav_item(1, mi.NAV_WAYPOINT, 500.0, 4000.0))
    assert gcs.upload(31, mission) == d.MAV_MISSION_ACCEPTED
    assert gcs.download(31) == list(mission)
    assert [(e.kind, e.uav_id) for e in sim.events()] == [("uav_join", 31), ("uav_join", 32)]


def test_uav_link_loss_silences_it_both_ways_while_it_flies_on(start_sim):
    document = scenario_document(uavs=((1, 0.0, 0.0, 0.0), (2, 1000.0, 0.0, 0.0)))
    document["events"] = [{"kind": "uav_link_loss", "at_s": 10, "uav_id": 1, "duration_s": 20}]
    sim = start_sim(document, speedup=10.0, telemetry=FAST_TELEMETRY)
    gcs = start_sim.gcs(sim.port_of(1))
    mission = (speed_item(0, 20.0, current=1), nav_item(1, mi.NAV_WAYPOINT, 0.0, 5000.0))
    assert gcs.upload(1, mission) == d.MAV_MISSION_ACCEPTED
    assert wait_until(lambda: sim.sim_time_s > 15.0, timeout_s=10.0)
    # Sent while it hears nothing: lost, so it stays in AUTO.
    for _ in range(3):
        gcs.connection.mav.set_mode_send(1, d.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MODE_LOITER)
    heard = listen(gcs, 40.0)
    # UAV 2's clock (the latest time it reported) when each of UAV 1's messages arrived.
    clock_s = 0.0
    heard_from_1_at_s = []
    for t, msg in heard:
        if msg.get_srcSystem() == 2 and t is not None:
            clock_s = t
        elif msg.get_srcSystem() == 1:
            heard_from_1_at_s.append((clock_s, msg))
    # Telemetry is at most 0.5 s behind: nothing from UAV 1 from 11 s to 30 s of UAV 2's clock.
    assert not [msg for at_s, msg in heard_from_1_at_s if 11.0 < at_s < 30.0]
    assert [at_s for at_s, _ in heard_from_1_at_s if at_s > 30.0], "UAV 1 was not heard again"
    positions = [msg for _at_s, msg in heard_from_1_at_s if msg.get_type() == "GLOBAL_POSITION_INT"]
    after = [msg for msg in positions if msg.time_boot_ms > 31_000]
    assert after and all(msg.time_boot_ms < 10_600 or msg.time_boot_ms > 29_400 for msg in positions)
    # It flew on north at 20 m/s meanwhile: where it is heard again is where its mission put it.
    first = min(after, key=lambda msg: msg.time_boot_ms)
    north_m = local_position(first.lat / 1e7, first.lon / 1e7).north_m
    assert north_m == pytest.approx(20.0 * first.time_boot_ms / 1000.0, abs=25.0)
    modes = {msg.custom_mode for _at_s, msg in heard_from_1_at_s if msg.get_type() == "HEARTBEAT"}
    assert modes == {MODE_AUTO}
    assert [(e.kind, e.time_s) for e in sim.events()] == [
        ("uav_link_loss", pytest.approx(10.0)),
        ("uav_link_loss_end", pytest.approx(30.0)),
    ]


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "gcs.cli", "sim", *args], cwd=REPO, capture_output=True, text=True, timeout=60
    )


def test_recovery_sim_flags_add_events_from_files_and_the_command_line(tmp_path):
    scenario = tmp_path / "scenario.json"
    scenario.write_text(json.dumps(scenario_document(uavs=((1, 600.0, -3000.0, 90.0), (2, 0.0, 3000.0, 0.0)))))
    events = tmp_path / "events.json"
    join = {"kind": "uav_join", "at_s": 5, "uavs": [{"id": 9, "east_m": 0, "north_m": 0, "heading_deg": 0}]}
    events.write_text(json.dumps({"events": [join]}))
    log = tmp_path / "log.json"
    result = run_cli(
        str(scenario),
        "--mavlink",
        "udpin:127.0.0.1:0",
        "--speedup",
        "0",
        "--duration-s",
        "80",
        "--event-log",
        str(log),
        "--events",
        str(events),
        "--event",
        "capture_failed:at_s=0,uav_id=1",
        "--event",
        "uav_loiter:at_s=10,uav_id=9,duration_s=20.5",
    )
    assert result.returncode == 0, result.stderr
    lines = [json.loads(line) for line in result.stdout.splitlines()]
    assert lines[0]["system_ids"] == [1, 2, 250, 9]
    summary = [(e["kind"], e["uav_id"], e["time_s"]) for e in lines[-1]["events"]]
    assert summary == [
        ("uav_join", 9, pytest.approx(5.0)),
        ("uav_loiter", 9, pytest.approx(10.0)),
        ("uav_loiter_end", 9, pytest.approx(30.5)),
        ("capture_failed", 1, pytest.approx(50.0, abs=0.15)),
    ]
    assert [e.kind for e in load_event_log(log)] == [kind for kind, _, _ in summary]


@pytest.mark.parametrize(
    "flags, message",
    [
        (["--event", "capture_failed:at_s=0,uav_id=99"], "--event[0].uav_id: no UAV 99 in the scenario"),
        (["--event", "uav_loiter:at_s=soon,uav_id=1"], "--event[0].at_s: must be a number"),
        (["--event", "uav_loiter"], "--event[0]: must look like KIND:key=value"),
        (["--event", "explode:at_s=1"], "--event[0].kind: must be one of"),
        (["--event", '{"kind": "mother_reroute", "at_s": 1}'], "--event[0].segments: must be a non-empty list"),
    ],
)
def test_recovery_sim_refuses_a_bad_event_naming_it(tmp_path, flags, message):
    scenario = tmp_path / "scenario.json"
    scenario.write_text(json.dumps(scenario_document()))
    result = run_cli(str(scenario), "--mavlink", "udpin:127.0.0.1:0", "--duration-s", "1", *flags)
    assert result.returncode == 2
    assert message in result.stderr


def test_recovery_sim_refuses_a_bad_events_file_naming_the_entry(tmp_path):
    scenario = tmp_path / "scenario.json"
    scenario.write_text(json.dumps(scenario_document()))
    events = tmp_path / "events.json"
    events.write_text(json.dumps([{"kind": "capture_failed", "at_s": -3, "uav_id": 1}]))
    result = run_cli(str(scenario), "--mavlink", "udpin:127.0.0.1:0", "--events", str(events))
    assert result.returncode == 2
    assert f"--events {events}[0].at_s: must be >= 0" in result.stderr
