"""MAVLink connections: several links at once, vehicles found by HEARTBEAT, routing, optional signing.

URL forms are mavutil's: `udpin:HOST:PORT` (listen; many vehicles may send to it), `udpout:HOST:PORT`
(send to one address), `tcp:HOST:PORT`, and a serial device `/dev/ttyUSB0[,BAUD]`. `udpin://...`
and `udpout://...` (MAVSDK's spelling) are accepted too.

Why our own read loop rather than mavutil's recv_match: a udpin socket may carry many vehicles, each
from its own address, and mavutil answers only the last address heard. Here each datagram's source
address is kept, a vehicle's address is learnt from its traffic, and a message for one system goes to
that system's address only (broadcasts and our HEARTBEAT go to every peer). One reader thread per link
parses and dispatches; senders share a per-link lock so sequence numbers and signing stay consistent.

Signing: with a key, every message we send is signed. With `signing_required`, unsigned or badly
signed messages are dropped at the parser (pymavlink reports them as bad data "Invalid signature")
and counted; they never reach a subscriber. The key is never logged or shown in repr. What each system's
traffic looked like (signed, unsigned, refused) is kept, so that a transfer that times out can say when
signing may be the cause (`signing_hint`).

Without signing, anyone who can reach our socket can send frames with any system id. What is done about
that without a key (it narrows what a spoofer can do, it does not authenticate anyone):
- `allowed_system_ids`: traffic from any other system id is dropped before it reaches anyone.
- Sticky addresses: once a vehicle's autopilot is heard on an address, its system id's traffic from any other
  address (or link) is dropped while that address is alive; another address is adopted only after the old
  one has been silent for `address_takeover_after_s`.
- `vehicle_expiry_s`: a vehicle silent that long is forgotten (its address too).
- A `udpout` link to a loopback address binds its socket to loopback, so nothing off this machine can send
  to it.
- Each UDP datagram is parsed on its own: a truncated frame at its end is dropped, never joined to the next
  datagram (which may come from another sender).

Telemetry logs (`tlog_dir`, links.tlog): each link's frames, both directions, go to its own .tlog files. Received:
every frame the parser accepted (valid CRC; with `signing_required`, a valid signature), before any check of
this module, so frames then dropped (foreign system ids, address conflicts, our own id) are in the log too;
what the parser refused (bad CRC, truncated, refused signature) is counted, not logged, as MAVProxy and
QGroundControl do. Sent: every frame handed to a socket (ours: HEARTBEAT, mission transfers, commands).
"""

from __future__ import annotations

import contextlib
import hashlib
import ipaddress
import logging
import queue
import select
import socket
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, replace
from typing import cast

from links.errors import LinksError
from links.mavlink_dialect import PymavlinkConnection, PymavlinkParser, get_dialect, get_mavutil
from links.mavlink_messages import HeartbeatMessage, MavlinkMessage
from links.tlog import DEFAULT_TLOG_ROTATE_BYTES, DEFAULT_TLOG_ROTATE_S, TlogRecorder, TlogStatus

log = logging.getLogger(__name__)

DEFAULT_GCS_SYSTEM_ID = 255
DEFAULT_GCS_COMPONENT_ID = 190  # MAV_COMP_ID_MISSIONPLANNER
# A vehicle's address is taken over by another address only after this much silence from the old one: long
# enough that a live vehicle (HEARTBEAT at 1 Hz, telemetry faster) is never displaced, short enough that a
# vehicle whose link really moved (a radio or router restart) is back within seconds.
DEFAULT_ADDRESS_TAKEOVER_AFTER_S = 5.0
# UDP peers (who gets our HEARTBEAT and broadcasts on a udpin link) are forgotten after this silence.
DEFAULT_PEER_EXPIRY_S = 30.0
_READ_POLL_S = 0.05
_PRUNE_PERIOD_S = 1.0
_MAVLINK_IFLAG_SIGNED = 0x01
_MAGIC_V2, _MAGIC_V1 = 0xFD, 0xFE


class MavlinkConnectionError(LinksError, RuntimeError):
    """A link cannot be opened, is closed, or a vehicle was not heard in time."""


def signing_key_from_passphrase(passphrase: str) -> bytes:
    """The 32-byte key MAVProxy and Mission Planner derive from a passphrase (SHA-256)."""
    return hashlib.sha256(passphrase.encode("utf-8")).digest()


@dataclass(frozen=True)
class ConnectionSettings:
    urls: tuple[str, ...]
    gcs_system_id: int = DEFAULT_GCS_SYSTEM_ID
    gcs_component_id: int = DEFAULT_GCS_COMPONENT_ID
    # repr=False: the key must never appear in logs, tracebacks or printed settings.
    signing_key: bytes | None = field(default=None, repr=False)
    signing_required: bool = False
    heartbeat_period_s: float = 1.0
    # None: every system id is heard. Otherwise traffic from any other id is dropped on arrival (counted in
    # LinkStatistics.foreign_system): it never names a vehicle, reaches a subscriber or answers a transfer.
    allowed_system_ids: frozenset[int] | None = None
    address_takeover_after_s: float = DEFAULT_ADDRESS_TAKEOVER_AFTER_S
    # None: a vehicle once heard is kept. Otherwise it is forgotten after this long without any traffic.
    vehicle_expiry_s: float | None = None
    peer_expiry_s: float = DEFAULT_PEER_EXPIRY_S
    # None: no telemetry logs. Otherwise each link's frames go to .tlog files there (links.tlog), rotated at
    # tlog_rotate_bytes or after tlog_rotate_s.
    tlog_dir: str | None = None
    tlog_rotate_bytes: int = DEFAULT_TLOG_ROTATE_BYTES
    tlog_rotate_s: float = DEFAULT_TLOG_ROTATE_S

    def __post_init__(self) -> None:
        object.__setattr__(self, "urls", tuple(self.urls))
        if self.allowed_system_ids is not None:
            object.__setattr__(self, "allowed_system_ids", frozenset(self.allowed_system_ids))
            bad = sorted(sid for sid in self.allowed_system_ids if not 1 <= sid <= 255)
            if bad:
                raise MavlinkConnectionError(f"allowed_system_ids must be in 1..255, got {bad}")
        if not self.address_takeover_after_s >= 0:
            raise MavlinkConnectionError(
                f"address_takeover_after_s must be >= 0 s, got {self.address_takeover_after_s}"
            )
        if self.vehicle_expiry_s is not None and not self.vehicle_expiry_s > self.address_takeover_after_s:
            raise MavlinkConnectionError(
                f"vehicle_expiry_s ({self.vehicle_expiry_s} s) must be longer than "
                f"address_takeover_after_s ({self.address_takeover_after_s} s)"
            )
        if not self.peer_expiry_s > 0:
            raise MavlinkConnectionError(f"peer_expiry_s must be positive, got {self.peer_expiry_s}")
        if self.tlog_rotate_bytes < 1 or not self.tlog_rotate_s > 0:
            raise MavlinkConnectionError(
                f"tlog_rotate_bytes and tlog_rotate_s must be positive, got {self.tlog_rotate_bytes} and "
                f"{self.tlog_rotate_s}"
            )
        if not self.urls:
            raise MavlinkConnectionError("give at least one connection URL, e.g. udpin:127.0.0.1:14550")
        if self.signing_key is not None and len(self.signing_key) != 32:
            raise MavlinkConnectionError(
                f"a MAVLink signing key is 32 bytes, got {len(self.signing_key)} "
                "(derive one with signing_key_from_passphrase)"
            )
        if self.signing_required and self.signing_key is None:
            raise MavlinkConnectionError("signing_required needs a signing_key")
        for name in ("gcs_system_id", "gcs_component_id"):
            if not 1 <= getattr(self, name) <= 255:
                raise MavlinkConnectionError(f"{name} must be in 1..255, got {getattr(self, name)}")


@dataclass(frozen=True, slots=True)
class Received:
    """A message as it arrived: which link, when (monotonic ground time), from where."""

    message: MavlinkMessage
    link_index: int
    received_s: float
    address: object  # the sender's socket address on UDP (hashable, opaque), None off UDP


@dataclass(frozen=True, slots=True)
class LinkStatistics:
    datagrams: int  # UDP datagrams (or stream reads) received
    messages: int  # parsed and passed on to the connection (before the checks counted below)
    rejected_signature: int
    bad_data: int  # bad prefix, CRC, length, truncated: any datagram part that is not a whole valid frame
    foreign_system: int = 0  # from a system id not in allowed_system_ids (or 0)
    address_conflicts: int = 0  # a vehicle's system id from another address while its own is alive
    bad_crc: int = 0  # of bad_data: frames whose checksum was wrong (noise on a radio link, or another dialect)
    last_message_s: float | None = None  # monotonic ground time of the last message passed on; None: none yet


@dataclass(frozen=True, slots=True)
class SigningSeen:
    """How one system's traffic arrived: frames with a valid or unchecked signature, unsigned frames, and
    frames our signature check refused (unsigned, or signed with another key)."""

    signed: int = 0
    unsigned: int = 0
    refused: int = 0


def normalise_url(url: str) -> str:
    for scheme in ("udpin", "udpout", "tcp", "tcpin", "udp"):
        if url.startswith(f"{scheme}://"):
            return f"{scheme}:{url[len(scheme) + 3 :]}"
    return url


class _Link:
    def __init__(self, index: int, url: str, settings: ConnectionSettings, tlog: TlogRecorder | None = None):
        mavutil = get_mavutil()
        self.index = index
        self.url = url
        self.tlog = tlog
        try:
            self.conn: PymavlinkConnection = mavutil.mavlink_connection(
                normalise_url(url),
                source_system=settings.gcs_system_id,
                source_component=settings.gcs_component_id,
                autoreconnect=True,
            )
        except Exception as error:
            raise MavlinkConnectionError(f"cannot open MAVLink link {url!r}: {error}") from error
        self.conn.mav.robust_parsing = True
        self.is_udp = isinstance(self.conn, mavutil.mavudp)
        self.is_udp_server = self.is_udp and self.conn.udp_server
        if self.is_udp and not self.is_udp_server:
            _bind_udpout_to_loopback(self.conn, url)
        self.send_lock = threading.Lock()
        # Address -> monotonic time last heard; only addresses whose traffic the connection accepted.
        self.peers: dict[object, float] = {}
        self.datagrams = 0  # UDP datagrams (or stream reads) received, whatever they held
        self.messages = 0
        self.rejected_signature = 0
        self.bad_data = 0
        self.foreign_system = 0
        self.address_conflicts = 0
        self.bad_crc = 0
        self.last_message_s: float | None = None
        if settings.signing_key is not None:
            allow = None if settings.signing_required else (lambda _mav, _message_id: True)
            self.conn.setup_signing(
                settings.signing_key, sign_outgoing=True, allow_unsigned_callback=allow, link_id=index
            )

    def read(self) -> tuple[list[tuple[MavlinkMessage, object]], list[int]]:
        """Messages waiting on the link, each with its source address (None off UDP), and the system ids of
        frames refused by the signature check."""
        try:
            readable, _, _ = select.select([self.conn.fd], [], [], _READ_POLL_S)
        except (OSError, ValueError):
            time.sleep(_READ_POLL_S)
            return [], []
        if not readable:
            return [], []
        address = None
        if self.is_udp:
            try:
                data, address = self.conn.port.recvfrom(65535)
            except BlockingIOError:
                return [], []
            except OSError:
                return [], []  # e.g. ICMP port unreachable reported on a udpout socket
        else:
            data = self.conn.recv(4096)
        if not data:
            return [], []
        self.datagrams += 1
        parser = self.conn.mav
        try:
            messages = parser.parse_buffer(bytearray(data)) or []
        except Exception:  # pymavlink raises for a few malformed inputs even in robust mode: drop the datagram
            messages = []
            self.bad_data += 1
            _reset_parser(parser)
        if self.is_udp and parser.buf_len() > 0:
            # A datagram holds whole frames: what is left is a truncated frame, and keeping it would swallow
            # the start of the next datagram, which may come from another sender.
            self.bad_data += 1
            _reset_parser(parser)
        result: list[tuple[MavlinkMessage, object]] = []
        refused_from: list[int] = []
        for message in messages:
            if message.get_type() == "BAD_DATA":
                if "signature" in str(getattr(message, "reason", "")).lower():
                    self.rejected_signature += 1
                    system_id = _source_system_of_frame(getattr(message, "data", b""))
                    if system_id is not None:
                        refused_from.append(system_id)
                else:
                    self.bad_data += 1
                    if "crc" in str(getattr(message, "reason", "")).lower():
                        self.bad_crc += 1
                continue
            self.messages += 1
            if self.tlog is not None:
                self.tlog.record(self.index, message.get_msgbuf())
            result.append((message, address))
        if result:
            self.last_message_s = time.monotonic()
        return result, refused_from

    def note_peer(self, address: object, now_s: float) -> None:
        if address is not None:
            self.peers[address] = now_s

    def forget_silent_peers(self, now_s: float, expiry_s: float) -> None:
        for address in [a for a, heard_s in self.peers.items() if now_s - heard_s > expiry_s]:
            del self.peers[address]

    def send(self, message: MavlinkMessage, address: object = None) -> None:
        with self.send_lock:
            mav = self.conn.mav
            buffer = message.pack(mav)
            mav.seq = (mav.seq + 1) % 256
            mav.total_packets_sent += 1
            try:
                if self.is_udp_server:
                    peers = [address] if address is not None else list(self.peers)
                    for peer in peers:
                        self.conn.port.sendto(buffer, peer)
                    sent = bool(peers)
                else:
                    self.conn.write(buffer)
                    sent = True
            except OSError as error:
                log.debug("send on %s failed: %s", self.url, error)
                return
            if self.tlog is not None and sent:  # logged once, however many peers it went to
                self.tlog.record(self.index, buffer)

    def close(self) -> None:
        with contextlib.suppress(Exception):  # closing must never raise during teardown
            self.conn.close()


def _bind_udpout_to_loopback(conn: PymavlinkConnection, url: str) -> None:
    """Bind a udpout socket to 127.0.0.1 when its destination is a loopback address. Unbound, the first send
    binds it to 0.0.0.0, where any host on any network can send us MAVLink on that port."""
    host = conn.destination_addr[0]
    try:
        loopback = ipaddress.ip_address(socket.gethostbyname(host)).is_loopback
    except (OSError, ValueError):
        return  # resolved again at the first send, where the error is reported
    if not loopback:
        return
    try:
        conn.port.bind(("127.0.0.1", 0))
    except OSError as error:
        raise MavlinkConnectionError(f"cannot bind the udpout socket of {url!r} to 127.0.0.1: {error}") from error


def _reset_parser(parser: PymavlinkParser) -> None:
    """Drop a partial frame from a pymavlink parser. pymavlink has no public reset; these are the fields its
    MAVLink.__init__ sets for an empty buffer."""
    parser.buf = bytearray()
    parser.buf_index = 0
    parser.expected_length = get_dialect().HEADER_LEN_V1 + 2
    parser.have_prefix_error = False


def _source_system_of_frame(raw: bytes | bytearray | None) -> int | None:
    """The sender's system id in a raw MAVLink frame's header (v2: byte 5, v1: byte 3), or None."""
    frame = bytes(raw or b"")
    if len(frame) > 5 and frame[0] == _MAGIC_V2:
        return frame[5]
    if len(frame) > 3 and frame[0] == _MAGIC_V1:
        return frame[3]
    return None


def frame_is_signed(message: MavlinkMessage) -> bool:
    """Whether a received frame carried a signature (whether or not we checked it: pymavlink checks only with
    a key, and its get_signed() is True only for a checked one)."""
    header = getattr(message, "_header", None)
    return bool(getattr(header, "incompat_flags", 0) & _MAVLINK_IFLAG_SIGNED)


def names_vehicle(heartbeat: HeartbeatMessage, known_component_id: int | None) -> bool:
    """Whether this HEARTBEAT speaks for its vehicle (mission target, vehicle type, autopilot, mode), given
    the component that does so far (None: none yet).

    A gimbal, camera or companion computer on the same system id sends MAV_AUTOPILOT_INVALID and must
    never become the target. Of several autopilot components, MAV_COMP_ID_AUTOPILOT1 (1) is kept once
    heard; the same component may update what it said (e.g. a new address).
    """
    d = get_dialect()
    if heartbeat.type == d.MAV_TYPE_GCS or heartbeat.autopilot == d.MAV_AUTOPILOT_INVALID:
        return False
    component_id = heartbeat.get_srcComponent()
    return (
        known_component_id is None
        or component_id == known_component_id
        or (component_id == d.MAV_COMP_ID_AUTOPILOT1 and known_component_id != d.MAV_COMP_ID_AUTOPILOT1)
    )


@dataclass(frozen=True, slots=True)
class VehicleEndpoint:
    """Where a vehicle was heard: link, address, and the autopilot component that sent its HEARTBEAT."""

    system_id: int
    component_id: int
    link_index: int
    address: object
    vehicle_type: int
    autopilot: int


class Inbox:
    """Messages of chosen types from one system, queued for a waiting protocol. Close when done.

    A protocol should ask only for the replies it awaits: anything else in the queue would wake its waits.
    """

    def __init__(self, connection: MavlinkConnection, system_id: int, message_types: Iterable[str]):
        self._connection = connection
        self.system_id = system_id
        self.message_types = frozenset(message_types)
        # None in the queue: the connection closed (a message is never None).
        self._queue: queue.Queue[MavlinkMessage | None] = queue.Queue()

    def offer(self, received: Received) -> None:
        self._queue.put(received.message)

    def wake_closed(self) -> None:
        """Called when the connection closes: a waiting get() raises at once instead of waiting out its time."""
        self._queue.put(None)

    def get(self, timeout_s: float) -> MavlinkMessage | None:
        """The next message, or None after timeout_s. Raises MavlinkConnectionError once the connection is
        closed, so that no transfer outlives its link."""
        try:
            message = self._queue.get(timeout=max(timeout_s, 0.0))
        except queue.Empty:
            return None
        if message is None:
            self._queue.put(None)  # every later get() raises too
            raise MavlinkConnectionError(f"the MAVLink connection closed while waiting for system {self.system_id}")
        return message

    def close(self) -> None:
        self._connection._remove_inbox(self)

    def __enter__(self) -> Inbox:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()


class MavlinkConnection:
    """All configured links, one reader thread each, a GCS heartbeat, and message routing.

    Use as a context manager. Subscribers (e.g. the telemetry registry) get every accepted message on the
    reader thread; they must be quick and must not block.
    """

    def __init__(self, settings: ConnectionSettings):
        self.settings = settings
        self._links: list[_Link] = []
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._lock = threading.Lock()
        self._subscribers: list[Callable[[Received], None]] = []
        self._inboxes: list[Inbox] = []
        self._vehicles: dict[int, VehicleEndpoint] = {}
        # System id -> monotonic time its endpoint's address was last heard (any accepted message).
        self._endpoint_heard_s: dict[int, float] = {}
        self._signing_seen: dict[int, SigningSeen] = {}
        self._pruned_s = float("-inf")
        self._vehicle_heard = threading.Condition(self._lock)
        self._tlog: TlogRecorder | None = None

    # -- life cycle -----------------------------------------------------------------------------------------

    def open(self) -> MavlinkConnection:
        if self.settings.tlog_dir is not None:
            self._tlog = TlogRecorder(
                self.settings.tlog_dir, self.settings.urls, self.settings.tlog_rotate_bytes, self.settings.tlog_rotate_s
            ).start()
        try:
            for index, url in enumerate(self.settings.urls):
                self._links.append(_Link(index, url, self.settings, self._tlog))
        except Exception:
            self.close()
            raise
        for link in self._links:
            thread = threading.Thread(
                target=self._read_loop, args=(link,), name=f"mavlink-read-{link.index}", daemon=True
            )
            thread.start()
            self._threads.append(thread)
        heartbeat = threading.Thread(target=self._heartbeat_loop, name="mavlink-heartbeat", daemon=True)
        heartbeat.start()
        self._threads.append(heartbeat)
        return self

    def close(self) -> None:
        """Stop the links. Every transfer waiting on this connection is woken and fails at once with
        MavlinkConnectionError (no wait outlives the link)."""
        self._stop.set()
        with self._lock:
            boxes = list(self._inboxes)
            self._vehicle_heard.notify_all()
        for box in boxes:
            box.wake_closed()
        for thread in self._threads:
            thread.join(timeout=2.0)
        for link in self._links:
            link.close()
        self._threads.clear()
        if self._tlog is not None:
            self._tlog.close()  # after the links: their last frames are in the log

    @property
    def is_closed(self) -> bool:
        return self._stop.is_set()

    def __enter__(self) -> MavlinkConnection:
        return self.open()

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    # -- receiving -------------------------------------------------------------------------------------------

    def subscribe(self, callback: Callable[[Received], None]) -> None:
        with self._lock:
            self._subscribers.append(callback)

    def inbox(self, system_id: int, message_types: Iterable[str]) -> Inbox:
        box = Inbox(self, system_id, message_types)
        with self._lock:
            self._inboxes.append(box)
        if self._stop.is_set():
            box.wake_closed()  # closed before or while registering: the first get() raises
        return box

    def _remove_inbox(self, box: Inbox) -> None:
        with self._lock:
            if box in self._inboxes:
                self._inboxes.remove(box)

    def _read_loop(self, link: _Link) -> None:
        while not self._stop.is_set():
            try:
                batch, refused_from = link.read()
            except Exception as error:  # a broken link must not kill the others; log and keep trying
                log.warning("reading %s failed: %s", link.url, error)
                time.sleep(_READ_POLL_S)
                continue
            if refused_from:
                self._note_refused(refused_from)
            for message, address in batch:
                self._dispatch(Received(message, link.index, time.monotonic(), address))

    def _note_refused(self, system_ids: Iterable[int]) -> None:
        with self._lock:
            for system_id in system_ids:
                seen = self._signing_seen.get(system_id, SigningSeen())
                self._signing_seen[system_id] = replace(seen, refused=seen.refused + 1)

    def _dispatch(self, received: Received) -> None:
        message = received.message
        system_id = message.get_srcSystem()
        if system_id == self.settings.gcs_system_id:
            return
        link = self._links[received.link_index] if received.link_index < len(self._links) else None
        allowed = self.settings.allowed_system_ids
        if system_id == 0 or (allowed is not None and system_id not in allowed):
            if link is not None:
                link.foreign_system += 1
            return
        kind = message.get_type()
        heartbeat = cast(HeartbeatMessage, message) if kind == "HEARTBEAT" else None
        now_s = received.received_s
        with self._lock:
            self._prune_locked(now_s)
            known = self._vehicles.get(system_id)
            from_known_address = known is not None and (known.link_index, known.address) == (
                received.link_index,
                received.address,
            )
            if known is not None and not from_known_address:
                silent_s = now_s - self._endpoint_heard_s.get(system_id, float("-inf"))
                takes_over = (
                    heartbeat is not None
                    and silent_s >= self.settings.address_takeover_after_s
                    and names_vehicle(heartbeat, None)
                )
                if not takes_over:
                    # The vehicle is alive at its own address: this is another sender using its system id
                    # (a spoofer, a loop, a second radio). Drop it, or it would move the vehicle's mission
                    # target and put a second position into its telemetry.
                    if link is not None:
                        link.address_conflicts += 1
                    return
                log.warning(
                    "vehicle %d moved from %s (link %d) to %s (link %d) after %.1f s of silence",
                    system_id,
                    known.address,
                    known.link_index,
                    received.address,
                    received.link_index,
                    silent_s,
                )
                known = None  # the new address speaks for the vehicle from now on
            if heartbeat is not None and names_vehicle(heartbeat, known.component_id if known else None):
                self._vehicles[system_id] = VehicleEndpoint(
                    system_id,
                    heartbeat.get_srcComponent(),
                    received.link_index,
                    received.address,
                    heartbeat.type,
                    heartbeat.autopilot,
                )
                self._endpoint_heard_s[system_id] = now_s
                self._vehicle_heard.notify_all()
            elif from_known_address:
                self._endpoint_heard_s[system_id] = now_s
            seen = self._signing_seen.get(system_id, SigningSeen())
            self._signing_seen[system_id] = (
                replace(seen, signed=seen.signed + 1)
                if frame_is_signed(message)
                else replace(seen, unsigned=seen.unsigned + 1)
            )
            if link is not None:
                link.note_peer(received.address, now_s)
            subscribers = list(self._subscribers)
            boxes = [box for box in self._inboxes if box.system_id == system_id and kind in box.message_types]
        for box in boxes:
            if self._is_for_us(message):
                box.offer(received)
        for callback in subscribers:
            try:
                callback(received)
            except Exception as error:  # one bad subscriber must not stop the link
                log.warning("telemetry subscriber failed on %s: %s", kind, error)

    def _prune_locked(self, now_s: float) -> None:
        """Forget vehicles silent for vehicle_expiry_s and peers silent for peer_expiry_s (at most once a
        second; call with the lock held)."""
        if now_s - self._pruned_s < _PRUNE_PERIOD_S:
            return
        self._pruned_s = now_s
        expiry_s = self.settings.vehicle_expiry_s
        if expiry_s is not None:
            for system_id in [sid for sid, heard_s in self._endpoint_heard_s.items() if now_s - heard_s > expiry_s]:
                self._vehicles.pop(system_id, None)
                self._endpoint_heard_s.pop(system_id, None)
                log.info("vehicle %d forgotten after %.0f s of silence", system_id, expiry_s)
        for link in self._links:
            link.forget_silent_peers(now_s, self.settings.peer_expiry_s)

    def _is_for_us(self, message: MavlinkMessage) -> bool:
        """Addressed to us or broadcast: by system and by component, since another ground station may share
        our system id (e.g. 255) and its MISSION_REQUESTs must not be answered by us."""
        target_system = getattr(message, "target_system", 0)
        target_component = getattr(message, "target_component", 0)  # 0: MAV_COMP_ID_ALL
        return target_system in (0, self.settings.gcs_system_id) and target_component in (
            0,
            self.settings.gcs_component_id,
        )

    # -- vehicles ------------------------------------------------------------------------------------------

    def vehicles(self) -> dict[int, VehicleEndpoint]:
        with self._lock:
            self._prune_locked(time.monotonic())
            return dict(self._vehicles)

    def wait_for_vehicles(self, system_ids: Iterable[int], timeout_s: float) -> dict[int, VehicleEndpoint]:
        """Endpoints of those of `system_ids` heard (HEARTBEAT) within timeout_s; missing ones are absent.
        Returns at once when the connection closes."""
        wanted = set(system_ids)
        deadline = time.monotonic() + timeout_s
        with self._lock:
            while not wanted <= set(self._vehicles) and not self._stop.is_set():
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    break
                self._vehicle_heard.wait(remaining)
            return {sid: self._vehicles[sid] for sid in wanted if sid in self._vehicles}

    # -- signing ---------------------------------------------------------------------------------------------

    def signing_seen(self, system_id: int) -> SigningSeen:
        with self._lock:
            return self._signing_seen.get(system_id, SigningSeen())

    def signing_hint(self, system_id: int) -> str:
        """Why signing may be why `system_id` does not answer, from what its traffic looked like; "" when
        nothing points at signing. For the error of a transfer that timed out."""
        seen = self.signing_seen(system_id)
        we_sign = self.settings.signing_key is not None
        if seen.refused:
            return (
                f"signing may be the cause: {seen.refused} frames from system {system_id} failed our "
                "signature check (unsigned, or signed with another key); give the vehicle and this "
                "ground station the same signing passphrase"
            )
        if seen.signed and not we_sign:
            return (
                f"signing may be the cause: system {system_id} signs its traffic and ours is unsigned, so it "
                "may be dropping everything we send; set the vehicle's signing passphrase on this side"
            )
        if seen.unsigned and not seen.signed and we_sign:
            return (
                f"signing may be the cause: our traffic is signed and system {system_id}'s is not, so it may "
                "have another key, or may not accept signed MAVLink 2 frames"
            )
        return ""

    # -- sending -------------------------------------------------------------------------------------------

    def send(self, message: MavlinkMessage, target_system: int | None = None) -> None:
        """Send to the link and address `target_system` was heard on, or to every link if unknown/None."""
        if self._stop.is_set():
            raise MavlinkConnectionError("the MAVLink connection is closed")
        with self._lock:
            endpoint = self._vehicles.get(target_system) if target_system is not None else None
        if endpoint is not None:
            self._links[endpoint.link_index].send(message, endpoint.address)
            return
        for link in self._links:
            link.send(message)

    def _heartbeat_loop(self) -> None:
        dialect = get_dialect()
        while not self._stop.is_set():
            message = dialect.MAVLink_heartbeat_message(
                dialect.MAV_TYPE_GCS, dialect.MAV_AUTOPILOT_INVALID, 0, 0, dialect.MAV_STATE_ACTIVE, 3
            )
            for link in self._links:
                link.send(message)
            self._stop.wait(self.settings.heartbeat_period_s)

    def statistics(self) -> list[LinkStatistics]:
        return [
            LinkStatistics(
                link.datagrams,
                link.messages,
                link.rejected_signature,
                link.bad_data,
                link.foreign_system,
                link.address_conflicts,
                bad_crc=link.bad_crc,
                last_message_s=link.last_message_s,
            )
            for link in self._links
        ]

    def tlog_status(self) -> TlogStatus | None:
        """What the telemetry log recorder has done (files, counts, the error that stopped it); None without
        `tlog_dir`."""
        return self._tlog.status() if self._tlog is not None else None

    def local_addresses(self) -> list[object]:
        """Each link's local socket address (host, port) on UDP, None otherwise: where peers must send."""
        return [link.conn.port.getsockname() if link.is_udp else None for link in self._links]
