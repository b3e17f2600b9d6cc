"""A replay answers mission downloads from the missions downloaded in its log: links' own MissionClient gets the
recorded items field by field (its connection's own telemetry log shows the answers on the wire), the mission as of
the replay's point in the log, also when the replay runs behind its schedule; a pymavlink ground station gets the
legacy MISSION_ITEM, an out-of-range refusal, and nothing (with one notice each) for a mission not in the log or
not reached yet."""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest

from links.connection import ConnectionSettings, MavlinkConnection
from links.mavlink_dialect import get_dialect, get_mavutil
from links.mission_protocol import MissionClient
from links.tlog import TlogWriter, read_tlog
from links.tlog_replay import ReplayResult, replay_tlogs
from tests.links.test_tlog_missions import GCS, VEHICLE, download, mission, pack
from tests.links.udp_helpers import free_udp_port

D = get_dialect()
START_US = 1_700_000_000_000_000
FRAME_INTERVAL_US = 20_000

pytestmark = pytest.mark.timeout(60)


def position(time_ms: int) -> bytes:
    return pack(D.MAVLink_global_position_int_message(time_ms, 515_000_000, -1_000_000, 10**5, 10**5, 0, 0, 0, 9000), 7)


def write_log(tmp_path, records: list[tuple[int, bytes]]) -> list:
    writer = TlogWriter(tmp_path, "flight", rotate_bytes=10**7, rotate_s=3600.0)
    writer.write(records)
    writer.close()
    return writer.files


def flight(downloads: dict[int, list[bytes]], seconds: float) -> list[tuple[int, bytes]]:
    """(timestamp, frame): the vehicle's HEARTBEAT and positions every 20 ms for `seconds` (time_boot_ms: the
    record's ms into the log), and at given ms a download's frames, 1 ms apart."""
    records = [(START_US, pack(D.MAVLink_heartbeat_message(D.MAV_TYPE_GCS, 8, 0, 0, 4, 3), *GCS))]
    for time_ms in range(0, round(seconds * 1000), FRAME_INTERVAL_US // 1000):
        vehicle_heartbeat = pack(D.MAVLink_heartbeat_message(1, 3, 0, 0, 4, 3), VEHICLE)
        records.append((START_US + time_ms * 1000, vehicle_heartbeat if time_ms % 200 == 0 else position(time_ms)))
        for offset_ms, frame in enumerate(downloads.get(time_ms, []), start=1):
            records.append((START_US + (time_ms + offset_ms) * 1000, frame))
    return records


def wait_for(what: str, timeout_s: float, check: Callable[[], Any]) -> Any:
    deadline_s = time.monotonic() + timeout_s
    while time.monotonic() < deadline_s:
        if value := check():
            return value
        time.sleep(0.01)
    pytest.fail(f"timed out after {timeout_s} s waiting for {what}")


@contextlib.contextmanager
def replaying(files, url: str, linger_s: float = 20.0, speedup: float = 1.0) -> Iterator[tuple[list[str], dict]]:
    """The replay on a thread; yields its notices and, once it has ended, {"result": ReplayResult}."""
    notices: list[str] = []
    outcome: dict[str, ReplayResult] = {}
    stop = threading.Event()

    def run() -> None:
        outcome["result"] = replay_tlogs(
            files, url, speedup=speedup, stop=stop, on_notice=notices.append, linger_s=linger_s
        )

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    try:
        yield notices, outcome
    finally:
        stop.set()
        thread.join(5)


def lingering(notices: list[str]) -> bool:
    return any(n.startswith("every frame sent; answering mission downloads") for n in notices)


def test_links_mission_client_downloads_the_recorded_mission_field_by_field(tmp_path):
    route = mission(515_000_000, points=6)
    recorded_download = download(route, current_seq=3)
    files = write_log(tmp_path, flight({100: recorded_download}, seconds=0.4))
    port = free_udp_port()
    settings = ConnectionSettings((f"udpin:127.0.0.1:{port}",), tlog_dir=str(tmp_path / "client"))
    with MavlinkConnection(settings) as connection:
        with replaying(files, f"udpout:127.0.0.1:{port}") as (notices, outcome):
            wait_for("the replay's last frame", 10, lambda: lingering(notices))
            started_s = time.monotonic()
            items = MissionClient(connection, VEHICLE).download()
            download_s = time.monotonic() - started_s
        tlog_files = connection.tlog_status().files
    assert items == route
    print(f"\ndownloaded {len(items)} items from the replay in {download_s * 1000:.0f} ms")
    assert outcome["result"].answers_sent == 1 + len(route)
    answering = [n for n in notices if n.startswith("answering")]
    assert answering == [
        f"answering system {GCS[0]}'s download of system {VEHICLE}'s mission with the {len(route)} items it sent "
        f"{(100 + len(route) + 1) / 1000:.1f} s into the log"
    ]

    # On the wire, as the client's own telemetry log recorded it: the replayed recording first, then the answers,
    # the same messages field by field (the same requester: 255/190), numbered on from the vehicle's last frame.
    parser = D.MAVLink(None)
    from_vehicle = [r for r in read_tlog(tlog_files[0]) if r.source_system == VEHICLE]
    mission_frames = [r for r in from_vehicle if parser.decode(bytearray(r.frame)).get_type().startswith("MISSION_")]
    replayed, answers = mission_frames[: len(recorded_download)], mission_frames[len(recorded_download) :]
    assert [r.frame for r in replayed] == recorded_download
    assert len(answers) == len(recorded_download)
    for answer, recorded in zip(answers, recorded_download, strict=True):
        assert parser.decode(bytearray(answer.frame)).to_dict() == parser.decode(bytearray(recorded)).to_dict()
        assert (answer.source_system, answer.source_component) == (VEHICLE, 1)
    assert from_vehicle[-len(answers) :] == answers  # after the vehicle's last replayed frame
    last_replayed_seq = from_vehicle[-len(answers) - 1].sequence
    assert [a.sequence for a in answers] == [(last_replayed_seq + 1 + i) % 256 for i in range(len(answers))]


def test_a_download_mid_replay_gets_the_mission_of_that_point_and_after_the_last_frame_the_last(tmp_path):
    first, second = mission(515_000_000), mission(516_000_000, points=5)
    files = write_log(tmp_path, flight({100: download(first), 1000: download(second)}, seconds=1.4))
    port = free_udp_port()
    heard_ms: list[int] = []

    def note_time(received) -> None:
        if received.message.get_type() == "GLOBAL_POSITION_INT":
            heard_ms.append(received.message.time_boot_ms)

    with MavlinkConnection(ConnectionSettings((f"udpin:127.0.0.1:{port}",))) as connection:
        connection.subscribe(note_time)
        with replaying(files, f"udpout:127.0.0.1:{port}") as (notices, _outcome):
            wait_for("the replay 0.3 s into the log", 10, lambda: heard_ms and heard_ms[-1] >= 300)
            mid_flight = MissionClient(connection, VEHICLE).download()
            mid_flight_heard_ms = heard_ms[-1]
            wait_for("the replay's last frame", 10, lambda: lingering(notices))
            at_the_end = MissionClient(connection, VEHICLE).download()
    assert mid_flight_heard_ms < 1000  # the second download was not reached yet
    assert mid_flight == first
    assert at_the_end == second


class _SlowLink:
    """The replay's link, standing in for a socket: each frame takes 0.2 ms to send, so a log whose frames are
    all due at once keeps the replay behind its schedule for as long as it sends; a ground station's
    MISSION_REQUEST_LIST arrives after the 50th frame."""

    def __init__(self) -> None:
        self.sent: list[bytes] = []
        self._inbox: list[Any] = []
        self._parser = D.MAVLink(None)
        self._parser.robust_parsing = True

    def write(self, frame: bytes) -> None:
        time.sleep(0.0002)
        self.sent.append(bytes(frame))
        if len(self.sent) == 50:
            request = pack(D.MAVLink_mission_request_list_message(VEHICLE, 1, 0), *GCS)
            self._inbox.extend(self._parser.parse_buffer(request) or [])

    def recv_msg(self) -> Any:
        return self._inbox.pop(0) if self._inbox else None

    def select(self, timeout_s: float) -> None:
        time.sleep(timeout_s)

    def close(self) -> None:
        pass


def test_a_replay_behind_its_schedule_still_answers_in_time(tmp_path, monkeypatch):
    # Every frame due at once: the replay sends without ever waiting, and must still read the requests (a replay
    # that read them only while waiting for its next frame answered after its last one, too late for a download).
    route = mission(515_000_000)
    heartbeat = pack(D.MAVLink_heartbeat_message(1, 3, 0, 0, 4, 3), VEHICLE)
    frames = [heartbeat, *download(route), *(position(i) for i in range(2_000))]
    files = write_log(tmp_path, [(START_US, frame) for frame in frames])
    link = _SlowLink()
    monkeypatch.setattr("links.tlog_replay._open", lambda url: link)
    result = replay_tlogs(files, "udpout:127.0.0.1:9")
    assert result.frames_sent == len(frames)
    parser = D.MAVLink(None)
    kinds = [message.get_type() for frame in link.sent for message in (parser.parse_buffer(frame) or [])]
    answer_at = next(
        index
        for index, frame in enumerate(link.sent)
        if frame[7] == 44
        and frame[5] == VEHICLE  # MAVLink 2: message id 44, MISSION_COUNT, from the vehicle
        and index > len(download(route))  # not the recorded download's own MISSION_COUNT
    )
    # Answered within the next poll (every 20 ms: about 100 frames), long before the last of the 2000.
    assert 50 < answer_at < 50 + 400, answer_at
    assert kinds.count("MISSION_COUNT") == 2


def test_a_pymavlink_station_gets_legacy_items_refusals_and_notices_for_what_is_not_recorded(tmp_path):
    route = mission(515_000_000)
    files = write_log(tmp_path, flight({500: download(route)}, seconds=0.6))
    port = free_udp_port()
    station = get_mavutil().mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=42, source_component=191)

    def answer(kinds: tuple[str, ...], timeout_s: float = 2.0):
        deadline_s = time.monotonic() + timeout_s
        while time.monotonic() < deadline_s:
            message = station.recv_match(type=list(kinds), blocking=True, timeout=0.05)
            if message is not None and message.target_system == 42:  # not the recording station's
                return message
        return None

    try:
        with replaying(files, f"udpout:127.0.0.1:{port}") as (notices, outcome):
            assert station.recv_match(blocking=True, timeout=5) is not None  # the replay has begun
            station.mav.mission_request_list_send(VEHICLE, 1)  # before the log's download of it
            assert answer(("MISSION_COUNT",), timeout_s=0.2) is None
            wait_for("the replay's last frame", 10, lambda: lingering(notices))
            station.mav.mission_request_list_send(VEHICLE, 1)
            count = answer(("MISSION_COUNT",))
            station.mav.mission_request_send(VEHICLE, 1, 1)  # legacy: float degrees
            legacy = answer(("MISSION_ITEM",))
            station.mav.mission_request_int_send(VEHICLE, 1, len(route))  # out of range
            refusal = answer(("MISSION_ACK",))
            station.mav.mission_ack_send(VEHICLE, 1, 0)
            station.mav.mission_request_list_send(VEHICLE, 1, 1)  # her geofence: never downloaded
            station.mav.mission_request_list_send(9, 1)  # a vehicle not in the log
            assert answer(("MISSION_COUNT",), timeout_s=0.3) is None
    finally:
        station.close()
    assert (count.get_srcSystem(), count.get_srcComponent(), count.target_component) == (VEHICLE, 1, 191)
    assert count.count == len(route)
    assert legacy.seq == 1 and legacy.command == route[1].command
    assert legacy.x == pytest.approx(route[1].lat_deg, abs=1e-5) and legacy.y == pytest.approx(
        route[1].lon_deg, abs=1e-5
    )
    assert refusal.type == D.MAV_MISSION_INVALID_SEQUENCE
    told = [n for n in notices if n.startswith("no recorded")]
    assert told[0].startswith(f"no recorded mission for system {VEHICLE} yet: the first download of it in the log ends")
    assert f"no recorded geofence for system {VEHICLE}: the log holds no download of it" in told[1]
    assert "no recorded mission for system 9: the log holds no download of it" in told[2]
    assert len(told) == 3
    assert outcome["result"].unanswered == ("MISSION_REQUEST_LIST",)
