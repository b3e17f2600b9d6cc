"""Protocol corner cases against a small fake vehicle (a unit-test helper; the real peers are MAVSDK's
MissionRawServer and the simulator, in test_mavsdk_upload.py and test_sim_upload.py)."""

import math
import time

import pytest

from links.connection import ConnectionSettings, MavlinkConnection, MavlinkConnectionError
from links.geodesy import GeodeticPoint, LocalFrame
from links.mission_encoding import EncodingOptions, encode_path
from links.mission_protocol import MissionClient, MissionProtocolError, ProtocolTiming, auto_mode_parameters
from links.mission_upload import UploadMonitor, UploadOptions, upload_missions
from planner.path import Path, Pose, Segment
from tests.links.udp_helpers import FakeVehicle, free_udp_port

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(60)]

FRAME = LocalFrame(GeodeticPoint(47.3977, 8.5456, 488.0))
ITEMS = encode_path(
    Path(Pose(0.0, 0.0, 0.5), (Segment.line(2000.0), Segment.arc(2000.0, 2.0), Segment.line(500.0))),
    FRAME,
    EncodingOptions(speed_m_s=100.0),
).items
FAST = ProtocolTiming(response_timeout_s=0.4, item_timeout_s=0.2, retries=2)


def _connection():
    port = free_udp_port()
    return port, MavlinkConnection(ConnectionSettings((f"udpin:127.0.0.1:{port}",)))


def test_full_delivery_ends_in_auto_with_ardupilot_mode_number():
    port, connection = _connection()
    with connection, FakeVehicle(port, 5) as vehicle:
        result = upload_missions(connection, {5: ITEMS}, UploadOptions(timing=FAST))[5]
        assert result.ok, result.reason
        assert result.verified and result.started
    assert [m.command for m in vehicle.items] == [item.command for item in ITEMS]
    assert vehicle.custom_mode == 10  # ArduPlane AUTO
    assert auto_mode_parameters(1, 3) == (1.0, 10.0)


def test_legacy_requests_are_answered_and_verified_with_float_tolerance():
    port, connection = _connection()
    with connection, FakeVehicle(port, 6, legacy_requests=True) as vehicle:
        result = upload_missions(connection, {6: ITEMS}, UploadOptions(timing=FAST, switch_to_auto=False))[6]
    assert result.ok and result.verified, result.reason
    assert result.legacy_requests == len(ITEMS)
    assert all(m.get_type() == "MISSION_ITEM" for m in vehicle.items)


def test_a_late_ack_of_an_earlier_transfer_does_not_end_this_one():
    # Seen at 25 % loss on a loaded machine: a retry's transfer taken as done on the first attempt's late ACK, and
    # the read-back then found the vehicle holding nothing.
    port, connection = _connection()
    with connection, FakeVehicle(port, 8, stale_ack_after_first_item=True) as vehicle:
        stats = MissionClient(connection, 8, timing=FAST).upload(ITEMS)
        result = upload_missions(connection, {8: ITEMS}, UploadOptions(timing=FAST, switch_to_auto=False))[8]
    assert stats.acknowledged and stats.requests == len(ITEMS)
    assert result.ok and result.verified, result.reason
    assert [m.seq for m in vehicle.items] == list(range(len(ITEMS)))


def test_items_requested_in_reverse_order_still_upload():
    port, connection = _connection()
    with connection, FakeVehicle(port, 7, request_order="reversed") as vehicle:
        stats = MissionClient(connection, 7, timing=FAST).upload(ITEMS)
    assert stats.acknowledged and stats.requests == len(ITEMS)
    assert [m.seq for m in vehicle.items] == list(range(len(ITEMS)))


def test_error_ack_is_surfaced_by_name_and_not_retried():
    port, connection = _connection()
    with connection, FakeVehicle(port, 8, refuse_with=4) as _:  # MAV_MISSION_NO_SPACE
        result = upload_missions(connection, {8: ITEMS}, UploadOptions(timing=FAST))[8]
    assert not result.ok and result.result_name == "MAV_MISSION_NO_SPACE" and result.attempts == 1
    assert "MAV_MISSION_NO_SPACE" in result.reason


def test_silent_vehicle_times_out_after_the_configured_retries():
    port, connection = _connection()
    with connection:
        started = time.monotonic()
        with pytest.raises(MissionProtocolError, match="no answer to MISSION_COUNT after 2 retries") as error:
            MissionClient(connection, 99, timing=FAST).upload(ITEMS)
        elapsed = time.monotonic() - started
    assert error.value.timed_out and error.value.result_name is None
    assert elapsed == pytest.approx(FAST.silent_vehicle_budget_s, abs=0.2)


def test_progress_callback_sees_every_item():
    port, connection = _connection()
    seen = []
    with connection, FakeVehicle(port, 9):
        MissionClient(connection, 9, timing=FAST, on_item=lambda done, total: seen.append((done, total))).upload(ITEMS)
    assert seen[-1] == (len(ITEMS), len(ITEMS)) and len(seen) == len(ITEMS)


def test_lost_final_ack_is_left_to_read_back_verification():
    port, connection = _connection()
    with connection, FakeVehicle(port, 10, send_final_ack=False):
        result = upload_missions(connection, {10: ITEMS}, UploadOptions(timing=FAST, switch_to_auto=False))[10]
    assert result.ok and result.verified and not result.acknowledged, result.reason


def test_home_written_into_item_0_by_the_vehicle_passes_verification_of_a_home_item_mission():
    items = encode_path(
        Path(Pose(0.0, 0.0, 0.5), (Segment.line(2000.0), Segment.arc(2000.0, 2.0))),
        FRAME,
        EncodingOptions(speed_m_s=100.0, leading_home_item=True),
    ).items
    port, connection = _connection()
    with connection, FakeVehicle(port, 11, home_in_item_0=(47.1, 8.2, 612.0)) as vehicle:
        refused = upload_missions(connection, {11: items}, UploadOptions(timing=FAST, start_item=None))[11]
        result = upload_missions(
            connection, {11: items}, UploadOptions(timing=FAST, start_item=None, leading_home_item=True)
        )[11]
    assert not refused.ok and refused.step == "verify" and "item 0" in refused.reason
    assert result.ok and result.verified, result.reason
    assert vehicle.items[0].x == round(47.1 * 1e7)  # the vehicle really kept its own home


def test_loiter_radii_stored_in_10_m_steps_pass_verification_with_the_step():
    path = Path(Pose(0.0, 0.0, 0.3), (Segment.line(3000.0), Segment.arc(1234.5, -4 * math.pi), Segment.line(500.0)))
    unrounded = encode_path(path, FRAME, EncodingOptions(profile="loiter")).items
    rounded = encode_path(path, FRAME, EncodingOptions(profile="loiter", loiter_radius_step_m=10.0)).items
    options = UploadOptions(timing=FAST, start_item=None, loiter_radius_step_m=10.0)
    port, connection = _connection()
    with connection, FakeVehicle(port, 12, arduplane_loiter_radii=True) as vehicle:
        refused = upload_missions(connection, {12: unrounded}, UploadOptions(timing=FAST, start_item=None))[12]
        tolerated = upload_missions(connection, {12: unrounded}, options)[12]
        exact = upload_missions(connection, {12: rounded}, options)[12]
    assert not refused.ok and refused.step == "verify"
    assert tolerated.ok and tolerated.verified, tolerated.reason
    assert exact.ok and exact.verified, exact.reason
    assert [item.param3 for item in vehicle.items if item.command == 18] == [1230.0]


class _LinkBreaksFor:
    """The connection, except that sending to `broken_system_id` fails as a closed link does."""

    def __init__(self, connection, broken_system_id: int):
        self._connection = connection
        self._broken_system_id = broken_system_id

    def send(self, message, target_system=None):
        if target_system == self._broken_system_id:
            raise MavlinkConnectionError("the MAVLink connection is closed")
        self._connection.send(message, target_system)

    def __getattr__(self, name):
        return getattr(self._connection, name)


def test_a_link_error_fails_that_vehicle_alone_with_the_error_text():
    port, connection = _connection()
    with connection, FakeVehicle(port, 13), FakeVehicle(port, 14):
        results = upload_missions(
            _LinkBreaksFor(connection, 14), {13: ITEMS, 14: ITEMS}, UploadOptions(timing=FAST, switch_to_auto=False)
        )
    assert results[13].ok, results[13].reason
    broken = results[14]
    assert not broken.ok and broken.step == "upload" and broken.result_name is None
    assert "MavlinkConnectionError: the MAVLink connection is closed" in broken.reason


def test_uploading_on_a_closed_connection_returns_failed_results():
    _, connection = _connection()
    with connection:
        pass
    results = upload_missions(connection, {15: ITEMS, 16: ITEMS}, UploadOptions(timing=FAST, discovery_timeout_s=0.1))
    assert all(not result.ok and "connection is closed" in result.reason for result in results.values())


@pytest.mark.parametrize("refuse_at_item", [None, 2])
def test_error_ack_ends_a_download_at_once_with_its_name(refuse_at_item):
    # Timeouts long enough that waiting them out (4 s for the count, 2 s per item) cannot pass for refusal.
    patient = ProtocolTiming(response_timeout_s=1.0, item_timeout_s=0.5, retries=3)
    port, connection = _connection()
    with connection, FakeVehicle(port, 17, refuse_download_with=14, refuse_download_at_item=refuse_at_item):
        client = MissionClient(connection, 17, timing=patient)
        client.upload(ITEMS)
        connection.wait_for_vehicles([17], 2.0)
        started = time.monotonic()
        with pytest.raises(MissionProtocolError, match="refused the download.*MAV_MISSION_DENIED") as error:
            client.download()
        elapsed = time.monotonic() - started
    assert error.value.result_name == "MAV_MISSION_DENIED" and not error.value.timed_out
    assert error.value.items_sent == (refuse_at_item or 0)
    assert elapsed < 0.4


def test_download_refused_during_verification_fails_the_vehicle_without_retrying():
    port, connection = _connection()
    with connection, FakeVehicle(port, 18, refuse_download_with=14):
        result = upload_missions(connection, {18: ITEMS}, UploadOptions(timing=FAST, switch_to_auto=False))[18]
    assert not result.ok and result.step == "verify" and result.result_name == "MAV_MISSION_DENIED"
    assert result.duration_s < FAST.silent_vehicle_budget_s


def test_a_failing_upload_worker_still_gives_a_failed_result():
    # A monitor that does not know vehicle 20 makes that vehicle's worker itself fail (KeyError).
    _, connection = _connection()
    monitor = UploadMonitor([19], {19: len(ITEMS)})
    with connection:
        results = upload_missions(connection, {20: ITEMS}, UploadOptions(timing=FAST, discovery_timeout_s=0.0), monitor)
    assert not results[20].ok and "KeyError" in results[20].reason


def test_a_started_mission_begins_after_a_leading_home_item():
    """The one start-item rule, which the service and the CLI both use."""
    assert (UploadOptions.starting(True).start_item, UploadOptions.starting(True).switch_to_auto) == (0, True)
    assert UploadOptions.starting(True, leading_home_item=True).start_item == 1
    not_started = UploadOptions.starting(False, leading_home_item=True, loiter_radius_step_m=10.0)
    assert (not_started.start_item, not_started.switch_to_auto) == (None, False)
    assert not_started.leading_home_item and not_started.loiter_radius_step_m == 10.0
