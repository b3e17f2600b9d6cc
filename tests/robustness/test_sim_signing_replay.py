"""Issue 9, item 7: the simulator refuses a signed command replayed from another UDP address.

The MAVLink signing spec keeps replay state per stream (system id, component id, link id). The simulator
used to keep it per UDP address, so a captured signed command sent again from a new socket was accepted
(3 of 3 tries). Here the capture is replayed 3 times from another address and must be refused each time,
with no effect on the vehicle, while legitimate traffic keeps working: the same station's newer commands,
and a second link id whose timestamps are older than the first link's.
"""

from __future__ import annotations

import pytest

from links.mavlink_dialect import get_dialect
from sim.signing import TICKS_PER_S
from tests.robustness.sim_helpers import SIGNING_KEY, RawStation, running_sim, wait_until

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(60)]
d = get_dialect()
UAV = 1


def _speed_ack(station: RawStation, timeout_s: float = 2.0):
    return station.wait_for(
        lambda m: m.get_type() == "COMMAND_ACK" and m.command == d.MAV_CMD_DO_CHANGE_SPEED and m.get_srcSystem() == UAV,
        timeout_s,
    )


def _speed_m_s(sim) -> float:
    return sim.snapshot(UAV).state.speed_m_s


def _set_speed(station: RawStation, sim, speed_m_s: float) -> bytes:
    """Send DO_CHANGE_SPEED from `station`, expect it accepted and applied; return the frame sent."""
    station.drain()
    frame = station.command_long(UAV, d.MAV_CMD_DO_CHANGE_SPEED, 0, speed_m_s, -1)
    ack = _speed_ack(station)
    assert ack is not None and ack.result == d.MAV_RESULT_ACCEPTED
    assert wait_until(lambda: _speed_m_s(sim) == pytest.approx(speed_m_s), 2.0)
    return frame


def test_a_signed_command_replayed_from_another_address_is_refused_and_other_streams_still_work():
    with running_sim(signing_key=SIGNING_KEY) as sim:
        port = sim.port_of(UAV)
        ground = RawStation(port, SIGNING_KEY, link_id=0)
        attacker = RawStation(port)  # no key: it can only resend bytes it captured
        second_link = None
        try:
            captured = _set_speed(ground, sim, 23.0)  # the attacker captures this frame on the wire
            _set_speed(ground, sim, 21.0)  # the operator then changes the speed again
            attacker.heartbeat()  # unsigned heartbeats still make it a peer

            for _ in range(3):
                attacker.send_frame(captured)
            assert wait_until(lambda: sim.counters().replayed >= 3, 2.0), sim.counters()
            assert sim.counters().replayed == 3
            assert _speed_m_s(sim) == pytest.approx(21.0)  # the replayed 23 m/s never took effect
            assert _speed_ack(attacker, timeout_s=0.5) is None

            # The same capture from the original address is a replay too.
            ground.send_frame(captured)
            assert wait_until(lambda: sim.counters().replayed == 4, 2.0), sim.counters()

            # Legitimate traffic still works: the same stream's next command...
            _set_speed(ground, sim, 24.0)
            # ...and a second link id of the same ground station (same system and component), whose clock
            # runs 10 s behind the first link's: a separate stream, so its older timestamps are not replays.
            behind = ground.encoder.signing.timestamp - 10 * TICKS_PER_S
            second_link = RawStation(port, SIGNING_KEY, link_id=1, initial_timestamp=behind)
            _set_speed(second_link, sim, 19.0)
            _set_speed(second_link, sim, 18.0)
            assert sim.counters().replayed == 4 and sim.is_running()
        finally:
            for station in (ground, attacker, second_link):
                if station is not None:
                    station.close()


def test_a_forged_far_future_timestamp_does_not_lock_the_real_sender_out():
    """Replay state moves only after the signature is verified (pymavlink records it before checking)."""
    with running_sim(signing_key=SIGNING_KEY) as sim:
        port = sim.port_of(UAV)
        ground = RawStation(port, SIGNING_KEY, link_id=0)
        attacker = RawStation(port)
        try:
            captured = bytearray(_set_speed(ground, sim, 23.0))
            captured[-12:-6] = (2**48 - 1).to_bytes(6, "little")  # the newest possible timestamp, now unsigned
            bad_before = sim.counters().bad_signature
            attacker.send_frame(bytes(captured))
            assert wait_until(lambda: sim.counters().bad_signature == bad_before + 1, 2.0), sim.counters()
            _set_speed(ground, sim, 22.0)  # the real stream's next timestamp is still accepted
            assert sim.counters().replayed == 0
        finally:
            ground.close()
            attacker.close()


def test_without_signing_the_same_frames_are_all_accepted():
    """The control: with signing off there is no replay state, and every copy is acted on."""
    with running_sim() as sim:
        port = sim.port_of(UAV)
        ground = RawStation(port)
        other = RawStation(port)
        try:
            captured = _set_speed(ground, sim, 23.0)
            _set_speed(ground, sim, 21.0)
            other.drain()
            other.send_frame(captured)
            assert _speed_ack(other) is not None
            assert wait_until(lambda: _speed_m_s(sim) == pytest.approx(23.0), 2.0)
            assert sim.counters().replayed == 0
        finally:
            ground.close()
            other.close()


def test_a_capture_replayed_to_another_link_of_the_same_vehicle_is_refused():
    """Replay state belongs to the vehicle, as an autopilot keeps one table for all its channels."""
    with running_sim(signing_key=SIGNING_KEY, link_urls=("udpin:127.0.0.1:0", "udpin:127.0.0.1:0")) as sim:
        first_port, second_port = (address.port for address in sim.addresses())
        ground = RawStation(first_port, SIGNING_KEY, link_id=0)
        attacker = RawStation(second_port)
        try:
            captured = _set_speed(ground, sim, 23.0)
            _set_speed(ground, sim, 21.0)
            attacker.heartbeat()
            attacker.send_frame(captured)
            assert wait_until(lambda: sim.counters().replayed == 1, 2.0), sim.counters()
            assert _speed_m_s(sim) == pytest.approx(21.0)
        finally:
            ground.close()
            attacker.close()
