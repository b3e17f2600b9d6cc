"""Issue 9, item 7 (links side): spoofing with signing off.

Seen: an unsigned HEARTBEAT from system id 77 became a UAV and never expired; a spoofed position for UAV 3
alternated with the real one; a spoofed HEARTBEAT moved UAV 3's mission target address; the udpout socket
bound 0.0.0.0. Without signing nothing authenticates a sender; these tests show what the link now refuses.
"""

import time

import pytest

from gcs.services.fleet_link import VehicleLink
from links.connection import ConnectionSettings, MavlinkConnection, Received
from links.mavlink_dialect import get_dialect
from links.mission_upload import UploadOptions
from links.telemetry import RoleConfig, TelemetryRegistry
from tests.links.sim_fixtures import ORIGIN
from tests.links.udp_helpers import free_udp_port
from tests.robustness.links_helpers import Spoofer, missions_for, service_settings, simulator

pytestmark = pytest.mark.timeout(60)

D = get_dialect()
REAL = ("127.0.0.1", 14555)
SPOOFER = ("127.0.0.1", 40404)
SPOOFED_LAT_DEG = 10.0


def _frame(message, system_id: int):
    sender = D.MAVLink(None, srcSystem=system_id, srcComponent=1)
    return D.MAVLink(None).parse_buffer(bytearray(message.pack(sender)))[0]


def _heartbeat(system_id: int):
    return _frame(D.MAVLink_heartbeat_message(1, 3, 0, 0, 4, 3), system_id)  # fixed wing, ArduPilot


def _position(system_id: int, lat_deg: float):
    return _frame(
        D.MAVLink_global_position_int_message(
            1000, round(lat_deg * 1e7), round(8.5 * 1e7), 500_000, 100_000, 1000, 0, 0, 9000
        ),
        system_id,
    )


class _Unopened:
    """A MavlinkConnection that is never opened (no sockets, no threads) with a registry on it: the routing
    and registry decisions, fed frames at chosen ground times."""

    def __init__(self, **settings):
        self.connection = MavlinkConnection(ConnectionSettings(("udpin:127.0.0.1:0",), **settings))
        self.registry = TelemetryRegistry(RoleConfig(250)).attach(self.connection)

    def deliver(self, message, address, received_s: float) -> None:
        self.connection._dispatch(Received(message, 0, received_s, address))


def test_a_spoofer_cannot_move_a_live_vehicles_address_or_position():
    ground = _Unopened()
    ground.deliver(_heartbeat(3), REAL, 0.0)
    ground.deliver(_position(3, 47.4), REAL, 0.1)
    for step in range(40):  # 4 s of spoofing at 10 Hz, while the real vehicle keeps talking at 1 Hz
        t_s = 0.2 + 0.1 * step
        ground.deliver(_heartbeat(3), SPOOFER, t_s)
        ground.deliver(_position(3, SPOOFED_LAT_DEG), SPOOFER, t_s)
        if step % 10 == 0:
            ground.deliver(_heartbeat(3), REAL, t_s)
        assert ground.connection.vehicles()[3].address == REAL
        assert ground.registry.get(3).pose.lat_deg == pytest.approx(47.4)


def test_an_address_is_adopted_only_after_the_old_one_falls_silent():
    ground = _Unopened()
    takeover_s = ground.connection.settings.address_takeover_after_s
    ground.deliver(_heartbeat(3), REAL, 0.0)
    ground.deliver(_position(3, 47.4), REAL, 0.5)  # any traffic from the address keeps it alive
    ground.deliver(_heartbeat(3), SPOOFER, 0.5 + takeover_s - 0.1)
    assert ground.connection.vehicles()[3].address == REAL
    # Silent for the takeover time: the vehicle really moved (a radio or router restart), and follows.
    ground.deliver(_heartbeat(3), SPOOFER, 0.5 + takeover_s + 0.1)
    ground.deliver(_position(3, 47.5), SPOOFER, 0.5 + takeover_s + 0.2)
    assert ground.connection.vehicles()[3].address == SPOOFER
    assert ground.registry.get(3).pose.lat_deg == pytest.approx(47.5)
    # And now the old address is the stranger.
    ground.deliver(_position(3, SPOOFED_LAT_DEG), REAL, 0.5 + takeover_s + 0.3)
    assert ground.registry.get(3).pose.lat_deg == pytest.approx(47.5)


def test_ids_outside_the_allowed_ones_never_become_vehicles_or_telemetry():
    ground = _Unopened(allowed_system_ids=frozenset({1, 2, 3, 250}))
    with ground.connection.inbox(77, ["MISSION_REQUEST_INT"]) as inbox:
        for t_s in (0.0, 0.5, 1.0):
            ground.deliver(_heartbeat(77), SPOOFER, t_s)
            ground.deliver(_position(77, SPOOFED_LAT_DEG), SPOOFER, t_s)
            ground.deliver(_frame(D.MAVLink_mission_request_int_message(255, 190, 0, 0), 77), SPOOFER, t_s)
        assert inbox.get(0.0) is None
    ground.deliver(_heartbeat(0), SPOOFER, 1.5)  # 0 is the broadcast id, never a sender
    ground.deliver(_heartbeat(2), REAL, 1.5)
    assert set(ground.connection.vehicles()) == {2} and set(ground.registry.vehicles()) == {2}


def test_the_registry_alone_can_be_restricted_to_the_configured_ids():
    registry = TelemetryRegistry(RoleConfig(250, frozenset({1, 2, 3}), only_configured_ids=True))
    for system_id in (1, 4, 77, 250):
        registry.on_message(Received(_heartbeat(system_id), 0, time.monotonic(), REAL))
    assert set(registry.vehicles()) == {1, 250}


def test_stale_vehicles_are_named_and_silent_ones_expire():
    now_s = time.monotonic()
    registry = TelemetryRegistry(RoleConfig(250), expire_after_s=30.0)
    heard_ago_s = {1: 0.5, 2: 10.0, 77: 31.0}
    for system_id, ago_s in heard_ago_s.items():
        registry.on_message(Received(_heartbeat(system_id), 0, now_s - ago_s, REAL))
    # 77 was heard 31 s ago: gone. 2 is still listed, but stale: only plans naming it must be refused.
    assert set(registry.vehicles()) == {1, 2}
    assert registry.stale_system_ids(stale_after_s=3.0) == {2}
    # The connection forgets a silent vehicle's address too (so it cannot pin the address for a spoofer).
    connection = MavlinkConnection(ConnectionSettings(("udpin:127.0.0.1:0",), vehicle_expiry_s=30.0))
    connection._dispatch(Received(_heartbeat(77), 0, now_s - 31.0, SPOOFER))
    connection._dispatch(Received(_heartbeat(1), 0, now_s - 0.5, REAL))
    assert set(connection.vehicles()) == {1}


def test_a_udpout_link_to_loopback_listens_on_loopback_only():
    port = free_udp_port()
    urls = (f"udpout:127.0.0.1:{port}", f"udpout:localhost:{port}", f"udpin:127.0.0.1:{free_udp_port()}")
    with MavlinkConnection(ConnectionSettings(urls)) as connection:
        addresses = connection.local_addresses()
    assert [address[0] for address in addresses] == ["127.0.0.1"] * 3
    assert all(address[1] != 0 for address in addresses)


# -- the service link against the simulator ------------------------------------------------------------------


def _service_link(sim_port: int, **settings) -> VehicleLink:
    return VehicleLink(service_settings(mavlink_urls=f"udpout:127.0.0.1:{sim_port}", **settings))


def _near_origin(view) -> bool:
    return abs(view.lat_deg - ORIGIN["lat_deg"]) < 0.5 and abs(view.lon_deg - ORIGIN["lon_deg"]) < 0.5


@pytest.mark.sitl
def test_the_service_link_keeps_uav_3_and_refuses_77_while_a_spoofer_talks():
    with simulator([1, 2, 3, 4]) as process:
        link = _service_link(process.addresses()[0].port, uav_system_ids="1,2,3").open()
        try:
            connection = link.require_connection()
            assert set(connection.wait_for_vehicles([1, 2, 3, 250], 10.0)) == {1, 2, 3, 250}
            real_address = connection.vehicles()[3].address
            our_port = connection.local_addresses()[0][1]
            seen_ids: set[int] = set()
            uav3_samples = []

            def sample() -> None:
                views = link.vehicles()
                seen_ids.update(views)
                if 3 in views and views[3].has_pose:
                    uav3_samples.append(views[3])
                assert connection.vehicles()[3].address == real_address

            with Spoofer(our_port, 3, SPOOFED_LAT_DEG) as as_uav3, Spoofer(our_port, 77) as as_77:
                deadline = time.monotonic() + 3.0
                while time.monotonic() < deadline:
                    as_uav3.send_once()
                    as_77.send_once()
                    sample()
                    time.sleep(0.02)
            statistics = connection.statistics()[0]
            # Its mission target is where it always was: an upload with read-back reaches the real UAV 3.
            missions = missions_for([3], seed=7)
            outcomes = link.upload(missions, UploadOptions(start_item=0))
        finally:
            link.close()
    assert seen_ids == {1, 2, 3, 250}  # neither 77 (spoofed) nor 4 (real, but not a configured UAV)
    assert len(uav3_samples) > 50 and all(_near_origin(view) for view in uav3_samples)
    assert statistics.address_conflicts > 50 and statistics.foreign_system > 50
    assert outcomes[3].ok and outcomes[3].verified and outcomes[3].started, outcomes[3].reason


@pytest.mark.sitl
def test_a_one_off_spoofed_vehicle_goes_stale_then_expires_while_the_real_ones_stay():
    expiry_s = 6.0
    with simulator([1]) as process:
        link = VehicleLink(
            service_settings(mavlink_urls=f"udpout:127.0.0.1:{process.addresses()[0].port}", stale_after_s=2.0),
            vehicle_expiry_s=expiry_s,
        ).open()
        try:
            connection = link.require_connection()
            assert connection.wait_for_vehicles([1, 250], 10.0)
            with Spoofer(connection.local_addresses()[0][1], 77) as as_77:
                as_77.send_for(0.3)
            appeared = _poll(lambda: 77 in link.vehicles(), 2.0)
            went_stale = _poll(lambda: 77 in link.stale_system_ids() and link.vehicles()[77].stale, 4.0)
            stale_while_listed = link.stale_system_ids()
            expired = _poll(lambda: 77 not in link.vehicles(), expiry_s + 2.0)
            remaining = link.vehicles()
        finally:
            link.close()
    assert appeared and went_stale and expired
    assert stale_while_listed == {77}  # the real vehicles are fresh: a plan naming only them is not blocked
    assert {1, 250} <= set(remaining) and not remaining[1].stale


def _poll(condition, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.05)
    return condition()
