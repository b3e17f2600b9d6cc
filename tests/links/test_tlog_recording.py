"""A MavlinkConnection with tlog_dir records its links: what a pymavlink peer sent (including frames the
connection then drops, not those the parser refuses) and what the connection sent, readable by pymavlink's
mavlogdump.py; on disk within a second; and a directory that cannot be written stops the log, not the link."""

from __future__ import annotations

import errno
import json
import logging
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pytest

from links.connection import ConnectionSettings, MavlinkConnection
from links.mavlink_dialect import get_dialect, get_mavutil
from links.tlog import read_tlog

D = get_dialect()
MAVLOGDUMP = Path(sys.executable).parent / "mavlogdump.py"
VEHICLE, FOREIGN, GCS = 3, 77, 255

pytestmark = pytest.mark.timeout(60)


def _wait_for(what: str, timeout_s: float, check) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if check():
            return
        time.sleep(0.02)
    pytest.fail(f"timed out after {timeout_s} s waiting for {what}")


class _Vehicle:
    """A pymavlink udpout peer that sends known frames and remembers them."""

    def __init__(self, port: int):
        self.link = get_mavutil().mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=VEHICLE)
        self.sent: list[bytes] = []

    def send(self, message, system_id: int = VEHICLE) -> None:
        sender = D.MAVLink(None, srcSystem=system_id, srcComponent=1)
        frame = bytes(message.pack(sender))
        self.link.write(frame)
        self.sent.append(frame)

    def send_raw(self, data: bytes) -> None:
        self.link.write(data)

    def fly(self, seconds: int) -> None:
        for second in range(seconds):
            self.send(D.MAVLink_heartbeat_message(1, 3, 0, 0, 4, 3))
            self.send(D.MAVLink_system_time_message(1_700_000_000_000_000 + second * 10**6, second * 1000))
            self.send(D.MAVLink_global_position_int_message(second * 1000, 10**7, 10**7, 10**5, 10**5, 0, 0, 0, 9000))
            time.sleep(0.005)

    def close(self) -> None:
        self.link.close()


def _connection(tmp_path, **settings) -> MavlinkConnection:
    return MavlinkConnection(
        ConnectionSettings(("udpin:127.0.0.1:0",), tlog_dir=str(tmp_path / "tlogs"), heartbeat_period_s=0.1, **settings)
    )


def _mavlogdump(path: Path, *options: str) -> list[dict]:
    done = subprocess.run(
        [sys.executable, str(MAVLOGDUMP), "--format", "json", *options, str(path)],
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert done.returncode == 0, done.stderr
    return [json.loads(line) for line in done.stdout.splitlines() if line.startswith("{")]


def test_every_frame_received_and_sent_is_in_the_log_and_mavlogdump_reads_it(tmp_path):
    with _connection(tmp_path, allowed_system_ids={VEHICLE}) as connection:
        port = connection.local_addresses()[0][1]
        vehicle = _Vehicle(port)
        try:
            vehicle.fly(20)
            # Dropped by the connection (a system id not allowed), yet received: in the log.
            vehicle.send(D.MAVLink_heartbeat_message(1, 3, 0, 0, 4, 3), system_id=FOREIGN)
            # Refused by the parser (bad CRC): counted, not logged.
            bad = bytearray(vehicle.sent[0])
            bad[-1] ^= 0xFF
            vehicle.send_raw(bytes(bad))
            expected = len(vehicle.sent)
            _wait_for("every frame", 10, lambda: connection.statistics()[0].messages >= expected)
            _wait_for("the bad frame counted", 5, lambda: connection.statistics()[0].bad_data >= 1)
            # Our HEARTBEATs go to the vehicle's address once it is a peer: some of them are in the log too.
            time.sleep(0.3)
        finally:
            vehicle.close()
    status = connection.tlog_status()
    assert status is not None and status.error is None and not status.recording
    (path,) = [Path(name) for name in status.files]
    assert path.parent == tmp_path / "tlogs" and path.name.endswith("-link0-udpin_127.0.0.1_0-001.tlog")
    records = list(read_tlog(path))
    received = [r.frame for r in records if r.source_system != GCS]
    ours = [r for r in records if r.source_system == GCS]
    assert received == vehicle.sent
    assert ours and {r.message_id for r in ours} == {0}  # HEARTBEAT
    assert status.frames_written == len(records) and status.frames_dropped == 0
    assert [r.timestamp_us for r in records] == sorted(r.timestamp_us for r in records)

    # pymavlink's own log dumper, a real reader of the format: the same messages, types and timestamps.
    dumped = _mavlogdump(path)
    assert [d["meta"]["timestamp"] for d in dumped] == pytest.approx([r.time_s for r in records], abs=1e-6)
    from_vehicle = Counter(d["meta"]["type"] for d in _mavlogdump(path, "--source-system", str(VEHICLE)))
    assert from_vehicle == {"HEARTBEAT": 20, "SYSTEM_TIME": 20, "GLOBAL_POSITION_INT": 20}
    assert Counter(d["meta"]["type"] for d in _mavlogdump(path, "--source-system", str(FOREIGN))) == {"HEARTBEAT": 1}
    assert len(_mavlogdump(path, "--source-system", str(GCS))) == len(ours)


def test_frames_are_on_disk_within_a_second_while_the_link_runs(tmp_path):
    with _connection(tmp_path) as connection:
        vehicle = _Vehicle(connection.local_addresses()[0][1])
        try:
            vehicle.fly(5)
            sent_s = time.monotonic()
            wanted = set(vehicle.sent)

            def on_disk() -> bool:
                status = connection.tlog_status()
                if not status.files:
                    return False
                # Read as another process would after a crash: whole records only, the file still open.
                return wanted <= {r.frame for r in read_tlog(status.files[0])}

            _wait_for("the frames in the file", 1.0, on_disk)
            print(f"\non disk {time.monotonic() - sent_s:.2f} s after they were sent")
            assert connection.tlog_status().recording
        finally:
            vehicle.close()


def test_a_directory_that_cannot_be_made_stops_the_log_not_the_link(tmp_path, caplog):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a directory")
    settings = ConnectionSettings(("udpin:127.0.0.1:0",), tlog_dir=str(blocker / "tlogs"))
    with caplog.at_level(logging.ERROR, logger="links.tlog"), MavlinkConnection(settings) as connection:
        vehicle = _Vehicle(connection.local_addresses()[0][1])
        try:
            vehicle.fly(3)
            assert VEHICLE in connection.wait_for_vehicles([VEHICLE], 5.0)
            _wait_for("every frame", 5, lambda: connection.statistics()[0].messages >= len(vehicle.sent))
        finally:
            vehicle.close()
        status = connection.tlog_status()
    assert not status.recording and status.files == ()
    assert f"cannot create the telemetry log directory {blocker / 'tlogs'}" in status.error
    assert "the links carry on" in status.error
    assert [r.getMessage() for r in caplog.records] == [status.error]  # logged once


def test_a_full_disk_stops_the_log_once_and_the_link_flies_on(tmp_path, caplog, monkeypatch):
    real_write = __import__("os").write
    disk = {"full": False, "partial": False}

    def write_until_full(fd, data):
        # What os.write does on a full disk: a short write first, then ENOSPC.
        if disk["full"]:
            if not disk["partial"]:
                disk["partial"] = True
                return real_write(fd, bytes(data[:5]))
            raise OSError(errno.ENOSPC, "No space left on device")
        return real_write(fd, data)

    monkeypatch.setattr("links.tlog.os.write", write_until_full)
    with caplog.at_level(logging.ERROR, logger="links.tlog"), _connection(tmp_path) as connection:
        vehicle = _Vehicle(connection.local_addresses()[0][1])
        try:
            vehicle.fly(3)
            _wait_for("the first frames written", 5, lambda: connection.tlog_status().frames_written >= 9)
            disk["full"] = True
            vehicle.fly(10)
            _wait_for("the log to fail", 5, lambda: connection.tlog_status().error is not None)
            before = connection.statistics()[0].messages
            vehicle.fly(5)
            _wait_for("the link to go on", 5, lambda: connection.statistics()[0].messages >= before + 15)
        finally:
            vehicle.close()
        status = connection.tlog_status()
    assert "No space left on device" in status.error and status.files[0] in status.error
    assert not status.recording and status.frames_dropped > 0
    assert len(caplog.records) == 1
    # What reached the disk before it filled is whole records, readable (the short write was cut back).
    assert disk["partial"]
    assert len(list(read_tlog(status.files[0]))) == status.frames_written >= 9


def test_without_tlog_dir_nothing_is_recorded():
    with MavlinkConnection(ConnectionSettings(("udpin:127.0.0.1:0",))) as connection:
        assert connection.tlog_status() is None
