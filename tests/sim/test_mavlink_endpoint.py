"""The simulator as an autopilot on the wire, driven by pymavlink over loopback UDP."""

from __future__ import annotations

import threading
import time

import pytest

from links.mavlink_dialect import get_dialect
from sim import mission_items as mi
from sim.aircraft import MODE_AUTO, MODE_CRUISE
from tests.sim.helpers import GCS_COMPONENT_ID, GCS_SYSTEM_ID, lines_arcs_loiter_mission, nav_item

pytestmark = pytest.mark.sitl
d = get_dialect()


def test_telemetry_identity_and_simulated_time(start_sim):
    sim = start_sim(speedup=10.0)
    gcs = start_sim.gcs(sim.port_of(1))
    heartbeat = gcs.wait("HEARTBEAT", src=1)
    assert heartbeat.type == d.MAV_TYPE_FIXED_WING and heartbeat.autopilot == d.MAV_AUTOPILOT_ARDUPILOTMEGA
    assert heartbeat.custom_mode == MODE_AUTO and heartbeat.base_mode & d.MAV_MODE_FLAG_SAFETY_ARMED
    first = gcs.wait("GLOBAL_POSITION_INT", src=1)
    wall_start = time.monotonic()
    time.sleep(1.0)
    later = gcs.wait("GLOBAL_POSITION_INT", src=1, condition=lambda m: m.time_boot_ms > first.time_boot_ms + 5000)
    wall_elapsed = time.monotonic() - wall_start
    sim_elapsed_s = (later.time_boot_ms - first.time_boot_ms) / 1000
    assert 5.0 < sim_elapsed_s < 10.0 * wall_elapsed + 3.0  # timestamps follow sim time, 10x the wall clock
    # UAV 1 starts at the origin heading north at 20 m/s and holds that course without a mission.
    assert later.hdg == 0 and later.vx == 2000 and abs(later.vy) <= 1
    system_time = gcs.wait("SYSTEM_TIME", src=1)
    assert system_time.time_unix_usec == pytest.approx(1_700_000_000e6 + system_time.time_boot_ms * 1e3, abs=2e3)
    hud = gcs.wait("VFR_HUD", src=1)
    assert hud.groundspeed == pytest.approx(20.0) and hud.heading == 0
    for kind in ("ATTITUDE", "SYS_STATUS", "MISSION_CURRENT"):
        assert gcs.wait(kind, src=1) is not None, kind
    assert gcs.wait("HEARTBEAT", src=250) is not None  # the mother shares the endpoint


def test_upload_download_round_trip_and_mission_is_flown(start_sim):
    sim = start_sim(speedup=20.0)
    gcs = start_sim.gcs(sim.port_of(1))
    items = lines_arcs_loiter_mission()
    assert gcs.upload(1, items) == d.MAV_MISSION_ACCEPTED
    assert gcs.download(1) == list(items)
    reached = gcs.wait("MISSION_ITEM_REACHED", src=1, timeout_s=10.0, condition=lambda m: m.seq == 1)
    assert reached is not None
    current = gcs.wait("MISSION_CURRENT", src=1, condition=lambda m: m.seq >= 2)
    assert current.total == len(items) and current.mission_state == d.MISSION_STATE_ACTIVE
    assert sim.snapshot(1).state.speed_m_s == pytest.approx(22.0)  # the DO_CHANGE_SPEED item


def test_legacy_mission_item_and_request_are_answered(start_sim):
    sim = start_sim()
    gcs = start_sim.gcs(sim.port_of(1))
    item = nav_item(0, mi.NAV_WAYPOINT, 100.0, 200.0)
    gcs.mav.mission_count_send(1, 1, 1, 0)
    assert gcs.wait(["MISSION_REQUEST_INT", "MISSION_REQUEST"], src=1).seq == 0
    gcs.mav.mission_item_send(1, 1, 0, item.frame, item.command, 0, 1, 0, 0, 0, 0, item.lat_deg, item.lon_deg, item.z)
    assert gcs.wait("MISSION_ACK", src=1).type == d.MAV_MISSION_ACCEPTED
    gcs.mav.mission_request_send(1, 1, 0, 0)
    legacy = gcs.wait("MISSION_ITEM", src=1)
    # MISSION_ITEM carries float32 degrees: one ulp at 47 deg is 3.8e-6 deg (0.4 m), hence the legacy
    # message's tolerance, and the stored degE7 value is within one ulp (38 units) of the original.
    assert legacy.x == pytest.approx(item.lat_deg, abs=4e-6) and legacy.y == pytest.approx(item.lon_deg, abs=4e-6)
    stored = gcs.download(1)[0]
    assert abs(stored.x - item.x) <= 38 and abs(stored.y - item.y) <= 38


def _wpl_line(seq, current, frame, command, p1, p2, p3, p4, x, y, z, autocontinue) -> str:
    """One line in exactly mavwp's own save format."""
    return "\t".join(
        [
            f"{seq:d}",
            f"{current:d}",
            f"{frame:d}",
            f"{command:d}",
            *(f"{value:f}" for value in (p1, p2, p3, p4, x, y, z)),
            f"{autocontinue:d}",
        ]
    )


def test_mavwp_loader_round_trips_a_qgc_wpl_110_file(start_sim, tmp_path):
    from links.mavlink_dialect import get_mavwp

    mavwp = get_mavwp()
    sim = start_sim()
    gcs = start_sim.gcs(sim.port_of(1))
    source = tmp_path / "mission.txt"
    lines = ["QGC WPL 110"]
    for item in lines_arcs_loiter_mission():
        frame = mi.FRAME_GLOBAL_RELATIVE_ALT if item.frame == mi.FRAME_GLOBAL_RELATIVE_ALT_INT else item.frame
        # Six decimals, as mavwp writes them, so the text itself must survive the round trip.
        lines.append(
            _wpl_line(
                item.seq,
                0,
                frame,
                item.command,
                item.param1,
                item.param2,
                item.param3,
                item.param4,
                round(item.lat_deg, 6),
                round(item.lon_deg, 6),
                item.z,
                1,
            )
        )
    source.write_text("\n".join(lines) + "\n")
    loader = mavwp.MAVWPLoader(target_system=1, target_component=1)
    assert loader.load(str(source)) == len(lines) - 1
    uploaded = []
    for index in range(loader.count()):
        w = loader.wp(index)
        scale = 1e7 if w.frame != mi.FRAME_MISSION else 1.0
        uploaded.append(
            mi.MissionItem(
                w.seq,
                w.frame,
                w.command,
                w.current,
                w.autocontinue,
                w.param1,
                w.param2,
                w.param3,
                w.param4,
                round(w.x * scale),
                round(w.y * scale),
                w.z,
            )
        )
    assert gcs.upload(1, uploaded) == d.MAV_MISSION_ACCEPTED
    downloaded = gcs.download(1)
    assert downloaded == uploaded  # field by field
    back = mavwp.MAVWPLoader(target_system=1, target_component=1)
    for item in downloaded:
        scale = 1e7 if item.frame != mi.FRAME_MISSION else 1.0
        back.add(
            d.MAVLink_mission_item_message(
                1,
                1,
                item.seq,
                item.frame,
                item.command,
                item.current,
                item.autocontinue,
                item.param1,
                item.param2,
                item.param3,
                item.param4,
                item.x / scale,
                item.y / scale,
                item.z,
            )
        )
    saved = tmp_path / "saved.txt"
    back.save(str(saved))
    assert saved.read_text() == source.read_text()


def test_commands_params_clear_and_set_current(start_sim):
    sim = start_sim(speedup=5.0)
    gcs = start_sim.gcs(sim.port_of(1))
    ack = gcs.command_long(1, d.MAV_CMD_REQUEST_MESSAGE, d.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert ack.result == d.MAV_RESULT_ACCEPTED
    assert ack.target_system == GCS_SYSTEM_ID and ack.target_component == GCS_COMPONENT_ID
    version = gcs.wait("AUTOPILOT_VERSION", src=1)
    assert version.capabilities & d.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    assert gcs.command_long(1, 31999).result == d.MAV_RESULT_UNSUPPORTED
    # Modes
    assert (
        gcs.command_long(1, d.MAV_CMD_DO_SET_MODE, d.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MODE_CRUISE).result
        == d.MAV_RESULT_ACCEPTED
    )
    assert gcs.wait("HEARTBEAT", src=1, condition=lambda m: m.custom_mode == MODE_CRUISE) is not None
    assert gcs.command_long(1, d.MAV_CMD_MISSION_START).result == d.MAV_RESULT_DENIED  # no mission yet
    items = lines_arcs_loiter_mission()
    assert gcs.upload(1, items) == d.MAV_MISSION_ACCEPTED
    assert gcs.command_long(1, d.MAV_CMD_MISSION_START).result == d.MAV_RESULT_ACCEPTED
    assert gcs.wait("HEARTBEAT", src=1, condition=lambda m: m.custom_mode == MODE_AUTO) is not None
    assert gcs.command_long(1, d.MAV_CMD_DO_SET_MISSION_CURRENT, 4).result == d.MAV_RESULT_ACCEPTED
    assert gcs.wait("MISSION_CURRENT", src=1, condition=lambda m: m.seq == 4) is not None
    assert gcs.command_long(1, d.MAV_CMD_DO_SET_MISSION_CURRENT, 99).result == d.MAV_RESULT_DENIED
    gcs.mav.mission_set_current_send(1, 1, 2)
    assert gcs.wait("MISSION_CURRENT", src=1, condition=lambda m: m.seq == 2) is not None
    nan = float("nan")
    assert gcs.command_long(1, d.MAV_CMD_DO_SET_MODE, nan, nan).result == d.MAV_RESULT_DENIED
    assert gcs.command_long(1, d.MAV_CMD_DO_CHANGE_SPEED, 1, 31.0, -1).result == d.MAV_RESULT_ACCEPTED
    assert gcs.wait("VFR_HUD", src=1, condition=lambda m: abs(m.groundspeed - 31.0) < 1e-3) is not None
    # COMMAND_INT too
    gcs.mav.command_int_send(1, 1, 0, d.MAV_CMD_DO_CHANGE_SPEED, 0, 0, 1, 27.0, -1, 0, 0, 0, 0)
    assert gcs.wait("COMMAND_ACK", src=1, condition=lambda m: m.command == d.MAV_CMD_DO_CHANGE_SPEED) is not None
    assert gcs.wait("VFR_HUD", src=1, condition=lambda m: abs(m.groundspeed - 27.0) < 1e-3) is not None
    # Parameters
    gcs.mav.param_request_list_send(1, 1)
    names = set()
    while True:
        value = gcs.wait("PARAM_VALUE", src=1, timeout_s=1.0)
        if value is None:
            break
        names.add(value.param_id)
        if len(names) == value.param_count:
            break
    assert {"SYSID_THISMAV", "WP_LOITER_RAD", "SIM_TURN_RAD_M", "TRIM_ARSPD_CM"} <= names
    gcs.mav.param_set_send(1, 1, b"WP_LOITER_RAD", 250.0, d.MAV_PARAM_TYPE_REAL32)
    assert gcs.wait("PARAM_VALUE", src=1, condition=lambda m: m.param_id == "WP_LOITER_RAD").param_value == 250.0
    gcs.mav.param_request_read_send(1, 1, b"SIM_TURN_RAD_M", -1)
    assert gcs.wait("PARAM_VALUE", src=1, condition=lambda m: m.param_id == "SIM_TURN_RAD_M").param_value == 95.0
    # Clear
    gcs.mav.mission_clear_all_send(1, 1, 0)
    assert gcs.wait("MISSION_ACK", src=1).type == d.MAV_MISSION_ACCEPTED
    assert gcs.download(1) == []


def test_rejected_and_abandoned_uploads_leave_the_active_mission_untouched(start_sim):
    sim = start_sim()
    gcs = start_sim.gcs(sim.port_of(1))
    first = lines_arcs_loiter_mission()
    assert gcs.upload(1, first) == d.MAV_MISSION_ACCEPTED
    # An item in a local frame is refused: the whole upload fails.
    bad = [nav_item(0, mi.NAV_WAYPOINT, 0.0, 0.0), nav_item(1, mi.NAV_WAYPOINT, 10.0, 0.0, frame=1)]
    assert gcs.upload(1, bad) == d.MAV_MISSION_UNSUPPORTED_FRAME
    assert gcs.download(1) == list(first)
    # A ground station that stops half way: the vehicle re-requests, then gives up.
    gcs.mav.mission_count_send(1, 1, 3, 0)
    request = gcs.wait("MISSION_REQUEST_INT", src=1)
    item = nav_item(0, mi.NAV_WAYPOINT, 5.0, 5.0)
    gcs.mav.mission_item_int_send(1, 1, 0, item.frame, item.command, 0, 1, 0, 0, 0, 0, item.x, item.y, item.z)
    assert request.seq == 0
    requests_for_1 = []
    ack = None
    deadline = time.monotonic() + 5.0
    while ack is None and time.monotonic() < deadline:
        msg = gcs.wait(["MISSION_REQUEST_INT", "MISSION_ACK"], src=1, timeout_s=0.5)
        if msg is not None and msg.get_type() == "MISSION_ACK":
            ack = msg
        elif msg is not None:
            requests_for_1.append(msg.seq)
    assert ack is not None and ack.type == d.MAV_MISSION_OPERATION_CANCELLED
    assert len(requests_for_1) >= 5 and set(requests_for_1) == {1}  # first request plus the 5 retries
    assert gcs.download(1) == list(first)


def test_garbage_truncated_bad_crc_and_foreign_messages_are_counted_not_fatal(start_sim):
    sim = start_sim()
    gcs = start_sim.gcs(sim.port_of(1))
    assert gcs.wait("HEARTBEAT", src=1) is not None
    sock = gcs.connection.port
    address = ("127.0.0.1", sim.port_of(1))
    encoder = d.MAVLink(None, srcSystem=GCS_SYSTEM_ID, srcComponent=GCS_COMPONENT_ID)
    frame = encoder.mission_request_list_encode(1, 1, 0).pack(encoder)
    sock.sendto(bytes(range(7, 200)), address)  # garbage
    sock.sendto(frame[: len(frame) // 2], address)  # truncated
    corrupted = bytearray(frame)
    corrupted[-3] ^= 0xFF  # payload byte flipped: CRC mismatch
    sock.sendto(bytes(corrupted), address)
    sock.sendto(encoder.mission_request_list_encode(99, 1, 0).pack(encoder), address)  # another system
    sock.sendto(encoder.mission_request_list_encode(1, 42, 0).pack(encoder), address)  # another component
    sock.sendto(b"\xfd\x01\x00\x00\x00\xff\xbe\x60\xea\x00\x00\x00\x00", address)  # unknown message id
    sock.sendto(frame + frame[:5], address)  # good frame, then a fragment
    deadline = time.monotonic() + 5.0
    counters = sim.counters()
    while time.monotonic() < deadline:
        counters = sim.counters()
        if counters.truncated >= 2 and counters.foreign_target >= 2 and counters.bad_crc >= 1:
            break
        time.sleep(0.05)
    assert counters.garbage >= 1
    assert counters.truncated >= 2
    assert counters.bad_crc >= 1
    assert counters.foreign_target == 2
    # The unknown id has no CRC_EXTRA to check against: pymavlink reports it as a CRC failure or unknown.
    assert counters.bad_crc + counters.unknown_message + counters.malformed_other >= 2
    assert gcs.wait("MISSION_COUNT", src=1) is not None  # the good frame was answered
    assert sim.is_running()
    assert gcs.download(1) == []
    status = gcs.wait("SYS_STATUS", src=1, condition=lambda m: m.errors_comm >= 4)
    assert status is not None  # SYS_STATUS reports malformed input too


def test_signing_refuses_unsigned_and_wrongly_signed_commands(start_sim):
    key = bytes(range(32))
    sim = start_sim(signing_key=key)
    port = sim.port_of(1)
    unsigned = start_sim.gcs(port)
    heartbeat = unsigned.wait("HEARTBEAT", src=1)  # unsigned heartbeats still make us a peer
    assert heartbeat is not None and heartbeat.get_header().incompat_flags & d.MAVLINK_IFLAG_SIGNED  # signed
    assert unsigned.command_long(1, d.MAV_CMD_REQUEST_MESSAGE, 148, timeout_s=1.5) is None
    wrong = start_sim.gcs(port, signing_key=bytes(32))
    assert wrong.command_long(1, d.MAV_CMD_REQUEST_MESSAGE, 148, timeout_s=1.5) is None
    assert sim.counters().bad_signature >= 2
    signed = start_sim.gcs(port, signing_key=key)
    ack = signed.command_long(1, d.MAV_CMD_REQUEST_MESSAGE, 148)
    assert ack is not None and ack.result == d.MAV_RESULT_ACCEPTED
    assert signed.upload(1, lines_arcs_loiter_mission()) == d.MAV_MISSION_ACCEPTED


@pytest.mark.slow
def test_upload_through_20_percent_loss_completes_and_never_half_replaces(start_sim):
    from sim.lossy_link import LossSettings

    sim = start_sim(
        loss=LossSettings(drop_fraction=0.2, duplicate_fraction=0.05, delay_fraction=0.05, delay_s=0.05, seed=7)
    )
    gcs = start_sim.gcs(sim.port_of(1))
    first = lines_arcs_loiter_mission()
    second = tuple(nav_item(seq, mi.NAV_WAYPOINT, 100.0 * seq, 50.0 * seq) for seq in range(12))
    assert gcs.upload(1, first, timeout_s=20.0) == d.MAV_MISSION_ACCEPTED
    deadline = time.monotonic() + 2.0
    while sim.snapshot(1).mission_count != len(first) and time.monotonic() < deadline:
        time.sleep(0.01)  # snapshots are published every 50 ms
    counts_seen = set()
    done = threading.Event()

    def watch():
        while not done.is_set():
            counts_seen.add(sim.snapshot(1).mission_count)
            time.sleep(0.005)

    watcher = threading.Thread(target=watch)
    watcher.start()
    try:
        result = gcs.upload(1, second, timeout_s=30.0)
    finally:
        done.set()
        watcher.join()
    assert result == d.MAV_MISSION_ACCEPTED
    assert counts_seen <= {len(first), len(second)}
    assert gcs.download(1, timeout_s=30.0) == list(second)


def test_udpout_link_pushes_telemetry_to_a_listening_ground_station(start_sim):
    import socket

    from links.mavlink_dialect import get_mavutil

    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    listener = get_mavutil().mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=GCS_SYSTEM_ID)
    try:
        sim = start_sim(link_urls=(f"udpout:127.0.0.1:{port}",))
        assert sim.addresses()[0].mode == "udpout"
        heartbeat = listener.recv_match(type="HEARTBEAT", blocking=True, timeout=3.0)
        assert heartbeat is not None and heartbeat.get_srcSystem() in (1, 250)
        # And it answers over the same socket.
        listener.mav.mission_request_list_send(250, 1, 0)
        count = listener.recv_match(type="MISSION_COUNT", blocking=True, timeout=3.0)
        assert count is not None and count.count == 5
    finally:
        listener.close()
