"""With RECOVERY_SIGNING_PASSPHRASE the service's links require signing: an unsigned vehicle on another
socket never appears in GET /vehicles, a signed one does (the control), and RECOVERY_REQUIRE_SIGNING=false
lets the unsigned one in (showing the refusal above is the signing check's)."""

from __future__ import annotations

import contextlib
import threading
import time

import pytest

from links.connection import ConnectionSettings, MavlinkConnection, signing_key_from_passphrase
from links.mavlink_dialect import get_dialect
from tests.gcs.service_helpers import client_for, free_udp_port, settings_for

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(60)]

PASSPHRASE = "gcs signing test"
SIGNED_ID = 21
UNSIGNED_ID = 22


@contextlib.contextmanager
def vehicle_sending(port: int, system_id: int, signing_key: bytes | None):
    """A fixed-wing vehicle on its own socket sending HEARTBEAT and GLOBAL_POSITION_INT at 20 Hz."""
    dialect = get_dialect()
    settings = ConnectionSettings((f"udpout:127.0.0.1:{port}",), gcs_system_id=system_id, signing_key=signing_key)
    stop = threading.Event()
    with MavlinkConnection(settings) as connection:

        def send_loop():
            boot_ms = 0
            while not stop.wait(0.05):
                boot_ms += 50
                connection.send(
                    dialect.MAVLink_heartbeat_message(
                        dialect.MAV_TYPE_FIXED_WING,
                        dialect.MAV_AUTOPILOT_ARDUPILOTMEGA,
                        0,
                        0,
                        dialect.MAV_STATE_ACTIVE,
                        3,
                    )
                )
                connection.send(
                    dialect.MAVLink_global_position_int_message(
                        boot_ms, 450_000_000, 70_000_000, 100_000, 100_000, 1000, 0, 0, 9000
                    )
                )

        sender = threading.Thread(target=send_loop, daemon=True)
        sender.start()
        try:
            yield
        finally:
            stop.set()
            sender.join(timeout=2)


def _heard(client) -> set[int]:
    return {vehicle["system_id"] for vehicle in client.get("/vehicles").json()}


def _heard_with_both_sending(tmp_path, **overrides) -> set[int]:
    port = free_udp_port()
    settings = settings_for(
        tmp_path,
        mavlink_urls=f"udpin:127.0.0.1:{port}",
        signing_passphrase=PASSPHRASE,
        origin_lat_deg=45.0,
        origin_lon_deg=7.0,
        **overrides,
    )
    key = signing_key_from_passphrase(PASSPHRASE)
    with (
        client_for(settings) as client,
        vehicle_sending(port, SIGNED_ID, key),
        vehicle_sending(port, UNSIGNED_ID, None),
    ):
        deadline = time.monotonic() + 10
        while SIGNED_ID not in _heard(client):
            assert time.monotonic() < deadline, "the signed vehicle was never heard"
            time.sleep(0.1)
        time.sleep(1.0)  # another 20 packets from each, heard or refused
        return _heard(client)


def test_unsigned_vehicle_is_refused_signed_one_heard(tmp_path):
    heard = _heard_with_both_sending(tmp_path)
    assert SIGNED_ID in heard and UNSIGNED_ID not in heard


def test_require_signing_false_lets_unsigned_traffic_in(tmp_path):
    heard = _heard_with_both_sending(tmp_path, require_signing=False)
    assert {SIGNED_ID, UNSIGNED_ID} <= heard
