"""Telemetry logs (.tlog): every MAVLink frame of a link, timestamped, in the format pymavlink, MAVProxy and
QGroundControl read and write.

The format: records back to back, each an 8-byte big-endian count of microseconds since the Unix epoch (UTC,
the ground's wall clock when the frame was received or sent), then the frame exactly as on the wire (MAVLink 1
or 2, its signature included). There is no file header, so a file cut anywhere between two records is still a
valid log.

Three parts:
- `TlogWriter`: one link's log, in files rotated by size and by age. Used on one thread only.
- `TlogRecorder`: the writers of a connection's links and the thread that writes for them. Link threads hand it
  frames without ever touching the disk: a slow, full or unwritable disk never stalls a link. The first write
  error stops recording (logged once, kept in `status()`); the links carry on.
- `read_tlog`: a file's records as `TlogRecord` values, each frame's framing and CRC checked, any damage
  reported as `TlogError` naming the file and the byte offset.

Crash loss: frames wait at most `_DRAIN_PERIOD_S` in memory before they are written (a process crash loses that
much); files are fsynced every `_SYNC_PERIOD_S` (a power loss or kernel crash loses up to that).
"""

from __future__ import annotations

import contextlib
import logging
import os
import re
import struct
import threading
import time
from collections import deque
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from links.errors import LinksError
from links.mavlink_dialect import get_dialect

log = logging.getLogger(__name__)

DEFAULT_TLOG_ROTATE_BYTES = 64 * 2**20
DEFAULT_TLOG_ROTATE_S = 3600.0
TLOG_SUFFIX = ".tlog"
_TIMESTAMP = struct.Struct(">Q")
_MAGIC_V1, _MAGIC_V2 = 0xFE, 0xFD
_HEADER_V1, _HEADER_V2 = 6, 10  # bytes from the magic to the payload
_CRC_BYTES, _SIGNATURE_BYTES = 2, 13
_MAVLINK_IFLAG_SIGNED = 0x01
# Timestamps outside 2000..2100 UTC are no tlog's: raw MAVLink without timestamps, a dataflash .bin, garbage.
_PLAUSIBLE_US = (946_684_800 * 10**6, 4_102_444_800 * 10**6)
_DRAIN_PERIOD_S = 0.2
_SYNC_PERIOD_S = 1.0
# Frames waiting for the writer thread, per link, beyond which new ones are dropped (and counted): about 16 MB
# of memory, minutes of a busy link, only reached when the disk stalls.
_MAX_PENDING_FRAMES = 100_000
_READ_CHUNK_BYTES = 1 << 16
# The longest record: timestamp, MAVLink 2 header, 255 payload bytes, CRC, signature.
_MAX_RECORD_BYTES = 8 + 10 + 255 + 2 + 13


class TlogError(LinksError, ValueError):
    """A tlog file cannot be read, or is not a tlog from some byte on (the message names the file and offset)."""


@dataclass(frozen=True, slots=True)
class TlogRecord:
    """One record of a tlog: when (UTC microseconds), the frame as on the wire, and where it starts in its file."""

    timestamp_us: int
    frame: bytes
    offset: int  # byte offset of the record (its timestamp) in the file

    @property
    def time_s(self) -> float:
        return self.timestamp_us / 1e6

    @property
    def source_system(self) -> int:
        return self.frame[5] if self.frame[0] == _MAGIC_V2 else self.frame[3]

    @property
    def source_component(self) -> int:
        return self.frame[6] if self.frame[0] == _MAGIC_V2 else self.frame[4]

    @property
    def sequence(self) -> int:
        """The frame's MAVLink sequence number (0..255, counted per sender)."""
        return self.frame[4] if self.frame[0] == _MAGIC_V2 else self.frame[2]

    @property
    def message_id(self) -> int:
        if self.frame[0] == _MAGIC_V2:
            return int.from_bytes(self.frame[7:10], "little")
        return self.frame[5]


@dataclass(frozen=True, slots=True)
class TlogStatus:
    """What a connection's recorder has done: where, whether it still records, why not, which files."""

    directory: str
    recording: bool
    error: str | None  # why recording stopped; None while it records (or after a clean close)
    files: tuple[str, ...]  # every file written this session, oldest first
    frames_written: int
    frames_dropped: int  # handed over while the writer was stalled or after it failed


def encode_record(timestamp_us: int, frame: bytes) -> bytes:
    """One tlog record: the 8-byte big-endian UTC microseconds, then the frame."""
    return _TIMESTAMP.pack(timestamp_us) + frame


def file_label(url: str) -> str:
    """A link's URL as part of a file name: `udpout:127.0.0.1:14550` -> `udpout_127.0.0.1_14550`."""
    return re.sub(r"[^A-Za-z0-9.-]+", "_", url).strip("_") or "link"


def session_stem(session_start_utc_s: float, link_index: int, url: str) -> str:
    """`20250102T030405Z-link0-udpout_127.0.0.1_14550`: the session's start (UTC), the link's index and URL."""
    start = datetime.fromtimestamp(session_start_utc_s, tz=UTC).strftime("%Y%m%dT%H%M%SZ")
    return f"{start}-link{link_index}-{file_label(url)}"


class TlogWriter:
    """One link's tlog: files `<stem>-001.tlog`, `<stem>-002.tlog`, ... in `directory`, a new one when the
    current one would grow past `rotate_bytes` or holds frames from longer than `rotate_s` ago. Not thread-safe:
    one thread writes (`TlogRecorder`'s). OSError from any call is the caller's to handle.

    Parameters
    ----------
    directory : pathlib.Path
        Where the files go; it must exist.
    stem : str
        The files' common name (see `session_stem`); a part whose name is taken is skipped, never overwritten.
    rotate_bytes : int
        Largest file size; a record larger than that still gets a file of its own.
    rotate_s : float
        Longest span of record timestamps in one file, in seconds.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> folder = Path(tempfile.mkdtemp())
    >>> frame = bytes.fromhex("fd09000000ffbe0000000000000006080004033d48")  # a HEARTBEAT, 29 bytes as a record
    >>> by_size = TlogWriter(folder, "by-size", rotate_bytes=100, rotate_s=3600.0)
    >>> by_age = TlogWriter(folder, "by-age", rotate_bytes=10**6, rotate_s=2.0)
    >>> for writer in (by_size, by_age):
    ...     for second in range(6):
    ...         _ = writer.write([(1_700_000_000_000_000 + second * 10**6, frame)])
    ...     writer.close()
    >>> [path.name for path in by_size.files]  # three records of 29 bytes to a file of at most 100
    ['by-size-001.tlog', 'by-size-002.tlog']
    >>> [path.stat().st_size // 29 for path in by_age.files]  # a record 2 s after a file's first starts a new one
    [2, 2, 2]
    """

    def __init__(self, directory: Path, stem: str, rotate_bytes: int, rotate_s: float):
        if rotate_bytes < 1 or not rotate_s > 0:
            raise TlogError(f"rotate_bytes and rotate_s must be positive, got {rotate_bytes} and {rotate_s}")
        self.directory = directory
        self.stem = stem
        self.rotate_bytes = rotate_bytes
        self.rotate_s = rotate_s
        self.files: list[Path] = []
        self.records_written = 0  # whole records on disk (or in the OS's cache), all files together
        self._part = 0
        self._fd: int | None = None
        self._size = 0
        self._first_us = 0

    @property
    def current(self) -> Path | None:
        return self.files[-1] if self._fd is not None else None

    def write(self, records: Iterable[tuple[int, bytes]]) -> int:
        """Append (timestamp_us, frame) records, rotating as needed; returns how many were written. After an
        OSError, `records_written` says how many of them reached the file: a file never ends in half a record."""
        pending = bytearray()
        count = written = 0
        for timestamp_us, frame in records:
            record = encode_record(timestamp_us, frame)
            if self._fd is None or self._is_due(timestamp_us, len(pending) + len(record)):
                self._write_all(pending, count)
                written += count
                pending.clear()
                count = 0
                self._open_next(timestamp_us)
            pending += record
            count += 1
        self._write_all(pending, count)
        return written + count

    def sync(self) -> None:
        """Force what was written to the disk (fsync)."""
        if self._fd is not None:
            os.fsync(self._fd)

    def close(self) -> None:
        if self._fd is not None:
            fd, self._fd = self._fd, None
            try:
                os.fsync(fd)
            finally:
                os.close(fd)

    def _is_due(self, timestamp_us: int, pending_bytes: int) -> bool:
        if self._size == 0 and pending_bytes == 0:
            return False  # an empty file takes any record, even one larger than rotate_bytes
        too_big = self._size + pending_bytes > self.rotate_bytes
        too_old = timestamp_us - self._first_us >= self.rotate_s * 1e6
        return too_big or too_old

    def _open_next(self, first_us: int) -> None:
        self.close()
        while True:
            self._part += 1
            path = self.directory / f"{self.stem}-{self._part:03d}{TLOG_SUFFIX}"
            try:
                # O_EXCL: a file left by another session of the same second is never overwritten.
                self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
            except FileExistsError:
                continue
            break
        self.files.append(path)
        self._size = 0
        self._first_us = first_us

    def _write_all(self, data: bytes | bytearray, records: int) -> None:
        if not data:
            return
        assert self._fd is not None
        whole_size = self._size
        view = memoryview(data)
        try:
            while view:
                count = os.write(self._fd, view)
                self._size += count
                view = view[count:]
        except OSError:
            if self._size != whole_size:  # cut back to the last whole record: the file stays readable
                with contextlib.suppress(OSError):
                    os.ftruncate(self._fd, whole_size)
                    self._size = whole_size
            raise
        self.records_written += records


class TlogRecorder:
    """The tlogs of a connection's links, one `TlogWriter` each, written by one thread of its own.

    `record` is for the link threads: it timestamps the frame and queues it, nothing more. The writer thread
    writes what is queued every 0.2 s and fsyncs every second. The first OSError (a full disk, a directory that
    cannot be created or written) is logged once as an error and stops all recording; `record` then does nothing
    and `status()` says why.

    Parameters
    ----------
    directory : str
        Where the files go; created if missing.
    urls : sequence of str
        The links' URLs, by link index (they name the files).
    rotate_bytes, rotate_s : int, float
        Rotation (see `TlogWriter`).

    Examples
    --------
    >>> import tempfile
    >>> recorder = TlogRecorder(tempfile.mkdtemp(), ["udpin:127.0.0.1:14550"]).start()
    >>> recorder.record(0, bytes.fromhex("fd09000000ffbe0000000000000006080004033d48"))
    >>> recorder.close()
    >>> status = recorder.status()
    >>> status.frames_written, status.error, status.files[0].endswith("-link0-udpin_127.0.0.1_14550-001.tlog")
    (1, None, True)
    """

    def __init__(
        self,
        directory: str,
        urls: Sequence[str],
        rotate_bytes: int = DEFAULT_TLOG_ROTATE_BYTES,
        rotate_s: float = DEFAULT_TLOG_ROTATE_S,
    ):
        self.directory = directory
        session_start_utc_s = time.time()
        self._writers = [
            TlogWriter(Path(directory), session_stem(session_start_utc_s, index, url), rotate_bytes, rotate_s)
            for index, url in enumerate(urls)
        ]
        self._pending: list[deque[tuple[int, bytes]]] = [deque() for _ in urls]
        # Taking the timestamp and queueing under one lock keeps each queue in time order across threads.
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._error: str | None = None
        self._written = 0
        self._dropped = 0

    def start(self) -> TlogRecorder:
        try:
            Path(self.directory).mkdir(parents=True, exist_ok=True)
        except OSError as error:
            self._fail(f"cannot create the telemetry log directory {self.directory}: {error}")
            return self
        self._thread = threading.Thread(target=self._write_loop, name="tlog-writer", daemon=True)
        self._thread.start()
        return self

    def record(self, link_index: int, frame: bytes | bytearray) -> None:
        """Queue a frame of link `link_index`, timestamped now. Cheap and never blocks on the disk."""
        if self._stop.is_set():
            return
        with self._lock:
            if self._error is not None:
                return
            pending = self._pending[link_index]
            if len(pending) >= _MAX_PENDING_FRAMES:
                self._dropped += 1
                return
            pending.append((time.time_ns() // 1000, bytes(frame)))

    def close(self) -> None:
        """Write what is queued, fsync and close the files. Safe to call twice."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=10.0)

    def status(self) -> TlogStatus:
        with self._lock:
            dropped = self._dropped
        return TlogStatus(
            directory=self.directory,
            recording=self._error is None and not self._stop.is_set() and self._thread is not None,
            error=self._error,
            files=tuple(str(path) for writer in self._writers for path in writer.files),
            frames_written=self._written,
            frames_dropped=dropped,
        )

    def _write_loop(self) -> None:
        synced_s = time.monotonic()
        writer = self._writers[0]  # the one being written, for the error message
        try:
            while not self._stop.wait(_DRAIN_PERIOD_S):
                for writer, pending in zip(self._writers, self._pending, strict=True):
                    self._drain(writer, pending)
                if time.monotonic() - synced_s >= _SYNC_PERIOD_S:
                    for writer in self._writers:
                        writer.sync()
                    synced_s = time.monotonic()
            for writer, pending in zip(self._writers, self._pending, strict=True):
                self._drain(writer, pending)
                writer.close()
        except OSError as error:
            self._fail(f"cannot write the telemetry log {writer.current or self.directory}: {error}")
            for writer in self._writers:
                with contextlib.suppress(OSError):  # the first error is the one reported
                    writer.close()

    def _drain(self, writer: TlogWriter, pending: deque[tuple[int, bytes]]) -> None:
        with self._lock:
            records = list(pending)
            pending.clear()
        if not records:
            return
        before = writer.records_written
        try:
            writer.write(records)
        finally:
            written = writer.records_written - before
            self._written += written
            if written < len(records):
                with self._lock:
                    self._dropped += len(records) - written

    def _fail(self, message: str) -> None:
        with self._lock:
            self._error = f"{message}; telemetry recording has stopped, the links carry on without it"
            self._dropped += sum(len(pending) for pending in self._pending)
            for pending in self._pending:
                pending.clear()
        log.error("%s", self._error)


def read_tlog(path: str | Path) -> Iterator[TlogRecord]:
    """The records of a tlog file, in file order, each frame's framing and CRC checked.

    Frames of messages the dialect does not know are passed on with their CRC unchecked (their CRC seed is
    unknown). The file is read in chunks, so a large log is never held in memory at once.

    Parameters
    ----------
    path : str or pathlib.Path
        The .tlog file.

    Returns
    -------
    Iterator[TlogRecord]
        The records, lazily.

    Raises
    ------
    TlogError
        The file cannot be opened or read, or from some byte on it is no tlog: a record cut short, no MAVLink
        frame after a timestamp, an implausible timestamp, a bad CRC. The message names the file and the offset.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> heartbeat = bytes.fromhex("fd09000000ffbe0000000000000006080004033d48")
    >>> file = Path(tempfile.mkdtemp()) / "one.tlog"
    >>> _ = file.write_bytes(encode_record(1_700_000_000_000_000, heartbeat))
    >>> [(r.time_s, r.message_id, r.source_system, r.source_component) for r in read_tlog(file)]
    [(1700000000.0, 0, 255, 190)]
    """
    dialect = get_dialect()
    crc_extras: dict[int, int] = {msgid: cls.crc_extra for msgid, cls in dialect.mavlink_map.items()}
    name = str(path)
    try:
        stream = open(path, "rb")  # noqa: SIM115 - closed by the with below; open's errors get our message
    except OSError as error:
        raise TlogError(f"cannot read the telemetry log {name}: {error}") from error
    with stream:
        buffer = b""
        position = 0  # of the next record in buffer
        base = 0  # file offset of buffer[0]
        at_end = False
        while True:
            if not at_end and len(buffer) - position < _MAX_RECORD_BYTES:
                try:
                    chunk = stream.read(_READ_CHUNK_BYTES)
                except OSError as error:
                    raise TlogError(
                        f"cannot read the telemetry log {name} at byte {base + position}: {error}"
                    ) from error
                at_end = not chunk
                base += position
                buffer = buffer[position:] + chunk
                position = 0
                continue
            if position == len(buffer):
                return
            record = _parse_record(buffer, position, base + position, name)
            _check_crc(record, crc_extras, dialect.x25crc, name)
            yield record
            position += _TIMESTAMP.size + len(record.frame)


def _parse_record(buffer: bytes, position: int, offset: int, name: str) -> TlogRecord:
    """The record at buffer[position:] (which holds the rest of the file, or at least a whole record)."""
    left = len(buffer) - position
    cut_short = "(a log cut short, e.g. by a crash; the records before it are whole)"
    if left < _TIMESTAMP.size + 1:
        raise TlogError(
            f"{name}: truncated record at byte {offset}: {left} bytes left where a timestamp and a frame should "
            f"be {cut_short}"
        )
    timestamp_us = _TIMESTAMP.unpack_from(buffer, position)[0]
    start = position + _TIMESTAMP.size
    magic = buffer[start]
    if magic not in (_MAGIC_V1, _MAGIC_V2):
        raw = buffer[position] in (_MAGIC_V1, _MAGIC_V2)
        raise TlogError(
            f"{name}: no MAVLink frame at byte {offset + _TIMESTAMP.size} (found 0x{magic:02x}, expected 0xfd or "
            "0xfe after the 8-byte timestamp): not a tlog from there on"
            + (" (a MAVLink frame starts at its timestamp: raw MAVLink without timestamps?)" if raw else "")
        )
    if not _PLAUSIBLE_US[0] <= timestamp_us < _PLAUSIBLE_US[1]:
        raise TlogError(
            f"{name}: implausible timestamp at byte {offset} ({timestamp_us} us, not between 2000 and 2100 UTC): "
            "not a tlog (raw MAVLink without timestamps, or a dataflash .bin log?)"
        )
    header = _HEADER_V2 if magic == _MAGIC_V2 else _HEADER_V1
    if left < _TIMESTAMP.size + header:
        raise TlogError(f"{name}: truncated record at byte {offset}: the file ends inside a frame header {cut_short}")
    signed = magic == _MAGIC_V2 and buffer[start + 2] & _MAVLINK_IFLAG_SIGNED
    frame_length = header + buffer[start + 1] + _CRC_BYTES + (_SIGNATURE_BYTES if signed else 0)
    if left < _TIMESTAMP.size + frame_length:
        raise TlogError(
            f"{name}: truncated record at byte {offset}: its frame needs {frame_length} bytes, the file ends "
            f"after {left - _TIMESTAMP.size} {cut_short}"
        )
    return TlogRecord(timestamp_us=timestamp_us, frame=buffer[start : start + frame_length], offset=offset)


def _check_crc(record: TlogRecord, crc_extras: dict[int, int], crc_type: type, name: str) -> None:
    frame = record.frame
    extra = crc_extras.get(record.message_id)
    if extra is None:
        return  # a message of another dialect: its CRC seed is unknown here
    end = (_HEADER_V2 if frame[0] == _MAGIC_V2 else _HEADER_V1) + frame[1]
    crc = crc_type(frame[1:end])
    crc.accumulate(bytes([extra]))
    if crc.crc != int.from_bytes(frame[end : end + _CRC_BYTES], "little"):
        raise TlogError(
            f"{name}: bad CRC in the frame at byte {record.offset + _TIMESTAMP.size} (message id "
            f"{record.message_id}): the log is damaged from there on"
        )
