"""`recovery replay`: what reaches a pymavlink ground station (the vehicles' frames byte for byte, at the
recorded pace divided by --speedup, never the recording ground station's own), what it says when asked for a
mission it holds no download of, an upload or a command, how Ctrl-C ends it, and its one-line errors for missing,
damaged or empty logs. Answered downloads: tests/links/test_tlog_replay_missions.py."""

from __future__ import annotations

import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from gcs.cli import main
from links.mavlink_dialect import get_dialect, get_mavutil
from links.tlog import TlogWriter, read_tlog
from links.tlog_replay import ReplayError, replay_tlogs
from tests.gcs.service_helpers import free_udp_port

D = get_dialect()
START_US = 1_700_000_000_000_000
FRAME_INTERVAL_US = 20_000  # 50 frames a second of recording
GCS_SYSTEM, GCS_COMPONENT = 255, 190
ROOT = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.timeout(60)


def _pack(message, system_id: int, component_id: int = 1) -> bytes:
    return bytes(message.pack(D.MAVLink(None, srcSystem=system_id, srcComponent=component_id)))


def _flight(tmp_path, seconds: float = 1.0, rotate_bytes: int = 10**6) -> tuple[list, list[bytes]]:
    """A recorded flight: three UAVs' telemetry, and the ground station's HEARTBEAT and a mission upload among
    it. Returns (the files, the vehicles' frames in order)."""
    records, vehicle_frames = [], []
    count = round(seconds * 1e6 / FRAME_INTERVAL_US) + 1
    for i in range(count):
        system_id = 1 + i % 3
        if i % 10 == 5:
            frame = _pack(D.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3), GCS_SYSTEM, GCS_COMPONENT)  # MAV_TYPE_GCS
        elif i % 10 == 7:
            frame = _pack(D.MAVLink_mission_count_message(system_id, 1, 12, 0), GCS_SYSTEM, GCS_COMPONENT)
        else:
            message = (
                D.MAVLink_heartbeat_message(1, 3, 0, 0, 4, 3)
                if i % 2
                else D.MAVLink_global_position_int_message(i * 20, 10**7 + i, 10**7, 10**5, 10**5, 0, 0, 0, 9000)
            )
            frame = _pack(message, system_id)
            vehicle_frames.append(frame)
        records.append((START_US + i * FRAME_INTERVAL_US, frame))
    writer = TlogWriter(tmp_path, "flight", rotate_bytes=rotate_bytes, rotate_s=3600.0)
    writer.write(records)
    writer.close()
    return writer.files, vehicle_frames


class _GroundStation:
    """A pymavlink-parsed udpin socket, collecting every frame that arrives, with its arrival time."""

    def __init__(self, port: int):
        self.socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.socket.bind(("127.0.0.1", port))
        self.socket.settimeout(0.05)
        self.frames: list[tuple[float, bytes]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        parser = D.MAVLink(None)
        while not self._stop.is_set():
            try:
                data = self.socket.recv(65535)
            except TimeoutError:
                continue
            for message in parser.parse_buffer(bytearray(data)) or []:
                assert message.get_type() != "BAD_DATA"
                self.frames.append((time.monotonic(), bytes(message.get_msgbuf())))

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc_info):
        self._stop.set()
        self._thread.join(2)
        self.socket.close()


def test_the_vehicles_frames_arrive_byte_for_byte_at_the_recorded_pace_without_the_ground_stations(tmp_path, capsys):
    files, vehicle_frames = _flight(tmp_path, seconds=1.0, rotate_bytes=1500)
    assert len(files) > 1  # a rotated log, played as one stream
    port = free_udp_port()
    with _GroundStation(port) as station:
        started_s = time.monotonic()
        code = main(["replay", *map(str, files), "--mavlink", f"udpout:127.0.0.1:{port}", "--speedup", "2"])
        wall_s = time.monotonic() - started_s
        time.sleep(0.1)
    err = capsys.readouterr().err
    assert code == 0, err
    assert [frame for _, frame in station.frames] == vehicle_frames
    # One recorded second at 2x: half a second from the first frame to the last, never less.
    arrived_s = station.frames[-1][0] - station.frames[0][0]
    assert 0.5 * 0.98 - FRAME_INTERVAL_US / 1e6 <= arrived_s < 0.5 + 1.0, arrived_s
    assert wall_s < 5.0
    skipped = 51 - len(vehicle_frames)
    assert f"replayed {len(vehicle_frames)} frames" in err
    assert f"{skipped} of ground stations (255/190) not re-sent" in err


def test_over_udpin_the_replay_waits_for_its_ground_station_and_answers_no_upload_command_or_unrecorded_mission(
    tmp_path,
):
    files, vehicle_frames = _flight(tmp_path, seconds=0.6)
    replay_port = free_udp_port()
    notices: list[str] = []
    outcome: dict = {}

    def replay() -> None:
        outcome["result"] = replay_tlogs(
            files, f"udpin:127.0.0.1:{replay_port}", speedup=1.0, peer_timeout_s=10, on_notice=notices.append
        )

    thread = threading.Thread(target=replay, daemon=True)
    thread.start()
    station = get_mavutil().mavlink_connection(
        f"udpout:127.0.0.1:{replay_port}", source_system=GCS_SYSTEM, source_component=GCS_COMPONENT
    )
    received = []
    try:
        time.sleep(0.3)  # the replay is waiting: nothing is sent before a ground station is heard
        assert notices[0].startswith("31 frames over 0.6 s in 1 file(s); sending to udpin:")
        assert "waiting up to 10 s for a ground station" in notices[1]
        station.mav.heartbeat_send(6, 8, 0, 0, 4)
        station.mav.mission_request_list_send(2, 1)  # the log holds no download of system 2's mission
        station.mav.mission_request_list_send(2, 1)  # asked again: told once
        station.mav.mission_count_send(3, 1, 4, 0)  # an upload
        station.mav.command_long_send(1, 1, D.MAV_CMD_DO_SET_MODE, 0, 1, 10, 0, 0, 0, 0, 0)
        deadline = time.monotonic() + 10
        while thread.is_alive() and time.monotonic() < deadline:
            message = station.recv_match(blocking=True, timeout=0.1)
            if message is not None:
                received.append(bytes(message.get_msgbuf()))
        while (message := station.recv_match(blocking=False)) is not None:
            received.append(bytes(message.get_msgbuf()))
    finally:
        station.close()
    thread.join(2)
    assert received == vehicle_frames  # and nothing else: no answer
    result = outcome["result"]
    assert result.frames_sent == len(vehicle_frames) and result.answers_sent == 0
    assert sorted(result.unanswered) == ["COMMAND_LONG", "MISSION_COUNT", "MISSION_REQUEST_LIST"]
    (no_mission,) = [n for n in notices if "no recorded mission" in n]
    assert no_mission.startswith("no recorded mission for system 2: the log holds no download of it")
    upload, command = [n for n in notices if "cannot answer" in n]
    assert upload.startswith("replay cannot answer MISSION_COUNT from system 255 to system 3: a recorded flight ")
    assert command.startswith("replay cannot answer COMMAND_LONG from system 255 to system 1")
    assert "takes no mission uploads, commands or parameter requests (it answers mission downloads only)" in command


def test_no_ground_station_in_time_is_a_clear_error(tmp_path):
    files, _ = _flight(tmp_path, seconds=0.1)
    with pytest.raises(ReplayError, match="no ground station reached udpin:127.0.0.1:.* within 0.3 s"):
        replay_tlogs(files, f"udpin:127.0.0.1:{free_udp_port()}", peer_timeout_s=0.3)


def _replay_error(capsys, *argv: str) -> str:
    code = main(["replay", *argv])
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("recovery: error: "), err
    return lines[0]


def test_missing_truncated_garbage_and_empty_logs_are_one_line_errors_naming_file_and_byte(tmp_path, capsys):
    url = f"udpout:127.0.0.1:{free_udp_port()}"
    missing = tmp_path / "missing.tlog"
    assert "missing.tlog" in _replay_error(capsys, str(missing), "--mavlink", url)

    (good,), _ = _flight(tmp_path, seconds=0.1)
    data = good.read_bytes()
    offsets = [record.offset for record in read_tlog(good)]
    truncated = tmp_path / "truncated.tlog"
    truncated.write_bytes(data[:-4])
    line = _replay_error(capsys, str(truncated), "--mavlink", url)
    assert f"{truncated}: truncated record at byte {offsets[-1]}: its frame needs" in line

    garbage = tmp_path / "garbage.tlog"
    garbage.write_bytes(data[: offsets[1]] + b"\x00\x17\x42" + data[offsets[1] :])  # stray bytes between records
    line = _replay_error(capsys, str(garbage), "--mavlink", url)
    assert f"{garbage}: no MAVLink frame at byte {offsets[1] + 8}" in line

    empty = tmp_path / "empty.tlog"
    empty.write_bytes(b"")
    assert f"the telemetry log {empty} holds no records" in _replay_error(capsys, str(empty), "--mavlink", url)


def test_nothing_is_sent_from_a_log_damaged_anywhere(tmp_path, capsys):
    files, _ = _flight(tmp_path, seconds=0.4)
    damaged = files[0].read_bytes()[:-1]
    files[0].write_bytes(damaged)
    port = free_udp_port()
    with _GroundStation(port) as station:
        line = _replay_error(capsys, str(files[0]), "--mavlink", f"udpout:127.0.0.1:{port}")
        time.sleep(0.2)
    assert "truncated record" in line
    assert station.frames == []


def test_a_url_that_is_no_link_is_refused_and_a_file_there_is_left_alone(tmp_path, capsys):
    (good,), _ = _flight(tmp_path, seconds=0.1)
    other = tmp_path / "other.tlog"
    other.write_bytes(good.read_bytes())
    line = _replay_error(capsys, str(good), "--mavlink", str(other))
    assert f"{str(other)!r} is not a MAVLink URL: give udpout:HOST:PORT" in line
    assert other.read_bytes() == good.read_bytes()


def test_a_speedup_that_is_not_positive_is_refused(tmp_path, capsys):
    (good,), _ = _flight(tmp_path, seconds=0.1)
    with pytest.raises(SystemExit) as caught:
        main(["replay", str(good), "--mavlink", "udpout:127.0.0.1:9", "--speedup", "0"])
    assert caught.value.code == 2
    assert "must be positive" in capsys.readouterr().err


def test_a_stop_event_ends_the_replay_early(tmp_path):
    files, vehicle_frames = _flight(tmp_path, seconds=3.0)
    stop = threading.Event()
    threading.Timer(0.3, stop.set).start()
    result = replay_tlogs(files, f"udpout:127.0.0.1:{free_udp_port()}", stop=stop)
    assert result.stopped and 0 < result.frames_sent < len(vehicle_frames) and result.wall_s < 1.0


def test_the_files_of_two_sessions_are_replayed_with_a_warning_about_the_silence_between(tmp_path):
    (tmp_path / "a").mkdir()
    first, _ = _flight(tmp_path / "a", seconds=0.2)  # a session, then another an hour later
    later = TlogWriter(tmp_path, "later", rotate_bytes=10**6, rotate_s=3600.0)
    later.write([(START_US + 3_600_000_000, _pack(D.MAVLink_heartbeat_message(1, 3, 0, 0, 4, 3), 1))])
    later.close()
    notices: list[str] = []
    stop = threading.Event()
    threading.Timer(0.5, stop.set).start()
    result = replay_tlogs(
        [*first, *later.files], f"udpout:127.0.0.1:{free_udp_port()}", stop=stop, on_notice=notices.append
    )
    assert result.stopped and result.summary.longest_gap_s == pytest.approx(3599.8)
    assert any("the log falls silent for 3600 s at one point" in notice for notice in notices), notices


def test_a_linger_that_is_negative_is_refused(tmp_path, capsys):
    (good,), _ = _flight(tmp_path, seconds=0.1)
    with pytest.raises(SystemExit) as caught:
        main(["replay", str(good), "--mavlink", "udpout:127.0.0.1:9", "--linger-s", "-1"])
    assert caught.value.code == 2
    assert "must be between 0 and 86400 seconds" in capsys.readouterr().err


def test_ctrl_c_stops_a_replay_with_its_summary_and_the_interrupted_exit(tmp_path):
    files, vehicle_frames = _flight(tmp_path, seconds=5.0)
    replay = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "gcs.cli",
            "replay",
            *map(str, files),
            "--mavlink",
            f"udpout:127.0.0.1:{free_udp_port()}",
        ],
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    try:
        first = replay.stderr.readline()  # the replay has begun
        assert "frames over 5.0 s" in first, first
        time.sleep(0.3)
        replay.send_signal(signal.SIGINT)
        code = replay.wait(timeout=10)
        rest = replay.stderr.read()
    finally:
        if replay.poll() is None:
            replay.kill()
            replay.wait(5)
    assert code == 130, rest
    (stopped,) = [line for line in rest.splitlines() if "stopped after" in line]
    sent = int(stopped.split("stopped after ")[1].split()[0])
    assert 0 < sent < len(vehicle_frames)
    assert rest.strip().endswith("recovery: interrupted")
