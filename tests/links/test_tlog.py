"""links.tlog: the writer's rotation and the reader, against pymavlink (which packs the frames, reads our files
and writes its own tlogs for us to read), and every kind of damaged file."""

from __future__ import annotations

import struct

import pytest

from links.mavlink_dialect import get_dialect, get_mavutil
from links.tlog import TlogError, TlogWriter, encode_record, read_tlog, session_stem

D = get_dialect()
START_US = 1_700_000_000_000_000
KEY = bytes(range(32))


def _packed(message, system_id: int, component_id: int = 1, signed: bool = False) -> bytes:
    sender = D.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
    if signed:
        sender.signing.secret_key = KEY
        sender.signing.sign_outgoing = True
        sender.signing.link_id = 1
        sender.signing.timestamp = 1
    return bytes(message.pack(sender))


def _v1_heartbeat(system_id: int) -> bytes:
    """A MAVLink 1 HEARTBEAT, framed by hand (pymavlink here speaks MAVLink 2), checked by pymavlink below."""
    payload = struct.pack("<IBBBBB", 0, 1, 3, 0, 4, 3)
    body = bytes([len(payload), 0, system_id, 1, 0]) + payload
    crc = D.x25crc(body)
    crc.accumulate(bytes([D.MAVLink_heartbeat_message.crc_extra]))
    return bytes([0xFE]) + body + struct.pack("<H", crc.crc)


def _frames() -> list[bytes]:
    """A mix as a link sees it: vehicles' telemetry, a signed frame, MAVLink 1, a long STATUSTEXT."""
    frames = []
    for i in range(40):
        system_id = 1 + i % 4
        frames.append(_packed(D.MAVLink_heartbeat_message(1, 3, 0, 0, 4, 3), system_id))
        frames.append(_packed(D.MAVLink_system_time_message(START_US + i * 10**5, i * 100), system_id))
        frames.append(
            _packed(
                D.MAVLink_global_position_int_message(i * 100, 10**7 + i, 2 * 10**7, 100_000, 50_000, 0, 0, 0, 9000),
                system_id,
            )
        )
    frames.append(_packed(D.MAVLink_statustext_message(6, b"captured by the mother".ljust(50, b"\0")), 250))
    frames.append(_packed(D.MAVLink_heartbeat_message(1, 3, 0, 0, 4, 3), 7, signed=True))
    frames.append(_v1_heartbeat(9))
    return frames


def _timestamps(count: int) -> list[int]:
    return [START_US + i * 50_000 for i in range(count)]  # 20 frames a second


def _parsed(frame: bytes):
    parser = D.MAVLink(None)
    parser.signing.secret_key = KEY  # checks the signed frame; unsigned ones are accepted as they are
    parser.signing.allow_unsigned_callback = lambda *_: True
    messages = parser.parse_buffer(bytearray(frame))
    assert messages and len(messages) == 1 and messages[0].get_type() != "BAD_DATA", messages
    return messages[0]


def test_the_test_frames_are_real_mavlink():
    kinds = [_parsed(frame).get_type() for frame in _frames()]
    assert kinds[-3:] == ["STATUSTEXT", "HEARTBEAT", "HEARTBEAT"]
    assert _frames()[-1][0] == 0xFE and _frames()[-2][2] & 0x01  # MAVLink 1; signed


def test_rotation_by_size_splits_between_records_and_reads_back_in_order(tmp_path):
    frames = _frames()
    times = _timestamps(len(frames))
    rotate_bytes = 1000
    writer = TlogWriter(tmp_path, "size", rotate_bytes=rotate_bytes, rotate_s=3600.0)
    # In batches of uneven sizes, as the recorder's thread hands them over.
    records = list(zip(times, frames, strict=True))
    for start in range(0, len(records), 7):
        assert writer.write(records[start : start + 7]) == len(records[start : start + 7])
    writer.close()
    sizes = [path.stat().st_size for path in writer.files]
    assert len(writer.files) >= sum(8 + len(f) for f in frames) / rotate_bytes
    assert all(size <= rotate_bytes for size in sizes)
    # Each file but the last is full: the next record would not have fitted.
    back = [record for path in writer.files for record in read_tlog(path)]
    assert [(r.timestamp_us, r.frame) for r in back] == records
    first_of_next = [next(iter(read_tlog(path))) for path in writer.files[1:]]
    for size, record in zip(sizes, first_of_next, strict=False):
        assert size + 8 + len(record.frame) > rotate_bytes
    assert [path.name for path in writer.files] == [f"size-{n:03d}.tlog" for n in range(1, len(writer.files) + 1)]


def test_rotation_by_age_starts_a_file_every_rotate_s_of_record_time(tmp_path):
    frames = _frames()[:100]
    times = _timestamps(len(frames))  # 5 s of records at 20 a second
    writer = TlogWriter(tmp_path, "age", rotate_bytes=10**9, rotate_s=2.0)
    writer.write(zip(times, frames, strict=True))
    writer.close()
    spans = []
    for path in writer.files:
        stamps = [r.timestamp_us for r in read_tlog(path)]
        spans.append((stamps[0] - START_US, stamps[-1] - START_US))
    assert spans == [(0, 1_950_000), (2_000_000, 3_950_000), (4_000_000, 4_950_000)]


def test_a_taken_file_name_is_skipped_never_overwritten(tmp_path):
    kept = tmp_path / "same-001.tlog"
    kept.write_bytes(b"another session's log")
    writer = TlogWriter(tmp_path, "same", rotate_bytes=10**6, rotate_s=3600.0)
    writer.write([(START_US, _frames()[0])])
    writer.close()
    assert kept.read_bytes() == b"another session's log"
    assert [p.name for p in writer.files] == ["same-002.tlog"]


def test_pymavlink_reads_our_file_with_our_timestamps(tmp_path):
    frames = _frames()
    times = _timestamps(len(frames))
    writer = TlogWriter(tmp_path, "peer", rotate_bytes=10**6, rotate_s=3600.0)
    writer.write(zip(times, frames, strict=True))
    writer.close()
    log = get_mavutil().mavlink_connection(str(writer.files[0]))
    seen = []
    while (message := log.recv_msg()) is not None:
        seen.append((round(message._timestamp * 1e6), bytes(message.get_msgbuf())))
    log.close()
    assert seen == list(zip(times, frames, strict=True))


def test_we_read_a_tlog_written_by_pymavlink(tmp_path):
    path = tmp_path / "pymavlink.tlog"
    frames = _frames()[:30]
    with path.open("wb") as out:  # what mavutil.mavfile.setup_logfile writes: '>Q' microseconds, then the frame
        for timestamp_us, frame in zip(_timestamps(len(frames)), frames, strict=True):
            out.write(struct.pack(">Q", timestamp_us) + _parsed(frame).get_msgbuf())
    records = list(read_tlog(path))
    assert [r.frame for r in records] == frames
    assert [r.message_id for r in records[:3]] == [0, 2, 33]  # HEARTBEAT, SYSTEM_TIME, GLOBAL_POSITION_INT
    assert [r.source_system for r in records[:6:3]] == [1, 2]
    assert records[1].offset == 8 + len(frames[0])


def test_session_file_names_hold_the_utc_start_the_link_index_and_its_url():
    assert session_stem(1_700_000_000.9, 2, "udpout:127.0.0.1:14550") == "20231114T221320Z-link2-udpout_127.0.0.1_14550"
    assert session_stem(0, 0, "/dev/ttyUSB0,57600") == "19700101T000000Z-link0-dev_ttyUSB0_57600"


# -- damaged files: each refused with the file and the byte offset ------------------------------------------


def _good_file(tmp_path, count: int = 5):
    frames = _frames()[:count]
    data = b"".join(encode_record(t, f) for t, f in zip(_timestamps(count), frames, strict=True))
    return data, [8 + len(f) for f in frames]


def _error_of(path) -> str:
    with pytest.raises(TlogError) as caught:
        list(read_tlog(path))
    return str(caught.value)


def test_a_missing_file_is_named(tmp_path):
    message = _error_of(tmp_path / "nowhere.tlog")
    assert "nowhere.tlog" in message and "No such file" in message


def test_a_truncated_last_record_names_its_offset(tmp_path):
    data, lengths = _good_file(tmp_path)
    for cut in (3, 8 + 5, lengths[-1] - 1):  # inside the timestamp, the header, the payload
        path = tmp_path / f"cut{cut}.tlog"
        path.write_bytes(data[: sum(lengths[:-1]) + cut])
        message = _error_of(path)
        assert str(path) in message and f"truncated record at byte {sum(lengths[:-1])}" in message, message
    # The whole records before the cut are still read, one by one.
    records = []
    with pytest.raises(TlogError):
        for record in read_tlog(path):
            records.append(record)
    assert len(records) == len(lengths) - 1


def test_garbage_raw_mavlink_and_a_bad_crc_are_refused_at_their_byte(tmp_path):
    garbage = tmp_path / "garbage.tlog"
    garbage.write_bytes(bytes(range(7, 200)))
    assert f"{garbage}: no MAVLink frame at byte 8 (found 0x0f" in _error_of(garbage)

    raw = tmp_path / "raw.tlog"  # frames without timestamps: the first 8 bytes are read as one
    raw.write_bytes(b"".join(_frames()[:4]))
    assert f"{raw}: no MAVLink frame at byte 8" in _error_of(raw) and "raw MAVLink without timestamps" in _error_of(raw)

    data, lengths = _good_file(tmp_path)
    damaged = bytearray(data)
    damaged[lengths[0] + lengths[1] + 8 + 12] ^= 0xFF  # a payload byte of the third frame
    bad_crc = tmp_path / "bad_crc.tlog"
    bad_crc.write_bytes(bytes(damaged))
    assert f"{bad_crc}: bad CRC in the frame at byte {lengths[0] + lengths[1] + 8} (message id 33)" in _error_of(
        bad_crc
    )

    stamp = bytearray(data)
    stamp[lengths[0] : lengths[0] + 8] = struct.pack(">Q", 12345)
    bad_time = tmp_path / "bad_time.tlog"
    bad_time.write_bytes(bytes(stamp))
    assert f"implausible timestamp at byte {lengths[0]}" in _error_of(bad_time)


def test_an_empty_file_holds_no_records(tmp_path):
    empty = tmp_path / "empty.tlog"
    empty.write_bytes(b"")
    assert list(read_tlog(empty)) == []
