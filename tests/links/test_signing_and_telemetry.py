"""Signing keeps spoofed traffic out of the registry; telemetry from the simulator fills it correctly."""

import math
import time

import pytest

from links.connection import ConnectionSettings, MavlinkConnection, MavlinkConnectionError, signing_key_from_passphrase
from links.mavlink_dialect import get_mavutil
from links.telemetry import ROLE_MOTHER, ROLE_UAV, RoleConfig, TelemetryRegistry
from tests.links.sim_fixtures import MOTHER_SYSTEM_ID, ORIGIN, running_simulator
from tests.links.udp_helpers import free_udp_port

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(60)]

KEY = signing_key_from_passphrase("recovery test key")
SPOOFED_ID = 77


def _spoof(port: int, seconds: float) -> None:
    """Unsigned HEARTBEAT from a new id and a false position for UAV 1, from another socket."""
    spoofer = get_mavutil().mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=SPOOFED_ID, source_component=1)
    intruder_uav1 = get_mavutil().mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=1, source_component=1)
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        spoofer.mav.heartbeat_send(1, 3, 0, 0, 4)
        intruder_uav1.mav.heartbeat_send(1, 3, 0, 0, 4)
        intruder_uav1.mav.global_position_int_send(0, 100_000_000, 100_000_000, 0, 0, 0, 0, 0, 0)
        time.sleep(0.05)
    spoofer.close()
    intruder_uav1.close()


def _registry_after_spoofing(signing_required: bool):
    port = free_udp_port()
    settings = ConnectionSettings((f"udpin:127.0.0.1:{port}",), signing_key=KEY, signing_required=signing_required)
    with (
        running_simulator(3, signing_key=KEY, link_url=f"udpout:127.0.0.1:{port}"),
        MavlinkConnection(settings) as connection,
    ):
        registry = TelemetryRegistry(RoleConfig(MOTHER_SYSTEM_ID)).attach(connection)
        assert set(registry.wait_for_pose([1, 2, 3], 5.0)) == {1, 2, 3}
        _spoof(port, 1.5)
        return registry, connection.statistics()[0]


def test_unsigned_spoofed_traffic_is_refused_and_signed_traffic_enters():
    registry, statistics = _registry_after_spoofing(signing_required=True)
    assert SPOOFED_ID not in registry.vehicles()
    pose = registry.get(1).pose
    assert pose.lat_deg == pytest.approx(ORIGIN["lat_deg"], abs=0.5)  # never the spoofed 10 deg
    assert {1, 2, 3, MOTHER_SYSTEM_ID} <= set(registry.vehicles())
    assert statistics.rejected_signature > 20


def test_without_required_signing_the_same_spoof_gets_in():
    # The control: the spoof is real, and only the signing check keeps it out above.
    registry, _ = _registry_after_spoofing(signing_required=False)
    assert SPOOFED_ID in registry.vehicles()


def test_key_is_never_shown():
    settings = ConnectionSettings(("udpin:127.0.0.1:0",), signing_key=KEY, signing_required=True)
    assert KEY.hex() not in repr(settings) and str(KEY) not in repr(settings)
    with pytest.raises(MavlinkConnectionError, match="32 bytes"):
        ConnectionSettings(("udpin:127.0.0.1:0",), signing_key=b"short")
    with pytest.raises(MavlinkConnectionError, match="needs a signing_key"):
        ConnectionSettings(("udpin:127.0.0.1:0",), signing_required=True)


def test_registry_reports_pose_time_roles_mode_and_link_health():
    with running_simulator(4, drop_fraction=0.1, seed=2) as process:
        port = process.addresses()[0].port
        with MavlinkConnection(ConnectionSettings((f"udpout:127.0.0.1:{port}",))) as connection:
            registry = TelemetryRegistry(RoleConfig(MOTHER_SYSTEM_ID, frozenset({1, 2, 3}))).attach(connection)
            assert len(registry.wait_for_pose([1, 2, 3, 4, MOTHER_SYSTEM_ID], 5.0)) == 5
            time.sleep(2.5)
            states = registry.vehicles()
            snapshot = process.snapshot(2)
    assert registry.mother().role == ROLE_MOTHER and states[1].role == ROLE_UAV and states[4].role == "other"
    uav = states[2]
    # Heading 45 deg at 100 m/s, as the scenario starts them (they hold course without a mission).
    assert uav.pose.heading_deg == pytest.approx(45.0, abs=1.0)
    assert uav.pose.ground_speed_m_s == pytest.approx(100.0, rel=0.02)
    assert uav.pose.heading_rad == pytest.approx(math.radians(45.0), abs=0.02)
    # Vehicle time: the simulator's SYSTEM_TIME starts at 1.7e9 s UTC at sim time 0.
    assert uav.utc_at_boot_s == pytest.approx(1_700_000_000.0, abs=0.01)
    assert uav.pose_utc_s() == pytest.approx(1_700_000_000.0 + uav.pose.time_boot_s, abs=1e-6)
    # The pose's vehicle time is the simulator's clock (the snapshot was taken just after the last pose).
    assert 2.0 < uav.pose.time_boot_s <= snapshot.time_s + 0.01
    assert snapshot.time_s - uav.pose.time_boot_s < 1.0
    # 10% loss on the simulator's side shows as a loss fraction from sequence numbers.
    assert 0.03 < uav.link.loss_fraction < 0.2
    assert not uav.is_stale() and uav.is_stale(stale_after_s=-1.0)
    assert uav.mode == "AUTO" and uav.armed == snapshot.armed
