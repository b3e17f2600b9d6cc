"""A recorded flight as a MAVLink source: a tlog's frames sent again over a link, at their recorded pace.

What is sent: the vehicles' frames, byte for byte (their own clocks, SYSTEM_TIME and time_boot_ms, travel in
them, so a ground station that reads vehicle time sees the flight's times, not the replay's). What is not: the
frames of ground stations (any system and component that sent a HEARTBEAT of type MAV_TYPE_GCS anywhere in the
log), which are the recording ground station's own commands and mission uploads. Re-sent, they would reach
whatever is on the other end (a real autopilot, if the URL is wrong) as fresh orders.

A replay answers mission downloads, and nothing else. A ground station downloading a replayed vehicle's mission
gets the mission that vehicle sent when the recording ground station downloaded it, as of that point of the
replay (links.tlog_missions: which download, and why). A mission upload, a command or a parameter request sent to
it (the ground station believes it is talking to the vehicles) is reported once per message type through
`on_notice` and left unanswered, as is a download of a mission the log holds no download of. MISSION_CURRENT and
MISSION_ITEM_REACHED are the vehicles' telemetry: they are replayed as recorded, whatever was asked.

Every file is read and checked (links.tlog.read_tlog) before the first frame is sent: a damaged log is refused
whole, naming the file and the byte, instead of half replayed.
"""

from __future__ import annotations

import os
import stat
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from links.connection import normalise_url
from links.errors import LinksError
from links.mavlink_dialect import get_mavutil
from links.tlog import TlogRecord, read_tlog
from links.tlog_missions import MissionCollector, RecordedMissions, RecordedMissionServer

_HEARTBEAT_ID = 0
_MAV_TYPE_GCS = 6
_HEARTBEAT_TYPE_BYTE = 4  # HEARTBEAT payload: custom_mode (uint32), then type (uint8)
_NETWORK_SCHEMES = ("udpin", "udpout", "udp", "tcp", "tcpin")
_POLL_S = 0.02
_LONG_GAP_S = 60.0  # a silence in the log worth a warning
_MAX_READS_PER_POLL = 200
# What a ground station sends to a vehicle and expects an answer to (besides a mission download).
_UNANSWERABLE = frozenset({"COMMAND_LONG", "COMMAND_INT", "PARAM_SET", "PARAM_REQUEST_LIST", "PARAM_REQUEST_READ"})
_MAX_LINGER_S = 86_400.0


class ReplayError(LinksError, RuntimeError):
    """A replay cannot start: no records, a link that cannot be opened, no peer in time."""


@dataclass(frozen=True, slots=True)
class TlogSummary:
    """What a set of tlog files holds, found by reading them whole."""

    files: tuple[str, ...]
    records: int
    first_timestamp_us: int  # UTC microseconds of the first record and of the last, as recorded
    last_timestamp_us: int
    ground_stations: frozenset[tuple[int, int]]  # (system, component) of MAV_TYPE_GCS heartbeats
    longest_gap_s: float = 0.0  # the longest silence between two records, which a replay waits out
    missions: RecordedMissions = RecordedMissions()  # the vehicles' missions, as downloaded in the log

    @property
    def span_s(self) -> float:
        return (self.last_timestamp_us - self.first_timestamp_us) / 1e6


@dataclass(frozen=True, slots=True)
class ReplayResult:
    summary: TlogSummary
    frames_sent: int
    frames_skipped: int  # ground stations' frames, not re-sent
    wall_s: float
    unanswered: tuple[str, ...]  # message types the other end sent and the replay could not answer
    stopped: bool  # ended by the caller's stop event before the last frame
    answers_sent: int = 0  # frames sent in answer to mission downloads (not counted in frames_sent)


def summarise_tlogs(paths: Sequence[str | Path]) -> TlogSummary:
    """Read every file whole (framing and CRC checked) and say what it holds.

    Parameters
    ----------
    paths : sequence of str or pathlib.Path
        The files, in replay order (the parts of a rotated log, oldest first).

    Returns
    -------
    TlogSummary
        Record count, first and last timestamps, the ground stations found, the missions downloaded.

    Raises
    ------
    TlogError
        A file cannot be read or is damaged (the message names the file and the byte).
    ReplayError
        No file given, or the files hold no record.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from links.tlog import encode_record
    >>> gcs_heartbeat = bytes.fromhex("fd09000000ffbe0000000000000006080004033d48")
    >>> file = Path(tempfile.mkdtemp()) / "gcs.tlog"
    >>> _ = file.write_bytes(encode_record(1_700_000_000_000_000, gcs_heartbeat))
    >>> summary = summarise_tlogs([file])
    >>> summary.records, sorted(summary.ground_stations)
    (1, [(255, 190)])
    """
    if not paths:
        raise ReplayError("no telemetry log given")
    records = 0
    first_us: int | None = None
    last_us = 0
    ground_stations: set[tuple[int, int]] = set()
    longest_gap_us = 0
    missions = MissionCollector()
    for path in paths:
        for record in read_tlog(path):
            records += 1
            missions.add(record)
            if first_us is None:
                first_us = record.timestamp_us
            else:
                longest_gap_us = max(longest_gap_us, record.timestamp_us - last_us)
            last_us = record.timestamp_us
            if _is_gcs_heartbeat(record):
                ground_stations.add((record.source_system, record.source_component))
    if first_us is None:
        names = ", ".join(str(path) for path in paths)
        raise ReplayError(f"the telemetry log {names} holds no records: nothing to replay")
    return TlogSummary(
        files=tuple(str(path) for path in paths),
        records=records,
        first_timestamp_us=first_us,
        last_timestamp_us=last_us,
        ground_stations=frozenset(ground_stations),
        longest_gap_s=longest_gap_us / 1e6,
        missions=missions.missions({system for system, _component in ground_stations}),
    )


def replay_tlogs(
    paths: Sequence[str | Path],
    url: str,
    speedup: float = 1.0,
    peer_timeout_s: float = 30.0,
    stop: threading.Event | None = None,
    on_notice: Callable[[str], None] = lambda _text: None,
    linger_s: float = 0.0,
) -> ReplayResult:
    """Send the vehicles' frames of tlog files over a MAVLink link, paced by their timestamps / speedup.

    Parameters
    ----------
    paths : sequence of str or pathlib.Path
        The files, played one after the other as one stream (the parts of a rotated log, oldest first).
    url : str
        Where to send: `udpout:HOST:PORT` (to a ground station listening with udpin), `udpin:HOST:PORT` (a ground
        station that sends to us with udpout: the replay waits for its first datagram), `tcpin:HOST:PORT` (a
        ground station connecting with tcp), or `tcp:HOST:PORT`.
    speedup : float
        Recorded seconds per replayed second (2: twice as fast).
    peer_timeout_s : float
        With udpin or tcpin, how long to wait for the ground station before giving up.
    stop : threading.Event, optional
        Set it to end the replay early.
    on_notice : callable, optional
        Called with a sentence for each thing worth telling a user: what is about to be sent, the wait for a
        peer, a mission download answered (once per vehicle and mission), a request the replay cannot answer
        (once per message type, or per vehicle for a download).
    linger_s : float
        After the last frame, keep the link open this long (or until `stop`), answering mission downloads: a
        ground station that plans on the replayed state can still download the vehicles' missions.

    Returns
    -------
    ReplayResult
        What was sent and skipped, how long the frames took (the linger not counted), the answers sent.

    Raises
    ------
    TlogError
        A file cannot be read or is damaged (checked before anything is sent).
    ReplayError
        Bad speedup or linger_s, no records, a URL that cannot be opened, no peer within peer_timeout_s.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from links.tlog import encode_record
    >>> vehicle_heartbeat = bytes.fromhex("fd09000000010100000000000000010300040337db")
    >>> file = Path(tempfile.mkdtemp()) / "uav.tlog"
    >>> _ = file.write_bytes(b"".join(encode_record(1_700_000_000_000_000 + i * 10**5, vehicle_heartbeat)
    ...                               for i in range(3)))
    >>> result = replay_tlogs([file], "udpout:127.0.0.1:14599", speedup=10.0)
    >>> result.frames_sent, result.frames_skipped, result.wall_s < 1.0
    (3, 0, True)
    """
    if not 0 < speedup <= 1e6:
        raise ReplayError(f"speedup must be positive (recorded seconds per replayed second), got {speedup}")
    if not 0 <= linger_s <= _MAX_LINGER_S:
        raise ReplayError(f"linger_s must be between 0 and {_MAX_LINGER_S:g} seconds, got {linger_s}")
    summary = summarise_tlogs(paths)
    stop = stop or threading.Event()
    connection = _open(url)
    missions = RecordedMissionServer(summary.missions, connection.write, on_notice, summary.first_timestamp_us)
    sender = _Sender(connection, on_notice, missions)
    on_notice(
        f"{summary.records} frames over {summary.span_s:.1f} s in {len(summary.files)} file(s); sending to {url} "
        f"at {speedup:g}x (about {summary.span_s / speedup:.1f} s)"
    )
    if summary.missions.system_ids:
        systems = ", ".join(map(str, summary.missions.system_ids))
        on_notice(
            f"the log holds downloads of the missions of system(s) {systems}: a download of one is answered with "
            "the mission as last downloaded before that point of the replay"
        )
    if summary.longest_gap_s > _LONG_GAP_S:
        on_notice(
            f"the log falls silent for {summary.longest_gap_s:.0f} s at one point, and the replay waits it out: "
            "are these the files of several sessions? Give the parts of one (same name up to the part number)"
        )
    try:
        if sender.needs_peer:
            on_notice(f"waiting up to {peer_timeout_s:g} s for a ground station to reach {url}")
            deadline_s = time.monotonic() + peer_timeout_s
            while not sender.has_peer():
                if stop.is_set():
                    return ReplayResult(summary, 0, 0, 0.0, sender.unanswered(), stopped=True)
                if time.monotonic() >= deadline_s:
                    raise ReplayError(
                        f"no ground station reached {url} within {peer_timeout_s:g} s: start it with a link to "
                        "this address (e.g. udpout for udpin), or replay with udpout:HOST:PORT to where it listens"
                    )
                sender.poll(_POLL_S)
        started_s = time.monotonic()
        first_us = summary.first_timestamp_us
        sent = skipped = 0
        for path in paths:
            for record in read_tlog(path):
                if (record.source_system, record.source_component) in summary.ground_stations:
                    skipped += 1
                    missions.played(record)
                    continue
                due_s = started_s + (record.timestamp_us - first_us) / 1e6 / speedup
                while (wait_s := due_s - time.monotonic()) > 0 and not stop.is_set():
                    sender.poll(min(wait_s, _POLL_S))
                if stop.is_set():
                    wall_s = time.monotonic() - started_s
                    return ReplayResult(summary, sent, skipped, wall_s, sender.unanswered(), True, missions.frames_sent)
                sender.send(record.frame)
                missions.played(record)
                sent += 1
                # Behind its schedule the loop never waits: it still reads requests, or a download would time out.
                sender.poll_if_due()
        sender.poll(0.0)
        wall_s = time.monotonic() - started_s
        if linger_s > 0 and not stop.is_set():
            on_notice(f"every frame sent; answering mission downloads for {linger_s:g} s more (or until stopped)")
            deadline_s = time.monotonic() + linger_s
            while (left_s := deadline_s - time.monotonic()) > 0 and not stop.is_set():
                sender.poll(min(left_s, _POLL_S))
        return ReplayResult(summary, sent, skipped, wall_s, sender.unanswered(), False, missions.frames_sent)
    finally:
        connection.close()


def _is_gcs_heartbeat(record: TlogRecord) -> bool:
    if record.message_id != _HEARTBEAT_ID:
        return False
    header = 10 if record.frame[0] == 0xFD else 6
    payload = record.frame[header : header + record.frame[1]]
    # MAVLink 2 trims trailing zero bytes of a payload: a missing byte is a zero.
    return len(payload) > _HEARTBEAT_TYPE_BYTE and payload[_HEARTBEAT_TYPE_BYTE] == _MAV_TYPE_GCS


def _open(url: str) -> Any:
    scheme = normalise_url(url).partition(":")[0]
    if scheme not in _NETWORK_SCHEMES and not _is_character_device(url.split(",")[0]):
        # mavutil would open a regular file as a log, and could write into it.
        raise ReplayError(
            f"{url!r} is not a MAVLink URL: give udpout:HOST:PORT, udpin:HOST:PORT, tcpin:HOST:PORT, tcp:HOST:PORT "
            "or a serial device"
        )
    try:
        connection = get_mavutil().mavlink_connection(normalise_url(url), autoreconnect=True)
    except Exception as error:  # mavutil raises anything from ValueError to OSError for a bad URL
        raise ReplayError(f"cannot open MAVLink link {url!r}: {error}") from error
    connection.mav.robust_parsing = True
    return connection


def _is_character_device(path: str) -> bool:
    try:
        return stat.S_ISCHR(os.stat(path).st_mode)
    except OSError:
        return False


class _Sender:
    """The replay's end of the link: sends frames, reads what the other end says, has mission downloads answered,
    reports what it cannot answer."""

    def __init__(self, connection: Any, on_notice: Callable[[str], None], missions: RecordedMissionServer):
        self._connection = connection
        self._on_notice = on_notice
        self._missions = missions
        self._unanswered: list[str] = []
        self._polled_s = time.monotonic()
        mavutil = get_mavutil()
        self._is_udp_server = isinstance(connection, mavutil.mavudp) and connection.udp_server
        self._is_tcp_server = isinstance(connection, mavutil.mavtcpin)

    @property
    def needs_peer(self) -> bool:
        return bool(self._is_udp_server or self._is_tcp_server)

    def has_peer(self) -> bool:
        if self._is_udp_server:
            return bool(self._connection.clients)
        if self._is_tcp_server:
            return self._connection.port is not None
        return True

    def send(self, frame: bytes) -> None:
        self._connection.write(frame)

    def unanswered(self) -> tuple[str, ...]:
        return (*self._unanswered, *(kind for kind in self._missions.unanswered if kind not in self._unanswered))

    def poll_if_due(self) -> None:
        """Read what has arrived if the last look was _POLL_S ago or more."""
        if time.monotonic() - self._polled_s >= _POLL_S:
            self.poll(0.0)

    def poll(self, timeout_s: float) -> None:
        """Read what has arrived, waiting up to timeout_s for something to."""
        self._polled_s = time.monotonic()
        if timeout_s > 0:
            self._connection.select(timeout_s)
        for _ in range(_MAX_READS_PER_POLL):
            try:
                message = self._connection.recv_msg()
            except OSError:
                return  # e.g. ICMP port unreachable on udpout: nobody listens yet, which is the peer's business
            if message is None:
                return
            self._note(message)

    def _note(self, message: Any) -> None:
        if self._missions.handle(message):
            return
        kind = message.get_type()
        if not (kind.startswith("MISSION_") or kind in _UNANSWERABLE) or kind in self._unanswered:
            return
        self._unanswered.append(kind)
        target = getattr(message, "target_system", None)
        self._on_notice(
            f"replay cannot answer {kind} from system {message.get_srcSystem()}"
            + (f" to system {target}" if target is not None else "")
            + ": a recorded flight takes no mission uploads, commands or parameter requests (it answers mission "
            "downloads only); send them to the simulator or the vehicles"
        )
