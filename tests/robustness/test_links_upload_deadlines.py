"""Issue 9, item 1: an upload never timed out while the vehicle kept talking.

The inbox took MISSION_CURRENT, which vehicles send every second, so the 1.5 s response timeout restarted
forever: a vehicle that ignored MISSION_COUNT was never retried or failed, and a lost MISSION_COUNT was
only resent when two MISSION_CURRENTs in a row happened to be lost too. Now only the awaited reply counts
and every wait has a deadline.
"""

import threading
import time

import pytest

from gcs.services.fleet_link import VehicleLink
from links.connection import ConnectionSettings, MavlinkConnection, signing_key_from_passphrase
from links.mission_protocol import MissionClient, MissionProtocolError, ProtocolTiming
from links.mission_upload import UploadOptions, upload_missions
from tests.links.udp_helpers import free_udp_port
from tests.robustness.links_helpers import ChattyDeafVehicle, missions_for, service_settings, simulator

pytestmark = pytest.mark.timeout(120)

# Short timeouts keep the unit tests quick; what they check is the count of retries, not the time.
FAST = ProtocolTiming(response_timeout_s=0.2, item_timeout_s=0.1, retries=5)
KEY = signing_key_from_passphrase("k")
OTHER_KEY = signing_key_from_passphrase("not k")
ISSUE_DEADLINE_S = 15.0  # "a silent or signing-mismatched vehicle fails within 15 s"


def _ground(port: int, **settings) -> MavlinkConnection:
    return MavlinkConnection(ConnectionSettings((f"udpin:127.0.0.1:{port}",), **settings))


def test_a_vehicle_that_talks_but_ignores_mission_count_gets_every_retry_and_then_fails():
    port = free_udp_port()
    items = missions_for([1], seed=1)[1]
    with _ground(port) as connection, ChattyDeafVehicle(port, 1, ignore_counts=None) as vehicle:
        assert connection.wait_for_vehicles([1], 5.0)
        with pytest.raises(MissionProtocolError, match="no answer to MISSION_COUNT after 5 retries") as raised:
            MissionClient(connection, 1, timing=FAST).upload(items)
        time.sleep(0.1)  # the last MISSION_COUNT is in flight on loopback
        chatter = vehicle.mission_current_sent
    assert raised.value.timed_out and raised.value.items_sent == 0 and raised.value.resends == FAST.retries
    # The first MISSION_COUNT and each of the 5 retries reached the vehicle, while it sent far more
    # MISSION_CURRENTs than that: they no longer hold the timeout open.
    assert vehicle.counts_received == 1 + FAST.retries
    assert chatter > 3 * vehicle.counts_received


def test_a_lost_mission_count_is_resent_on_its_own_deadline_despite_the_chatter():
    port = free_udp_port()
    items = missions_for([1], seed=2)[1]
    with _ground(port) as connection, ChattyDeafVehicle(port, 1, ignore_counts=2) as vehicle:
        assert connection.wait_for_vehicles([1], 5.0)
        stats = MissionClient(connection, 1, timing=FAST).upload(items)
    # Two MISSION_COUNTs "lost" (ignored), so exactly two resends, each on its deadline, then the transfer.
    assert stats.resends == 2 and vehicle.counts_received == 3
    assert stats.acknowledged and vehicle.accepted.is_set() and len(vehicle.items) == len(items)


def test_closing_the_connection_ends_a_running_upload_at_once():
    port = free_udp_port()
    items = missions_for([1], seed=3)[1]
    # A long response timeout: closing must end the wait at once, not at the next timeout or after the retries.
    slow_timing = ProtocolTiming(response_timeout_s=5.0)
    with ChattyDeafVehicle(port, 1, ignore_counts=None):
        connection = _ground(port).open()
        try:
            assert connection.wait_for_vehicles([1], 5.0)
            results = {}
            worker = threading.Thread(
                target=lambda: results.update(
                    upload_missions(connection, {1: items}, UploadOptions(timing=slow_timing))
                ),
                daemon=True,
            )
            worker.start()
            time.sleep(0.5)  # the upload is waiting for an answer to MISSION_COUNT
            closed_at = time.monotonic()
        finally:
            connection.close()
        worker.join(slow_timing.response_timeout_s)
        ended_after_s = time.monotonic() - closed_at
    assert not worker.is_alive()
    # The issue's bound (SIGTERM must not wait for an upload): well inside the 5 s timeout the wait was in.
    assert ended_after_s < 1.0
    result = results[1]
    assert not result.ok and "closed" in result.reason


def test_closing_the_service_link_ends_its_uploads_at_once():
    """What the service's shutdown does after its upload grace period: VehicleLink.close() must not wait
    for the retries of an upload to a vehicle that does not answer."""
    port = free_udp_port()
    link = VehicleLink(service_settings(mavlink_urls=f"udpin:127.0.0.1:{port}")).open()
    outcomes = {}
    with ChattyDeafVehicle(port, 1, ignore_counts=None):
        try:
            assert link.require_connection().wait_for_vehicles([1], 5.0)
            worker = threading.Thread(
                target=lambda: outcomes.update(link.upload(missions_for([1], seed=6), UploadOptions(start_item=0))),
                daemon=True,
            )
            worker.start()
            time.sleep(0.5)  # waiting for an answer to MISSION_COUNT, 8.5 s of retries still ahead
            closed_at = time.monotonic()
        finally:
            link.close()
        worker.join(10.0)
        ended_after_s = time.monotonic() - closed_at
    assert not worker.is_alive() and ended_after_s < 1.0
    assert not outcomes[1].ok and "closed" in outcomes[1].reason


def _wait_for_all(connection, system_ids, timeout_s: float = 10.0):
    heard = connection.wait_for_vehicles(system_ids, timeout_s)
    assert set(heard) == set(system_ids), f"not heard: {sorted(set(system_ids) - set(heard))}"


@pytest.mark.sitl
@pytest.mark.parametrize("case", ["vehicle signs, we do not", "we sign, the vehicle does not", "different keys"])
def test_a_signing_mismatched_vehicle_fails_alone_within_15_s_saying_signing_may_be_the_cause(case):
    """Ten UAVs that share our signing setup take their missions; UAV 31, on its own simulator with the other
    setup, fails within the issue's 15 s, and its error names signing."""
    good_ids, odd_id = list(range(1, 11)), 31
    ground_key, good_key, odd_key, hint = {
        "vehicle signs, we do not": (None, None, KEY, "signs its traffic and ours is unsigned"),
        "we sign, the vehicle does not": (KEY, KEY, None, "failed our signature check"),
        "different keys": (KEY, KEY, OTHER_KEY, "failed our signature check"),
    }[case]
    missions = missions_for([*good_ids, odd_id], seed=4)
    port = free_udp_port()
    url = f"udpout:127.0.0.1:{port}"
    settings = {"signing_key": ground_key, "signing_required": ground_key is not None}
    with (
        _ground(port, **settings) as connection,
        simulator(good_ids, signing_key=good_key, link_url=url),
        simulator([odd_id], mother_system_id=251, signing_key=odd_key, link_url=url),
    ):
        _wait_for_all(connection, good_ids)
        if ground_key is None:
            _wait_for_all(connection, [odd_id])  # its traffic is heard, it just does not listen to us
        else:
            time.sleep(1.0)  # its frames arrive and are refused: the hint counts them
        started = time.monotonic()
        results = upload_missions(connection, missions, UploadOptions())
        elapsed_s = time.monotonic() - started
    print(f"\n{case}: UAV {odd_id} failed after {results[odd_id].duration_s:.2f} s: {results[odd_id].reason}")
    assert all(results[sid].ok and results[sid].verified for sid in good_ids), {
        sid: results[sid].reason for sid in good_ids if not results[sid].ok
    }
    odd = results[odd_id]
    assert not odd.ok and odd.step == "upload"
    assert "no answer to MISSION_COUNT after 5 retries" in odd.reason and odd.resends == 5
    assert "signing may be the cause" in odd.reason and hint in odd.reason, odd.reason
    # The documented retry budget, and the issue's bound: it fails, it does not hang.
    assert UploadOptions().timing.silent_vehicle_budget_s <= odd.duration_s < ISSUE_DEADLINE_S
    assert elapsed_s < ISSUE_DEADLINE_S


@pytest.mark.sitl
def test_a_silent_vehicle_fails_alone_within_15_s_and_no_signing_is_blamed():
    good_ids, silent_id = list(range(1, 11)), 31  # nothing flies 31
    missions = missions_for([*good_ids, silent_id], seed=5)
    with simulator(good_ids) as process:
        port = process.addresses()[0].port
        with MavlinkConnection(ConnectionSettings((f"udpout:127.0.0.1:{port}",))) as connection:
            _wait_for_all(connection, good_ids)
            results = upload_missions(connection, missions, UploadOptions())
    assert all(results[sid].ok for sid in good_ids)
    silent = results[silent_id]
    print(f"\nsilent: UAV {silent_id} failed after {silent.duration_s:.2f} s: {silent.reason}")
    assert not silent.ok and "no answer to MISSION_COUNT" in silent.reason
    assert "signing" not in silent.reason  # nothing was heard from it: no grounds to blame signing
    assert silent.duration_s < ISSUE_DEADLINE_S
