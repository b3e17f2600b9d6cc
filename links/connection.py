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
and counted; they never reach a subscriber. The key is never logged or shown in repr.
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import queue
import select
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

from links.mavlink_dialect import get_dialect, get_mavutil

log = logging.getLogger(__name__)

DEFAULT_GCS_SYSTEM_ID = 255
DEFAULT_GCS_COMPONENT_ID = 190  # MAV_COMP_ID_MISSIONPLANNER
_READ_POLL_S = 0.05


class MavlinkConnectionError(RuntimeError):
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

    def __post_init__(self):
        object.__setattr__(self, "urls", tuple(self.urls))
        if not self.urls:
            raise MavlinkConnectionError("give at least one connection URL, e.g. udpin:127.0.0.1:14550")
        if self.signing_key is not None and len(self.signing_key) != 32:
            raise MavlinkConnectionError(f"a MAVLink signing key is 32 bytes, got {len(self.signing_key)} "
                                         "(derive one with signing_key_from_passphrase)")
        if self.signing_required and self.signing_key is None:
            raise MavlinkConnectionError("signing_required needs a signing_key")
        for name in ("gcs_system_id", "gcs_component_id"):
            if not 1 <= getattr(self, name) <= 255:
                raise MavlinkConnectionError(f"{name} must be in 1..255, got {getattr(self, name)}")


@dataclass(frozen=True, slots=True)
class Received:
    """A message as it arrived: which link, when (monotonic ground time), from where."""

    message: object
    link_index: int
    received_s: float
    address: object


@dataclass(frozen=True, slots=True)
class LinkStatistics:
    messages: int
    rejected_signature: int
    bad_data: int


def normalise_url(url: str) -> str:
    for scheme in ("udpin", "udpout", "tcp", "tcpin", "udp"):
        if url.startswith(f"{scheme}://"):
            return f"{scheme}:{url[len(scheme) + 3:]}"
    return url


class _Link:
    def __init__(self, index: int, url: str, settings: ConnectionSettings):
        mavutil = get_mavutil()
        self.index = index
        self.url = url
        try:
            self.conn = mavutil.mavlink_connection(normalise_url(url), source_system=settings.gcs_system_id,
                                                   source_component=settings.gcs_component_id,
                                                   autoreconnect=True)
        except Exception as error:
            raise MavlinkConnectionError(f"cannot open MAVLink link {url!r}: {error}") from error
        self.conn.mav.robust_parsing = True
        self.is_udp = isinstance(self.conn, mavutil.mavudp)
        self.is_udp_server = self.is_udp and self.conn.udp_server
        self.send_lock = threading.Lock()
        self.peers: dict[object, float] = {}
        self.messages = 0
        self.rejected_signature = 0
        self.bad_data = 0
        if settings.signing_key is not None:
            allow = None if settings.signing_required else (lambda _mav, _message_id: True)
            self.conn.setup_signing(settings.signing_key, sign_outgoing=True, allow_unsigned_callback=allow,
                                    link_id=index)

    def read(self) -> list[tuple[object, object]]:
        """Messages waiting on the link, each with its source address (None off UDP)."""
        try:
            readable, _, _ = select.select([self.conn.fd], [], [], _READ_POLL_S)
        except (OSError, ValueError):
            time.sleep(_READ_POLL_S)
            return []
        if not readable:
            return []
        address = None
        if self.is_udp:
            try:
                data, address = self.conn.port.recvfrom(65535)
            except BlockingIOError:
                return []
            except OSError:
                return []  # e.g. ICMP port unreachable reported on a udpout socket
        else:
            data = self.conn.recv(4096)
        if not data:
            return []
        try:
            messages = self.conn.mav.parse_buffer(bytearray(data)) or []
        except get_dialect().MAVError:
            self.bad_data += 1
            return []
        result = []
        for message in messages:
            if message.get_type() == "BAD_DATA":
                if "signature" in str(getattr(message, "reason", "")).lower():
                    self.rejected_signature += 1
                else:
                    self.bad_data += 1
                continue
            self.messages += 1
            result.append((message, address))
        if address is not None and result:
            self.peers[address] = time.monotonic()
        return result

    def send(self, message, address=None) -> None:
        with self.send_lock:
            mav = self.conn.mav
            buffer = message.pack(mav)
            mav.seq = (mav.seq + 1) % 256
            mav.total_packets_sent += 1
            try:
                if self.is_udp_server:
                    for peer in ([address] if address is not None else list(self.peers)):
                        self.conn.port.sendto(buffer, peer)
                else:
                    self.conn.write(buffer)
            except OSError as error:
                log.debug("send on %s failed: %s", self.url, error)

    def close(self) -> None:
        with contextlib.suppress(Exception):  # closing must never raise during teardown
            self.conn.close()


def names_vehicle(heartbeat, known_component_id: int | None) -> bool:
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
    return (known_component_id is None or component_id == known_component_id
            or (component_id == d.MAV_COMP_ID_AUTOPILOT1 and known_component_id != d.MAV_COMP_ID_AUTOPILOT1))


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
    """Messages of chosen types from one system, queued for a waiting protocol. Close when done."""

    def __init__(self, connection: MavlinkConnection, system_id: int, message_types: Iterable[str]):
        self._connection = connection
        self.system_id = system_id
        self.message_types = frozenset(message_types)
        self._queue: queue.Queue = queue.Queue()

    def offer(self, received: Received) -> None:
        self._queue.put(received.message)

    def get(self, timeout_s: float):
        """The next message, or None after timeout_s."""
        try:
            return self._queue.get(timeout=max(timeout_s, 0.0))
        except queue.Empty:
            return None

    def close(self) -> None:
        self._connection._remove_inbox(self)

    def __enter__(self) -> Inbox:
        return self

    def __exit__(self, *exc_info) -> None:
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
        self._vehicle_heard = threading.Condition(self._lock)

    # -- life cycle -----------------------------------------------------------------------------------------

    def open(self) -> MavlinkConnection:
        try:
            for index, url in enumerate(self.settings.urls):
                self._links.append(_Link(index, url, self.settings))
        except Exception:
            self.close()
            raise
        for link in self._links:
            thread = threading.Thread(target=self._read_loop, args=(link,), name=f"mavlink-read-{link.index}",
                                      daemon=True)
            thread.start()
            self._threads.append(thread)
        heartbeat = threading.Thread(target=self._heartbeat_loop, name="mavlink-heartbeat", daemon=True)
        heartbeat.start()
        self._threads.append(heartbeat)
        return self

    def close(self) -> None:
        self._stop.set()
        for thread in self._threads:
            thread.join(timeout=2.0)
        for link in self._links:
            link.close()
        self._threads.clear()

    def __enter__(self) -> MavlinkConnection:
        return self.open()

    def __exit__(self, *exc_info) -> None:
        self.close()

    # -- receiving -------------------------------------------------------------------------------------------

    def subscribe(self, callback: Callable[[Received], None]) -> None:
        with self._lock:
            self._subscribers.append(callback)

    def inbox(self, system_id: int, message_types: Iterable[str]) -> Inbox:
        box = Inbox(self, system_id, message_types)
        with self._lock:
            self._inboxes.append(box)
        return box

    def _remove_inbox(self, box: Inbox) -> None:
        with self._lock:
            if box in self._inboxes:
                self._inboxes.remove(box)

    def _read_loop(self, link: _Link) -> None:
        while not self._stop.is_set():
            try:
                batch = link.read()
            except Exception as error:  # a broken link must not kill the others; log and keep trying
                log.warning("reading %s failed: %s", link.url, error)
                time.sleep(_READ_POLL_S)
                continue
            for message, address in batch:
                self._dispatch(Received(message, link.index, time.monotonic(), address))

    def _dispatch(self, received: Received) -> None:
        message = received.message
        system_id = message.get_srcSystem()
        if system_id == self.settings.gcs_system_id:
            return
        kind = message.get_type()
        with self._lock:
            known = self._vehicles.get(system_id)
            if kind == "HEARTBEAT" and names_vehicle(message, known.component_id if known else None):
                self._vehicles[system_id] = VehicleEndpoint(system_id, message.get_srcComponent(),
                                                            received.link_index, received.address, message.type,
                                                            message.autopilot)
                self._vehicle_heard.notify_all()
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

    def _is_for_us(self, message) -> bool:
        """Addressed to us or broadcast: by system and by component, since another ground station may share
        our system id (e.g. 255) and its MISSION_REQUESTs must not be answered by us."""
        target_system = getattr(message, "target_system", 0)
        target_component = getattr(message, "target_component", 0)  # 0: MAV_COMP_ID_ALL
        return (target_system in (0, self.settings.gcs_system_id)
                and target_component in (0, self.settings.gcs_component_id))

    # -- vehicles ------------------------------------------------------------------------------------------

    def vehicles(self) -> dict[int, VehicleEndpoint]:
        with self._lock:
            return dict(self._vehicles)

    def wait_for_vehicles(self, system_ids: Iterable[int], timeout_s: float) -> dict[int, VehicleEndpoint]:
        """Endpoints of those of `system_ids` heard (HEARTBEAT) within timeout_s; missing ones are absent."""
        wanted = set(system_ids)
        deadline = time.monotonic() + timeout_s
        with self._lock:
            while not wanted <= set(self._vehicles):
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    break
                self._vehicle_heard.wait(remaining)
            return {sid: self._vehicles[sid] for sid in wanted if sid in self._vehicles}

    # -- sending -------------------------------------------------------------------------------------------

    def send(self, message, target_system: int | None = None) -> None:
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
            message = dialect.MAVLink_heartbeat_message(dialect.MAV_TYPE_GCS, dialect.MAV_AUTOPILOT_INVALID, 0, 0,
                                                        dialect.MAV_STATE_ACTIVE, 3)
            for link in self._links:
                link.send(message)
            self._stop.wait(self.settings.heartbeat_period_s)

    def statistics(self) -> list[LinkStatistics]:
        return [LinkStatistics(link.messages, link.rejected_signature, link.bad_data) for link in self._links]
