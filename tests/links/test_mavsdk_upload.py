"""Our upload client against MAVSDK's MissionRawServer, a real and independent vehicle-side peer."""

import contextlib
import time

import numpy as np
import pytest

from links.connection import ConnectionSettings, MavlinkConnection
from links.geodesy import GeodeticPoint, LocalFrame
from links.mission_encoding import PROFILES, EncodingOptions, encode_path
from links.mission_items import float32
from links.mission_protocol import MissionClient, ProtocolTiming
from links.mission_upload import UploadMonitor, UploadOptions, upload_missions
from tests.links.mavsdk_vehicle import MavsdkVehicle
from tests.links.path_fixtures import random_path
from tests.links.udp_helpers import LossyUdpProxy, free_tcp_port, free_udp_port

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(120)]

FRAME = LocalFrame(GeodeticPoint(47.3977, 8.5456, 488.0))
# MAVSDK's server answers no DO_SET_MODE (that is its ActionServer's job): upload, verify, set current.
NO_AUTO = UploadOptions(switch_to_auto=False)


@contextlib.contextmanager
def vehicles(system_ids, gcs_port):
    started = []
    try:
        for system_id in system_ids:
            started.append(MavsdkVehicle(system_id, gcs_port))
        yield started
    finally:
        for vehicle in started:
            vehicle.close()


def _assert_arrived_item_for_item(sent, arrived):
    assert len(arrived) == len(sent)
    for seq, (ours, theirs) in enumerate(zip(sent, arrived, strict=True)):
        assert theirs.seq == seq
        assert (theirs.command, theirs.frame, theirs.autocontinue) == (ours.command, ours.frame, ours.autocontinue)
        assert (theirs.x, theirs.y) == (ours.x, ours.y)
        for name in ("param1", "param2", "param3", "param4", "z"):
            assert getattr(theirs, name) == float32(getattr(ours, name)), (seq, name)


@pytest.mark.parametrize("profile", PROFILES)
def test_every_profile_arrives_item_for_item(profile):
    path = random_path(np.random.default_rng(21), segment_count=6)
    items = encode_path(path, FRAME, EncodingOptions(profile=profile, speed_m_s=100.0, chord_tolerance_m=5.0)).items
    port = free_udp_port()
    with (
        MavlinkConnection(ConnectionSettings((f"udpin:127.0.0.1:{port}",))) as connection,
        vehicles([11], port) as (vehicle,),
    ):
        results = upload_missions(connection, {11: items}, NO_AUTO)
        assert results[11].ok, results[11].reason
        assert results[11].verified and results[11].acknowledged and results[11].started
        missions = vehicle.wait_for_missions(1, 5.0)
        _assert_arrived_item_for_item(items, missions[-1])
        # set current 0 reached the vehicle (MAVSDK reports it as its current item)
        deadline = time.monotonic() + 3
        while 0 not in vehicle.current_items and time.monotonic() < deadline:
            time.sleep(0.05)
        assert 0 in vehicle.current_items


def test_dead_vehicle_fails_alone_within_budget_while_others_succeed():
    path = random_path(np.random.default_rng(5), segment_count=4)
    items = encode_path(path, FRAME).items
    port = free_udp_port()
    timing = ProtocolTiming(response_timeout_s=0.5, item_timeout_s=0.25, retries=3)
    options = UploadOptions(timing=timing, switch_to_auto=False, discovery_timeout_s=1.0)
    with (
        MavlinkConnection(ConnectionSettings((f"udpin:127.0.0.1:{port}",))) as connection,
        vehicles([21, 22, 23], port),
    ):
        assert set(connection.wait_for_vehicles([21, 22, 23], 5.0)) == {21, 22, 23}
        started = time.monotonic()
        results = upload_missions(connection, {21: items, 22: items, 23: items, 24: items}, options)
        elapsed = time.monotonic() - started
    assert all(results[sid].ok for sid in (21, 22, 23)), [results[sid].reason for sid in (21, 22, 23)]
    dead = results[24]
    assert not dead.ok and dead.step == "upload" and dead.attempts == 1
    assert "no answer to MISSION_COUNT" in dead.reason
    assert dead.duration_s == pytest.approx(options.silent_vehicle_budget_s, abs=0.5)
    assert elapsed < options.silent_vehicle_budget_s + 1.0


@pytest.mark.slow
def test_lossy_link_still_completes_and_verifies():
    path = random_path(np.random.default_rng(8), segment_count=6)
    items = encode_path(path, FRAME, EncodingOptions(speed_m_s=100.0)).items
    port = free_udp_port()
    with (
        MavlinkConnection(ConnectionSettings((f"udpin:127.0.0.1:{port}",))) as connection,
        LossyUdpProxy(port, drop_fraction=0.2, seed=3) as proxy,
        vehicles([31, 32, 33], proxy.port) as fleet,
    ):
        monitor = UploadMonitor([31, 32, 33], {31: len(items), 32: len(items), 33: len(items)})
        results = upload_missions(connection, {sid: items for sid in (31, 32, 33)}, NO_AUTO, monitor)
        assert proxy.dropped > 0
    for vehicle in fleet:
        result = results[vehicle.system_id]
        assert result.ok and result.verified, result.reason
        _assert_arrived_item_for_item(items, vehicle.missions[-1])
    assert sum(r.resends + r.re_requests for r in results.values()) > 0  # loss was really recovered from
    assert all(p.step == "done" for p in monitor.snapshot().values())


def test_several_links_at_once_udp_and_tcp_each_vehicle_on_its_own():
    items = encode_path(random_path(np.random.default_rng(9), segment_count=4), FRAME).items
    other_items = items[:-1]
    udp_port = free_udp_port()
    tcp_port = free_tcp_port()
    tcp_vehicle = MavsdkVehicle(42, url=f"tcpin://127.0.0.1:{tcp_port}")
    try:
        with (
            vehicles([41], udp_port) as (udp_vehicle,),
            MavlinkConnection(
                ConnectionSettings((f"udpin:127.0.0.1:{udp_port}", f"tcp:127.0.0.1:{tcp_port}"))
            ) as connection,
        ):
            endpoints = connection.wait_for_vehicles([41, 42], 5.0)
            assert (endpoints[41].link_index, endpoints[42].link_index) == (0, 1)
            results = upload_missions(connection, {41: items, 42: other_items}, NO_AUTO)
            assert results[41].ok and results[42].ok, (results[41].reason, results[42].reason)
            _assert_arrived_item_for_item(items, udp_vehicle.wait_for_missions(1, 5.0)[-1])
            _assert_arrived_item_for_item(other_items, tcp_vehicle.wait_for_missions(1, 5.0)[-1])
    finally:
        tcp_vehicle.close()


def test_clear_is_acknowledged():
    items = encode_path(random_path(np.random.default_rng(4), segment_count=3), FRAME).items
    port = free_udp_port()
    with (
        MavlinkConnection(ConnectionSettings((f"udpin:127.0.0.1:{port}",))) as connection,
        vehicles([51], port) as (vehicle,),
    ):
        connection.wait_for_vehicles([51], 5.0)
        client = MissionClient(connection, 51)
        client.upload(items)
        client.clear()
        deadline = time.monotonic() + 3.0
        while not vehicle.clears and time.monotonic() < deadline:
            time.sleep(0.05)
    assert vehicle.clears
