"""Issue 9, "Must show": a MAVLink fuzz of the simulator's endpoint.

10 000 mutated datagrams (bit flips, truncation, wrong CRCs, wrong lengths, spoofed ids, garbage, frames
glued together, and well-formed commands whose fields hold extreme values) go to one simulator endpoint,
with a real command between every batch. The test shows:
- 0 crashes: the simulator thread never fails, and every real command is answered;
- every datagram is read, and the refused ones are counted: each wrong CRC, truncation, prefix garbage
  and spoofed id at least once in its own category;
- the telemetry is still correct afterwards: each vehicle's GLOBAL_POSITION_INT and VFR_HUD agree with
  the simulator's own state, and a real speed command is flown and reported.
With signing required, mutated copies of a real station's signed frames (flips in the payload, the
timestamp or the signature; truncations) are all refused, and never lock that station out.
Seeded, so a failure replays exactly. About 20 s in all.

Found and fixed by this test: a DO_CHANGE_SPEED or TRIM_ARSPD_CM of 3.4e38 m/s made GLOBAL_POSITION_INT
overflow and killed the simulator thread; a SET_MESSAGE_INTERVAL of 1e-45 us made it send telemetry on
every pass of its loop; a legacy MISSION_ITEM with a NaN or infinite x/y raised in its handler.
"""

from __future__ import annotations

import math
import random
import socket
import time
from collections import Counter

import pytest

from links.mavlink_dialect import get_dialect
from tests.robustness.sim_helpers import SIGNING_KEY, RawStation, running_sim, wait_until
from tests.sim.helpers import GCS_COMPONENT_ID, GCS_SYSTEM_ID, local_position

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(90)]
d = get_dialect()

FRAME_COUNT = 10_000
# Small enough that a burst fits the kernel's default UDP receive buffer (about 208 KiB of ~1 KiB skbs).
BATCH = 100
SEED = 20_260_916
UAVS = (1, 2)
MOTHER = 250
VEHICLES = (*UAVS, MOTHER)
# Float32 extremes and MAVLink's "unset" (NaN); the packer refuses anything beyond float32's range.
EXTREME_FLOATS = (math.nan, math.inf, -math.inf, 3.4e38, -3.4e38, 1e-45, 0.0, -0.0, -1.0, 1e9, 65535.0, 2.5e5)
EXTREME_INT32 = (-(2**31), 2**31 - 1, 0, -1, 900_000_001, -1_800_000_001)


def _encoder(system_id: int = GCS_SYSTEM_ID, component_id: int = GCS_COMPONENT_ID):
    return d.MAVLink(None, srcSystem=system_id, srcComponent=component_id)


def _valid_commands(target: int) -> list:
    """Well-formed messages a ground station sends to an autopilot (the seeds the mutations start from)."""
    return [
        d.MAVLink_command_long_message(target, 1, d.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0),
        d.MAVLink_command_long_message(target, 1, d.MAV_CMD_DO_CHANGE_SPEED, 0, 0, 20.0, -1, 0, 0, 0, 0),
        d.MAVLink_command_int_message(target, 1, 0, d.MAV_CMD_DO_SET_MODE, 0, 0, 1, 10, 0, 0, 0, 0, 0),
        d.MAVLink_mission_request_list_message(target, 1, 0),
        d.MAVLink_mission_request_int_message(target, 1, 0, 0),
        d.MAVLink_mission_count_message(target, 1, 3, 0),
        d.MAVLink_mission_item_int_message(target, 1, 0, 6, 16, 0, 1, 0, 0, 0, 0, 474_000_000, 85_000_000, 100.0),
        d.MAVLink_param_request_read_message(target, 1, b"SYSID_THISMAV", -1),
        d.MAVLink_param_set_message(target, 1, b"WP_LOITER_RAD", 150.0, 9),
        d.MAVLink_mission_set_current_message(target, 1, 0),
    ]


def _pack(message, encoder) -> bytes:
    return bytes(message.pack(encoder))


def _hostile_message(rng: random.Random, target: int):
    """A well-formed message whose fields hold extreme values (never the mother's route: see below)."""

    def real() -> float:
        return rng.choice(EXTREME_FLOATS) if rng.random() < 0.7 else rng.uniform(-1e4, 1e4)

    def int32() -> int:
        return rng.choice(EXTREME_INT32) if rng.random() < 0.5 else rng.randint(-(2**31), 2**31 - 1)

    commands = (
        d.MAV_CMD_DO_SET_MODE,
        d.MAV_CMD_MISSION_START,
        d.MAV_CMD_DO_SET_MISSION_CURRENT,
        d.MAV_CMD_DO_CHANGE_SPEED,
        d.MAV_CMD_REQUEST_MESSAGE,
        d.MAV_CMD_SET_MESSAGE_INTERVAL,
        d.MAV_CMD_COMPONENT_ARM_DISARM,
        d.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
        rng.randint(0, 65535),
    )
    mission_types = (0, 1, 2, 255, rng.randint(0, 255))
    nav = (16, 17, 18, 19, 36, 178, rng.randint(0, 65535))
    param_ids = (
        b"SYSID_THISMAV",
        b"TRIM_ARSPD_CM",
        b"WP_LOITER_RAD",
        b"SIM_TURN_RAD_M",
        bytes(rng.randint(1, 255) for _ in range(16)),
    )
    kind = rng.randrange(12)
    if kind == 0:
        return d.MAVLink_command_long_message(
            target, 1, rng.choice(commands), rng.randint(0, 255), *(real() for _ in range(7))
        )
    if kind == 1:
        return d.MAVLink_command_int_message(
            target,
            1,
            rng.randint(0, 255),
            rng.choice(commands),
            rng.randint(0, 255),
            rng.randint(0, 255),
            real(),
            real(),
            real(),
            real(),
            int32(),
            int32(),
            real(),
        )
    if kind == 2:
        return d.MAVLink_set_mode_message(target, rng.randint(0, 255), rng.randint(0, 2**32 - 1))
    if kind == 3:
        return d.MAVLink_param_set_message(target, 1, rng.choice(param_ids), real(), rng.randint(0, 255))
    if kind == 4:
        return d.MAVLink_param_request_read_message(target, 1, rng.choice(param_ids), rng.randint(-32768, 32767))
    if kind == 5:
        count = rng.choice((0, 1, 2, 1000, 1001, 65535, rng.randint(0, 65535)))
        return d.MAVLink_mission_count_message(target, 1, count, rng.choice(mission_types))
    if kind == 6:
        return d.MAVLink_mission_item_int_message(
            target,
            1,
            rng.choice((0, 1, rng.randint(0, 65535))),
            rng.randint(0, 255),
            rng.choice(nav),
            rng.randint(0, 255),
            rng.randint(0, 255),
            real(),
            real(),
            real(),
            real(),
            int32(),
            int32(),
            real(),
            rng.choice(mission_types),
        )
    if kind == 7:
        return d.MAVLink_mission_item_message(
            target,
            1,
            rng.choice((0, 1, rng.randint(0, 65535))),
            rng.randint(0, 255),
            rng.choice(nav),
            rng.randint(0, 255),
            rng.randint(0, 255),
            real(),
            real(),
            real(),
            real(),
            real(),
            real(),
            real(),
            rng.choice(mission_types),
        )
    if kind == 8:
        return d.MAVLink_mission_request_int_message(target, 1, rng.randint(0, 65535), rng.choice(mission_types))
    if kind == 9:
        return d.MAVLink_mission_request_message(target, 1, rng.randint(0, 65535), rng.choice(mission_types))
    if kind == 10:
        return d.MAVLink_mission_set_current_message(target, 1, rng.randint(0, 65535))
    return d.MAVLink_mission_ack_message(target, 1, rng.randint(0, 255), rng.choice(mission_types))


def _mutated_datagrams(rng: random.Random) -> tuple[list[bytes], Counter]:
    """FRAME_COUNT datagrams and how many of each mutation kind they hold."""
    gcs = _encoder()
    seeds = [_pack(message, gcs) for target in (*VEHICLES, 0) for message in _valid_commands(target)]
    seeds.append(_pack(d.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3), gcs))
    spoofers = {system_id: _encoder(system_id, 1) for system_id in VEHICLES}
    kinds: Counter = Counter()
    datagrams: list[bytes] = []
    for _ in range(FRAME_COUNT):
        frame = bytearray(rng.choice(seeds))
        kind = rng.choice(
            (
                "bit_flip",
                "truncated",
                "bad_crc",
                "wrong_length",
                "spoofed_source",
                "foreign_target",
                "garbage",
                "prefix_garbage",
                "glued",
                "hostile_values",
            )
        )
        if kind == "bit_flip":  # 1 to 3 bits anywhere in the frame
            for _ in range(rng.randint(1, 3)):
                frame[rng.randrange(len(frame))] ^= 1 << rng.randrange(8)
        elif kind == "truncated":
            frame = frame[: rng.randrange(1, len(frame))]
        elif kind == "bad_crc":  # the CRC is the last two bytes of an unsigned frame
            frame[-2:] = (int.from_bytes(frame[-2:], "little") ^ rng.randint(1, 0xFFFF)).to_bytes(2, "little")
        elif kind == "wrong_length":
            frame[1] = (frame[1] + rng.randint(1, 255)) % 256
        elif kind == "spoofed_source":  # a well-formed frame that claims to come from one of the vehicles
            frame = bytearray(_pack(rng.choice(_valid_commands(rng.choice(UAVS))), spoofers[rng.choice(VEHICLES)]))
        elif kind == "foreign_target":  # well-formed, for a system or component this endpoint does not serve
            if rng.random() < 0.5:
                message = rng.choice(_valid_commands(rng.choice((3, 77, 249, 254))))
            else:
                message = d.MAVLink_command_long_message(
                    rng.choice(UAVS), rng.choice((42, 190, 255)), d.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0
                )
            frame = bytearray(_pack(message, gcs))
        elif kind == "garbage":  # random bytes; may hold MAVLink magic bytes anywhere
            frame = bytearray(rng.randbytes(rng.randint(1, 300)))
        elif kind == "prefix_garbage":  # random bytes without any magic byte: one "bad prefix" each
            frame = bytearray(b for b in rng.randbytes(rng.randint(1, 300)) if b not in (0xFD, 0xFE)) or b"\x00"
        elif kind == "glued":  # a valid frame with a fragment of another after it in the same datagram
            other = rng.choice(seeds)
            frame = frame + other[: rng.randrange(1, len(other))]
        else:  # hostile_values: only UAVs, so the mother keeps her route for the checks at the end
            frame = bytearray(_pack(_hostile_message(rng, rng.choice(UAVS)), gcs))
        kinds[kind] += 1
        datagrams.append(bytes(frame))
    return datagrams, kinds


def _answered(station: RawStation, request: int, index: int) -> bool:
    """Send the index-th real command of a rotation and wait (bounded) for its answer."""
    station.drain()
    step = index % 4
    if step == 0:
        station.send(d.MAVLink_param_request_read_message(2, 1, b"SYSID_THISMAV", -1))
        reply = station.wait_for(lambda m: m.get_type() == "PARAM_VALUE" and m.get_srcSystem() == 2, 2.0)
        return reply is not None and reply.param_value == 2.0
    if step == 1:
        station.command_long(1, d.MAV_CMD_REQUEST_MESSAGE, 148)
        reply = station.wait_for(lambda m: m.get_type() == "AUTOPILOT_VERSION" and m.get_srcSystem() == 1, 2.0)
        return reply is not None
    if step == 2:
        station.send(d.MAVLink_mission_request_list_message(MOTHER, 1, 0))
        reply = station.wait_for(lambda m: m.get_type() == "MISSION_COUNT" and m.get_srcSystem() == MOTHER, 2.0)
        return reply is not None and reply.count == request
    station.command_long(MOTHER, d.MAV_CMD_REQUEST_MESSAGE, 242)  # HOME_POSITION
    return station.wait_for(lambda m: m.get_type() == "HOME_POSITION" and m.get_srcSystem() == MOTHER, 2.0) is not None


def _check_telemetry(station: RawStation, sim, system_id: int) -> None:
    """GLOBAL_POSITION_INT and VFR_HUD agree with the simulator's own state of the vehicle."""
    position = station.wait_for(lambda m: m.get_type() == "GLOBAL_POSITION_INT" and m.get_srcSystem() == system_id, 3.0)
    snapshot = sim.snapshot(system_id)
    assert position is not None, f"no GLOBAL_POSITION_INT from {system_id}"
    reported = local_position(position.lat / 1e7, position.lon / 1e7)
    gap_m = math.hypot(reported.east_m - snapshot.state.east_m, reported.north_m - snapshot.state.north_m)
    # The snapshot and the message are up to ~0.3 s apart, in simulated time: that far it flies, no farther.
    elapsed_s = abs(position.time_boot_ms / 1000.0 - snapshot.time_s)
    assert gap_m <= snapshot.state.speed_m_s * elapsed_s + 1.0, (system_id, gap_m, elapsed_s)
    hud = station.wait_for(lambda m: m.get_type() == "VFR_HUD" and m.get_srcSystem() == system_id, 3.0)
    assert hud is not None and hud.groundspeed == pytest.approx(sim.snapshot(system_id).state.speed_m_s, abs=1e-3)


def test_ten_thousand_mutated_frames_leave_the_simulator_running_counting_and_reporting_the_truth():
    rng = random.Random(SEED)
    datagrams, kinds = _mutated_datagrams(rng)
    with running_sim(uav_count=len(UAVS)) as sim:
        port = sim.port_of(1)
        station = RawStation(port)
        fuzzer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        fuzzer.bind(("127.0.0.1", 0))
        try:
            station.heartbeat()
            assert wait_until(lambda: sim.counters().datagrams >= 1, 2.0)
            station.send(d.MAVLink_mission_request_list_message(MOTHER, 1, 0))
            reply = station.wait_for(lambda m: m.get_type() == "MISSION_COUNT" and m.get_srcSystem() == MOTHER, 2.0)
            mother_items = reply.count
            assert wait_until(lambda: sim.counters().datagrams == 2, 2.0)
            before = sim.counters()
            station_datagrams = 0
            unanswered = []
            started = time.monotonic()
            for batch, first in enumerate(range(0, FRAME_COUNT, BATCH)):
                for datagram in datagrams[first : first + BATCH]:
                    fuzzer.sendto(datagram, ("127.0.0.1", port))
                if not _answered(station, mother_items, batch):
                    unanswered.append(batch)
                station_datagrams += 1
                # Pace the bursts so the kernel's socket buffer never overflows: every datagram must be read.
                expected = before.datagrams + first + BATCH + station_datagrams
                assert wait_until(lambda: sim.counters().datagrams >= expected, 5.0), (batch, sim.counters())  # noqa: B023
            fuzz_wall_s = time.monotonic() - started
            print(f"fuzz: {FRAME_COUNT} datagrams in {fuzz_wall_s:.1f} s; {dict(kinds)}; {sim.counters()}")

            assert sim.is_running() and sim.error is None
            assert unanswered == [], f"real commands unanswered in batches {unanswered}"
            after = sim.counters()
            delta = {
                name: getattr(after, name) - getattr(before, name)
                for name in (
                    "datagrams",
                    "garbage",
                    "bad_crc",
                    "truncated",
                    "malformed_other",
                    "unknown_message",
                    "foreign_target",
                    "handler_errors",
                )
            }
            assert delta["datagrams"] == FRAME_COUNT + station_datagrams
            # Exact lower bounds where the kind decides the outcome; the other kinds add to these.
            assert delta["bad_crc"] >= kinds["bad_crc"]
            assert delta["truncated"] >= kinds["truncated"] + kinds["glued"]
            assert delta["garbage"] >= kinds["prefix_garbage"]
            assert delta["foreign_target"] >= kinds["spoofed_source"] + kinds["foreign_target"]
            refused = sum(value for name, value in delta.items() if name not in ("datagrams", "handler_errors"))
            assert refused >= FRAME_COUNT - kinds["hostile_values"] - kinds["glued"]
            # The vehicles report the malformed input themselves too.
            status = station.wait_for(
                lambda m: (
                    m.get_type() == "SYS_STATUS"
                    and m.get_srcSystem() == 1
                    and m.errors_comm >= min(after.malformed, 0xFFFF) - 500
                ),
                3.0,
            )
            assert status is not None

            # Telemetry is still the truth, and a real command is still flown and reported.
            for system_id in VEHICLES:
                _check_telemetry(station, sim, system_id)
            for uav in UAVS:
                station.send(d.MAVLink_mission_clear_all_message(uav, 1, 0))
                station.send(d.MAVLink_set_mode_message(uav, 1, 7))  # CRUISE: hold course at the new speed
                station.drain()
                station.command_long(uav, d.MAV_CMD_DO_CHANGE_SPEED, 0, 25.0, -1)
                ack = station.wait_for(
                    lambda m: (
                        m.get_type() == "COMMAND_ACK"
                        and m.get_srcSystem() == uav  # noqa: B023
                        and m.command == d.MAV_CMD_DO_CHANGE_SPEED
                    ),
                    2.0,
                )
                assert ack is not None and ack.result == d.MAV_RESULT_ACCEPTED
                assert wait_until(lambda: sim.snapshot(uav).state.speed_m_s == pytest.approx(25.0), 2.0)  # noqa: B023
                _check_telemetry(station, sim, uav)
            assert sim.is_running() and sim.error is None
            assert fuzz_wall_s < 40.0
        finally:
            station.close()
            fuzzer.close()


SIGNED_FRAME_COUNT = 2_000


def test_mutated_signed_frames_are_all_refused_and_never_lock_the_real_station_out():
    rng = random.Random(SEED + 1)
    with running_sim(signing_key=SIGNING_KEY) as sim:
        port = sim.port_of(1)
        station = RawStation(port, SIGNING_KEY, link_id=0)
        fuzzer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        fuzzer.bind(("127.0.0.1", 0))
        try:
            # Frames the real station sent (and the attacker captured), then mutated: none can be re-signed,
            # and a mutation that cancels out is an exact copy, refused as a replay.
            seeds = [station.send(message) for message in _valid_commands(1)]
            assert wait_until(lambda: sim.counters().messages == len(seeds), 2.0), sim.counters()
            before = sim.counters()
            real_commands = 0
            signature_flips = 0
            for first in range(0, SIGNED_FRAME_COUNT, BATCH):
                for _ in range(BATCH):
                    frame = bytearray(rng.choice(seeds))
                    choice = rng.random()
                    if choice < 0.5:  # the CRC does not cover the signature block: only the signature can tell
                        signature_flips += 1
                        for _ in range(rng.randint(1, 3)):
                            frame[-rng.randint(1, 13)] ^= 1 << rng.randrange(8)
                    elif choice < 0.8:  # bits anywhere
                        for _ in range(rng.randint(1, 3)):
                            frame[rng.randrange(len(frame))] ^= 1 << rng.randrange(8)
                    else:
                        frame = frame[: rng.randrange(1, len(frame))]
                    fuzzer.sendto(bytes(frame), ("127.0.0.1", port))
                station.drain()
                station.command_long(1, d.MAV_CMD_REQUEST_MESSAGE, 148)
                real_commands += 1
                reply = station.wait_for(lambda m: m.get_type() == "AUTOPILOT_VERSION" and m.get_srcSystem() == 1, 2.0)
                assert reply is not None, f"the real station was locked out after {first + BATCH} mutated frames"
                expected = before.datagrams + first + BATCH + real_commands
                assert wait_until(lambda: sim.counters().datagrams >= expected, 5.0), sim.counters()  # noqa: B023
            after = sim.counters()
            assert sim.is_running() and sim.error is None
            assert after.datagrams - before.datagrams == SIGNED_FRAME_COUNT + real_commands
            assert after.messages - before.messages == real_commands  # not one mutated frame got through
            assert after.bad_signature - before.bad_signature >= signature_flips > SIGNED_FRAME_COUNT // 3
            _check_telemetry(station, sim, 1)
        finally:
            station.close()
            fuzzer.close()
