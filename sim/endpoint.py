"""UDP transport for the simulated autopilots: sockets, parsing, routing, signing checks, counters.

Each link is one UDP socket on the loopback (or a given) address serving a set of vehicles, as if
they sat behind one MAVLink router (`--mavlink`), or one vehicle each (`--port-per-vehicle`).
- `udpin:HOST:PORT` binds HOST:PORT (PORT 0 picks a free port) and, like a real vehicle, answers
  only peers it has heard a valid MAVLink message from (peers are forgotten after 30 s of silence).
- `udpout:HOST:PORT` binds an ephemeral port and always sends to HOST:PORT (plus any peer heard).
Every datagram is parsed on its own: bytes left over at its end are a truncated frame. Garbage,
wrong CRCs, bad or missing signatures, replayed signed frames, unknown message ids, messages for other
system ids or components are dropped and counted, never raised.

Signing (with a key): the link checks each frame's signature itself (sim.signing), and each vehicle
refuses replays per sender stream (system, component, link id), not per UDP address, so a captured
command sent again from anywhere is refused. Unsigned HEARTBEAT and RADIO_STATUS still pass, so that a
ground station can be discovered.
"""

from __future__ import annotations

import contextlib
import heapq
import itertools
import socket
from collections.abc import Iterable
from dataclasses import dataclass, fields
from typing import Protocol

from links.mavlink_dialect import get_dialect
from sim.errors import ConfigError
from sim.lossy_link import LossSettings, LossyLink
from sim.mavlink_message import MavlinkMessage
from sim.signing import Signature, signature_matches, signature_of
from sim.vehicle_link import AUTOPILOT_COMPONENT_ID, VehicleLink

PEER_TIMEOUT_S = 30.0
_MAX_DATAGRAMS_PER_POLL = 500
_UNSIGNED_ALLOWED_MESSAGE_IDS = frozenset({0, 109})  # HEARTBEAT, RADIO_STATUS: let peers be discovered

# An IPv4 UDP address, as the socket module gives and takes it.
Address = tuple[str, int]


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
    replayed: int = 0


@dataclass(frozen=True, slots=True)
class InputCounters:
    """What the endpoint received and refused. malformed = garbage + bad_crc + truncated + malformed_other.

    bad_signature counts commands that were unsigned or wrongly signed while signing is required; replayed
    counts correctly signed frames refused because their stream had already sent that timestamp or a newer one.
    """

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
    replayed: int

    @property
    def malformed(self) -> int:
        return self.garbage + self.bad_crc + self.truncated + self.malformed_other


class UdpLink:
    def __init__(
        self,
        spec: LinkSpec,
        vehicles: Iterable[VehicleLink],
        loss: LossSettings,
        stream: int,
        signing_key: bytes | None,
    ):
        self.spec = spec
        self.vehicles = {vehicle.system_id: vehicle for vehicle in vehicles}
        self.dialect = get_dialect()
        self._signing_key = signing_key
        # udpout sends to its given address whether or not it has heard from it.
        self._fixed_peer: Address | None = None if spec.mode == "udpin" else (spec.host, spec.port)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind((spec.host, spec.port) if spec.mode == "udpin" else (spec.host, 0))
        except OSError as error:
            self.sock.close()
            raise ConfigError(f"cannot bind UDP {spec.host}:{spec.port}: {error}") from error
        self.sock.setblocking(False)
        self.address: Address = self.sock.getsockname()
        # When each peer (UDP address) was last heard from, in wall seconds.
        self._peers: dict[Address, float] = {}
        # One parser for the link: each datagram is parsed on its own (the parser is reset after each), and
        # no security state lives in it, so nothing depends on which address a datagram came from.
        self._parser = self.dialect.MAVLink(None)
        self._parser.robust_parsing = True
        self._loss_out = LossyLink(loss, stream=2 * stream)
        self._loss_in = LossyLink(loss, stream=2 * stream + 1)
        # (release time, tie-break, sender, datagram); the sender is None for an outgoing datagram.
        self._delayed: list[tuple[float, int, Address | None, bytes]] = []
        self._tiebreak = itertools.count()
        self.counters = _Counters()

    @property
    def port(self) -> int:
        return self.address[1]

    def add_vehicle(self, vehicle: VehicleLink) -> None:
        """Serve one more vehicle from now on (a UAV that joins in flight)."""
        self.vehicles[vehicle.system_id] = vehicle

    def close(self) -> None:
        self.sock.close()

    # -- sending ------------------------------------------------------------------------------------------

    def transmit(self, frame: bytes, now_s: float) -> None:
        for delivery in self._loss_out.deliveries(frame, now_s):
            if delivery.release_time_s <= now_s:
                self._send_now(frame)
            else:
                heapq.heappush(self._delayed, (delivery.release_time_s, next(self._tiebreak), None, frame))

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
                    heapq.heappush(self._delayed, (delivery.release_time_s, next(self._tiebreak), address, datagram))
        while self._delayed and self._delayed[0][0] <= now_s:
            _release, _order, sender, datagram = heapq.heappop(self._delayed)
            if sender is None:
                self._send_now(datagram)
            else:
                self._receive(datagram, sender, now_s)
        for address in [a for a, heard_s in self._peers.items() if now_s - heard_s > PEER_TIMEOUT_S]:
            del self._peers[address]

    def next_delayed_s(self) -> float | None:
        return self._delayed[0][0] if self._delayed else None

    def _receive(self, datagram: bytes, address: Address, now_s: float) -> None:
        counters = self.counters
        counters.datagrams += 1
        parser = self._parser
        try:
            messages = parser.parse_buffer(datagram) or []
        except Exception:  # pymavlink raises for a few malformed inputs even in robust mode
            messages = []
            counters.malformed_other += 1
        if parser.buf_len() > 0:
            counters.truncated += 1
        _reset_parser(parser, self.dialect.HEADER_LEN_V1 + 2)
        for msg in messages:
            if self._classify_bad(msg):
                continue
            accepted, signature = self._check_signature(msg)
            if accepted and self._route(msg, signature, address, now_s):
                counters.messages += 1

    def _check_signature(self, msg: MavlinkMessage) -> tuple[bool, Signature | None]:
        """(accepted, the verified signature or None). Without a key everything is accepted unverified; with
        one, correctly signed frames are, and so are the unsigned discovery messages."""
        if self._signing_key is None:
            return True, None
        frame = msg.get_msgbuf()
        signature = signature_of(frame)
        if signature is not None and signature_matches(frame, self._signing_key):
            return True, signature
        if msg.get_msgId() in _UNSIGNED_ALLOWED_MESSAGE_IDS:
            return True, None
        self.counters.bad_signature += 1
        return False, None

    def _classify_bad(self, msg: MavlinkMessage) -> bool:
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

    def _route(self, msg: MavlinkMessage, signature: Signature | None, address: Address, now_s: float) -> bool:
        """Note the sender as a peer and hand the message to the vehicles it is for.

        False if it was refused as a replay (its sender is then not noted), True otherwise.
        """
        target_system = getattr(msg, "target_system", None)
        target_component = getattr(msg, "target_component", 0)
        targets: list[VehicleLink]
        if target_system is None:
            targets = []  # broadcasts such as a ground station's HEARTBEAT: only the peer is noted
        elif target_component not in (0, AUTOPILOT_COMPONENT_ID) or (
            target_system != 0 and target_system not in self.vehicles
        ):
            targets = []
            self.counters.foreign_target += 1
        elif target_system == 0:
            targets = list(self.vehicles.values())
        else:
            targets = [self.vehicles[target_system]]
        if targets and signature is not None:
            targets = _not_replayed(msg, signature, targets)
            if not targets:
                self.counters.replayed += 1
                return False
        # Noted before the vehicles answer, so that the reply to a first message reaches its sender.
        self._peers[address] = now_s
        if not targets:
            return True
        handled = False
        for vehicle in targets:
            try:
                handled = vehicle.handle(msg, now_s) or handled
            except Exception:  # a field value no handler anticipated: count it, keep flying
                self.counters.handler_errors += 1
                handled = True
        if not handled:
            self.counters.not_handled += 1
        return True

    def snapshot_counters(self) -> InputCounters:
        return InputCounters(**{f.name: getattr(self.counters, f.name) for f in fields(_Counters)})


def _not_replayed(msg: MavlinkMessage, signature: Signature, targets: list[VehicleLink]) -> list[VehicleLink]:
    """The targets whose own replay state admits this verified signed frame (and records it)."""
    source_system, source_component = msg.get_srcSystem(), msg.get_srcComponent()
    return [
        vehicle
        for vehicle in targets
        if vehicle.replay_guard is None or vehicle.replay_guard.admit(source_system, source_component, signature)
    ]


class _ParserBuffer(Protocol):
    """The buffer state of pymavlink's MAVLink parser, which _reset_parser clears."""

    buf: bytearray
    buf_index: int
    expected_length: int
    have_prefix_error: bool


def _reset_parser(parser: _ParserBuffer, initial_expected_length: int) -> None:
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
