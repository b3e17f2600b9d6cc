"""Helpers for the simulator's robustness tests: a simulator on a free loopback port, raw UDP ground
stations that build (and sign) their own frames, and bounded waits.

The raw station is deliberately not a mavutil connection: the tests need the exact bytes of each frame,
to capture, replay and mutate them.
"""

from __future__ import annotations

import contextlib
import socket
import time
from collections.abc import Callable, Iterator

from links.mavlink_dialect import get_dialect
from sim.config import SimConfig
from sim.scenario import parse_scenario
from sim.signing import signing_timestamp_now
from sim.simulator import SimulatorProcess
from tests.sim.helpers import GCS_COMPONENT_ID, GCS_SYSTEM_ID, scenario_document

SIGNING_KEY = bytes(range(100, 132))


@contextlib.contextmanager
def running_sim(uav_count: int = 1, **overrides) -> Iterator[SimulatorProcess]:
    """A simulator (udpin on a free loopback port) with UAVs 1..uav_count, stopped on exit."""
    uavs = tuple((uav_id, 300.0 * uav_id, 0.0, 0.0) for uav_id in range(1, uav_count + 1))
    overrides.setdefault("link_urls", ("udpin:127.0.0.1:0",))
    overrides.setdefault("start_utc_s", 1_700_000_000.0)
    config = SimConfig(parse_scenario(scenario_document(uavs=uavs)), **overrides)
    process = SimulatorProcess(config).start()
    try:
        yield process
    finally:
        process.stop()


class RawStation:
    """A ground station on its own UDP socket that packs its own frames, optionally signed.

    `link_id` and `initial_timestamp` set the signing stream, as the MAVLink signing spec defines it:
    (system id, component id, link id), with a timestamp in 10 us ticks since 2015.
    """

    def __init__(
        self,
        port: int,
        signing_key: bytes | None = None,
        link_id: int = 0,
        initial_timestamp: int | None = None,
        system_id: int = GCS_SYSTEM_ID,
        component_id: int = GCS_COMPONENT_ID,
    ):
        self.dialect = get_dialect()
        self.address = ("127.0.0.1", port)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.05)
        self.encoder = self.dialect.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        if signing_key is not None:
            self.encoder.signing.secret_key = signing_key
            self.encoder.signing.sign_outgoing = True
            self.encoder.signing.link_id = link_id
            self.encoder.signing.timestamp = signing_timestamp_now() if initial_timestamp is None else initial_timestamp
        self._parser = self.dialect.MAVLink(None)
        self._parser.robust_parsing = True

    def frame(self, message) -> bytes:
        """The exact bytes this station would send for `message` (signed with the next timestamp)."""
        return bytes(message.pack(self.encoder))

    def send_frame(self, frame: bytes) -> None:
        self.sock.sendto(frame, self.address)

    def send(self, message) -> bytes:
        frame = self.frame(message)
        self.send_frame(frame)
        return frame

    def heartbeat(self) -> bytes:
        d = self.dialect
        return self.send(d.MAVLink_heartbeat_message(d.MAV_TYPE_GCS, d.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3))

    def command_long(self, target: int, command: int, *params: float) -> bytes:
        values = [float(p) for p in params] + [0.0] * (7 - len(params))
        return self.send(self.dialect.MAVLink_command_long_message(target, 1, command, 0, *values))

    def drain(self) -> None:
        """Forget whatever has arrived so far."""
        with contextlib.suppress(OSError):
            while True:
                self.sock.recv(65535)

    def wait_for(self, condition: Callable, timeout_s: float) -> object | None:
        """The first received message for which condition(msg) holds, or None after timeout_s."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                datagram = self.sock.recv(65535)
            except TimeoutError:
                continue
            for msg in self._parser.parse_buffer(datagram) or []:
                if msg.get_type() != "BAD_DATA" and condition(msg):
                    return msg
        return None

    def close(self) -> None:
        self.sock.close()


def wait_until(condition: Callable[[], bool], timeout_s: float, period_s: float = 0.02) -> bool:
    """Poll condition() until it holds (True) or timeout_s passes (False)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(period_s)
    return condition()
