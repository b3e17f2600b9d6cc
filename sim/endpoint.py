"""UDP transport for the simulated autopilots: sockets, parsing, routing, signing checks, counters.

Each link is one UDP socket on the loopback (or a given) address serving a set of vehicles, as if
they sat behind one MAVLink router (`--mavlink`), or one vehicle each (`--port-per-vehicle`).
- `udpin:HOST:PORT` binds HOST:PORT (PORT 0 picks a free port) and, like a real vehicle, answers
  only peers it has heard a valid MAVLink message from (peers are forgotten after 30 s of silence).
- `udpout:HOST:PORT` binds an ephemeral port and always sends to HOST:PORT (plus any peer heard).
Every datagram is parsed on its own: bytes left over at its end are a truncated frame. Garbage,
wrong CRCs, bad or missing signatures, unknown message ids, messages for other system ids or
components are dropped and counted, never raised.
"""

from __future__ import annotations

import contextlib
import heapq
import itertools
import socket
from collections.abc import Iterable
from dataclasses import dataclass, fields

from links.mavlink_dialect import get_dialect
from sim.errors import ConfigError
from sim.lossy_link import LossSettings, LossyLink
from sim.vehicle_link import AUTOPILOT_COMPONENT_ID, VehicleLink, signing_timestamp_now

PEER_TIMEOUT_S = 30.0
_MAX_DATAGRAMS_PER_POLL = 500
_UNSIGNED_ALLOWED_MESSAGE_IDS = frozenset({0, 109})  # HEARTBEAT, RADIO_STATUS: let peers be discovered


@dataclass(frozen=True, slots=True)
class LinkSpec:
    mode: str  # "udpin" or "udpout"
    host: str
    port: int

    @staticmethod
    def parse(url: str) -> LinkSpec:
        """'udpin:127.0.0.1:14560', 'udpout:127.0.0.1:14550' (also with '://')."""
        text = url.replace("://", ":")
        parts = text.split(":")
        if len(parts) != 3 or parts[0] not in ("udpin", "udpout"):
            raise ConfigError(f"MAVLink URL {url!r} must look like udpin:HOST:PORT or udpout:HOST:PORT")
        try:
            port = int(parts[2])
        except ValueError as error:
            raise ConfigError(f"MAVLink URL {url!r}: port {parts[2]!r} is not a number") from error
        if not 0 <= port <= 65535 or (parts[0] == "udpout" and port == 0):
            raise ConfigError(f"MAVLink URL {url!r}: port out of range")
        return LinkSpec(parts[0], parts[1], port)


@dataclass(slots=True)
class _Counters:
    datagrams: int = 0
    messages: int = 0
    garbage: int = 0
    bad_crc: int = 0
    bad_signature: int = 0
    truncated: int = 0
    malformed_other: int = 0
    unknown_message: int = 0
    foreign_target: int = 0
    not_handled: int = 0
    handler_errors: int = 0


@dataclass(frozen=True, slots=True)
class InputCounters:
    """What the endpoint received and refused. malformed = garbage + bad_crc + truncated + malformed_other."""

    datagrams: int
    messages: int
    garbage: int
    bad_crc: int
    bad_signature: int
    truncated: int
    malformed_other: int
    unknown_message: int
    foreign_target: int
    not_handled: int
    handler_errors: int

    @property
    def malformed(self) -> int:
        return self.garbage + self.bad_crc + self.truncated + self.malformed_other


class _Peer:
    def __init__(self, parser, heard_s: float):
        self.parser = parser
        self.heard_s = heard_s


class UdpLink:
    def __init__(self, spec: LinkSpec, vehicles: Iterable[VehicleLink], loss: LossSettings, stream: int,
                 signing_key: bytes | None):
        self.spec = spec
        self.vehicles = {vehicle.system_id: vehicle for vehicle in vehicles}
        self.dialect = get_dialect()
        self._signing_key = signing_key
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            if spec.mode == "udpin":
                self.sock.bind((spec.host, spec.port))
                self._fixed_peer = None
            else:
                self.sock.bind((spec.host, 0))
                self._fixed_peer = (spec.host, spec.port)
        except OSError as error:
            self.sock.close()
            raise ConfigError(f"cannot bind UDP {spec.host}:{spec.port}: {error}") from error
        self.sock.setblocking(False)
        self.address = self.sock.getsockname()
        self._peers: dict[tuple, _Peer] = {}
        self._loss_out = LossyLink(loss, stream=2 * stream)
        self._loss_in = LossyLink(loss, stream=2 * stream + 1)
        self._delayed: list[tuple[float, int, str, tuple | None, bytes]] = []
        self._tiebreak = itertools.count()
        self.counters = _Counters()

    @property
    def port(self) -> int:
        return self.address[1]

    def close(self) -> None:
        self.sock.close()

    # -- sending ------------------------------------------------------------------------------------------

    def transmit(self, frame: bytes, now_s: float) -> None:
        for delivery in self._loss_out.deliveries(frame, now_s):
            if delivery.release_time_s <= now_s:
                self._send_now(frame)
            else:
                heapq.heappush(self._delayed, (delivery.release_time_s, next(self._tiebreak), "out", None, frame))

    def _send_now(self, frame: bytes) -> None:
        destinations = list(self._peers)
        if self._fixed_peer is not None and self._fixed_peer not in self._peers:
            destinations.append(self._fixed_peer)
        for address in destinations:
            # A peer that went away (ICMP unreachable) must not stop the others.
            with contextlib.suppress(OSError):
                self.sock.sendto(frame, address)

    # -- receiving ----------------------------------------------------------------------------------------

    def poll(self, now_s: float) -> None:
        """Read what is waiting (bounded), release delayed datagrams, forget silent peers."""
        for _ in range(_MAX_DATAGRAMS_PER_POLL):
            try:
                datagram, address = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                continue  # e.g. ECONNREFUSED reported for an earlier send; keep reading
            for delivery in self._loss_in.deliveries(datagram, now_s):
                if delivery.release_time_s <= now_s:
                    self._receive(datagram, address, now_s)
                else:
                    heapq.heappush(self._delayed,
                                   (delivery.release_time_s, next(self._tiebreak), "in", address, datagram))
        while self._delayed and self._delayed[0][0] <= now_s:
            _release, _order, direction, address, datagram = heapq.heappop(self._delayed)
            if direction == "out":
                self._send_now(datagram)
            else:
                self._receive(datagram, address, now_s)
        for address in [a for a, peer in self._peers.items() if now_s - peer.heard_s > PEER_TIMEOUT_S]:
            del self._peers[address]

    def next_delayed_s(self) -> float | None:
        return self._delayed[0][0] if self._delayed else None

    def _parser_for(self, address) -> object:
        peer = self._peers.get(address)
        if peer is not None:
            return peer.parser
        parser = self.dialect.MAVLink(None)
        parser.robust_parsing = True
        if self._signing_key is not None:
            parser.signing.secret_key = self._signing_key
            parser.signing.timestamp = signing_timestamp_now()
            parser.signing.allow_unsigned_callback = (
                lambda _mav, message_id: message_id in _UNSIGNED_ALLOWED_MESSAGE_IDS)
        return parser

    def _receive(self, datagram: bytes, address, now_s: float) -> None:
        counters = self.counters
        counters.datagrams += 1
        parser = self._parser_for(address)
        try:
            messages = parser.parse_buffer(datagram) or []
        except Exception:  # pymavlink raises for a few malformed inputs even in robust mode
            messages = []
            counters.malformed_other += 1
        if parser.buf_len() > 0:
            counters.truncated += 1
        _reset_parser(parser, self.dialect.HEADER_LEN_V1 + 2)
        valid = False
        for msg in messages:
            if self._classify_bad(msg):
                continue
            valid = True
            counters.messages += 1
            self._route(msg, now_s)
        if valid:
            peer = self._peers.get(address)
            if peer is None:
                self._peers[address] = _Peer(parser, now_s)
            else:
                peer.heard_s = now_s

    def _classify_bad(self, msg) -> bool:
        counters = self.counters
        kind = msg.get_type()
        if kind == "BAD_DATA":
            reason = str(getattr(msg, "reason", ""))
            if "signature" in reason.lower():
                counters.bad_signature += 1
            elif "CRC" in reason:
                counters.bad_crc += 1
            elif "prefix" in reason.lower():
                counters.garbage += 1
            else:
                counters.malformed_other += 1
            return True
        if kind.startswith("UNKNOWN"):
            counters.unknown_message += 1
            return True
        if msg.get_srcSystem() in self.vehicles:
            counters.foreign_target += 1  # our own frames looped back by a router: not a command
            return True
        return False

    def _route(self, msg, now_s: float) -> None:
        target_system = getattr(msg, "target_system", None)
        if target_system is None:
            return  # broadcasts such as a ground station's HEARTBEAT: the peer is noted, nothing to do
        target_component = getattr(msg, "target_component", 0)
        if target_system == 0:
            targets = list(self.vehicles.values())
        elif target_system in self.vehicles:
            targets = [self.vehicles[target_system]]
        else:
            self.counters.foreign_target += 1
            return
        if target_component not in (0, AUTOPILOT_COMPONENT_ID):
            self.counters.foreign_target += 1
            return
        handled = False
        for vehicle in targets:
            try:
                handled = vehicle.handle(msg, now_s) or handled
            except Exception:  # a field value no handler anticipated: count it, keep flying
                self.counters.handler_errors += 1
                handled = True
        if not handled:
            self.counters.not_handled += 1

    def snapshot_counters(self) -> InputCounters:
        return InputCounters(**{f.name: getattr(self.counters, f.name) for f in fields(_Counters)})


def _reset_parser(parser, initial_expected_length: int) -> None:
    """Drop a partial frame left at the end of a datagram, so it cannot swallow the next datagram.

    pymavlink has no public reset; these are the fields its MAVLink.__init__ sets for an empty buffer.
    """
    parser.buf = bytearray()
    parser.buf_index = 0
    parser.expected_length = initial_expected_length
    parser.have_prefix_error = False


def sum_counters(counters: Iterable[InputCounters]) -> InputCounters:
    counters = list(counters)
    return InputCounters(**{f.name: sum(getattr(c, f.name) for c in counters) for f in fields(InputCounters)})
