"""Test helpers: free loopback ports, a seeded lossy UDP proxy, and a small pymavlink fake vehicle.

The fake vehicle is a unit-test helper for protocol corner cases (legacy requests, refusals, requests
out of order); the real proofs run against MAVSDK's MissionRawServer and the project's simulator.
"""

from __future__ import annotations

import contextlib
import select
import socket
import threading
import time
from typing import Self

import numpy as np

from links.mavlink_dialect import get_mavutil


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def free_tcp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


class BackgroundPeer:
    """A test peer whose `_run` loop serves on a daemon thread for as long as it is used as a context manager;
    `_run` returns once `_stop` is set, is waited for at most 2 s, and then `_close` releases its sockets."""

    def __init__(self, thread_name: str):
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=thread_name, daemon=True)

    def __enter__(self) -> Self:
        self._thread.start()
        return self

    def __exit__(self, *exc_info) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self._close()

    def _run(self) -> None:
        raise NotImplementedError

    def _close(self) -> None:
        raise NotImplementedError


class LossyUdpProxy(BackgroundPeer):
    """Vehicles send to `port`; each vehicle address gets its own socket towards the ground station at
    `gcs_port`, so the ground station sees one peer per vehicle. Each datagram, either way, is dropped
    with probability `drop_fraction` (seeded)."""

    def __init__(self, gcs_port: int, drop_fraction: float, seed: int = 0):
        self.gcs_address = ("127.0.0.1", gcs_port)
        self.drop_fraction = drop_fraction
        self._rng = np.random.default_rng(seed)
        self._vehicle_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._vehicle_side.bind(("127.0.0.1", 0))
        self.port = self._vehicle_side.getsockname()[1]
        self._towards_gcs: dict[tuple, socket.socket] = {}
        self._vehicle_of: dict[socket.socket, tuple] = {}
        self.forwarded = 0
        self.dropped = 0
        super().__init__("lossy-proxy")

    def _close(self) -> None:
        for sock in [self._vehicle_side, *self._towards_gcs.values()]:
            sock.close()

    def _keep(self) -> bool:
        keep = self._rng.uniform() >= self.drop_fraction
        self.forwarded += keep
        self.dropped += not keep
        return keep

    def _run(self) -> None:
        while not self._stop.is_set():
            sockets = [self._vehicle_side, *self._towards_gcs.values()]
            readable, _, _ = select.select(sockets, [], [], 0.05)
            for sock in readable:
                with contextlib.suppress(OSError):
                    data, address = sock.recvfrom(65535)
                    if sock is self._vehicle_side:
                        upstream = self._towards_gcs.get(address)
                        if upstream is None:
                            upstream = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                            upstream.bind(("127.0.0.1", 0))
                            self._towards_gcs[address] = upstream
                            self._vehicle_of[upstream] = address
                        if self._keep():
                            upstream.sendto(data, self.gcs_address)
                    elif self._keep():
                        self._vehicle_side.sendto(data, self._vehicle_of[sock])


class FakeVehicle(BackgroundPeer):
    """A minimal vehicle on udpout to a ground station: heartbeat, position, and the vehicle side of the
    mission protocol with switchable misbehaviour."""

    def __init__(
        self,
        gcs_port: int,
        system_id: int,
        *,
        legacy_requests: bool = False,
        refuse_with: int | None = None,
        request_order: str = "in order",
        signing_key: bytes | None = None,
        position=(47.3977, 8.5456),
        heartbeat_period_s: float = 0.2,
        send_final_ack: bool = True,
        stale_ack_after_first_item: bool = False,
        home_in_item_0: tuple[float, float, float] | None = None,
        arduplane_loiter_radii: bool = False,
        refuse_download_with: int | None = None,
        refuse_download_at_item: int | None = None,
    ):
        mavutil = get_mavutil()
        self.connection = mavutil.mavlink_connection(
            f"udpout:127.0.0.1:{gcs_port}", source_system=system_id, source_component=1
        )
        if signing_key is not None:
            self.connection.setup_signing(signing_key, sign_outgoing=True)
        self.mav = self.connection.mav
        self.system_id = system_id
        self.legacy_requests = legacy_requests
        self.refuse_with = refuse_with
        self.request_order = request_order
        self.position = position
        self.heartbeat_period_s = heartbeat_period_s
        self.send_final_ack = send_final_ack
        # A late MISSION_ACK ACCEPTED of an earlier transfer, arriving once this one has begun (a loaded link).
        self.stale_ack_after_first_item = stale_ack_after_first_item
        # As ArduPilot: item 0 holds this home (lat deg, lon deg, alt m AMSL) whatever was uploaded there.
        self.home_in_item_0 = home_in_item_0
        # As ArduPlane's AP_Mission: loiter radii stored as whole metres up to 255 m, in 10 m steps above.
        self.arduplane_loiter_radii = arduplane_loiter_radii
        # Answer a download with this error MISSION_ACK: at the list request, or at the request for an item.
        self.refuse_download_with = refuse_download_with
        self.refuse_download_at_item = refuse_download_at_item
        self.items: list = []
        self.current = 0
        self.custom_mode = 0
        self._staging: dict[int, object] = {}
        self._expected = 0
        super().__init__(f"fake-vehicle-{system_id}")

    def _close(self) -> None:
        self.connection.close()

    def _request(self, seq: int) -> None:
        self._last_request_s = time.monotonic()
        if self.legacy_requests:
            self.mav.mission_request_send(255, 190, seq, 0)
        else:
            self.mav.mission_request_int_send(255, 190, seq, 0)

    def _next_missing(self) -> int | None:
        missing = [seq for seq in range(self._expected) if seq not in self._staging]
        if not missing:
            return None
        return missing[-1] if self.request_order == "reversed" else missing[0]

    def _run(self) -> None:
        last_beat = 0.0
        self._last_request_s = 0.0
        while not self._stop.is_set():
            now = time.monotonic()
            if now - last_beat > self.heartbeat_period_s:
                last_beat = now
                self.mav.heartbeat_send(1, 3, 1, self.custom_mode, 4)  # fixed wing, ArduPilot
                self.mav.global_position_int_send(
                    int(now * 1000) % 2**32,
                    round(self.position[0] * 1e7),
                    round(self.position[1] * 1e7),
                    500000,
                    100000,
                    1000,
                    0,
                    0,
                    9000,
                )
                self.mav.system_time_send(1_700_000_000_000_000, int(now * 1000) % 2**32)
            if self._expected and now - self._last_request_s > 0.25:
                missing = self._next_missing()
                if missing is not None:
                    self._request(missing)
            message = self.connection.recv_match(blocking=True, timeout=0.02)
            if message is None:
                continue
            self._handle(message)

    def _stored(self, seq: int, item):
        if seq == 0 and self.home_in_item_0 is not None:
            lat_deg, lon_deg, alt_m = self.home_in_item_0
            home = self.mav.mission_item_int_encode(
                255, 190, 0, 0, 16, 0, 1, 0.0, 0.0, 0.0, 0.0, round(lat_deg * 1e7), round(lon_deg * 1e7), alt_m, 0
            )
            return home  # MAV_FRAME_GLOBAL, absolute altitude: ArduPilot's home
        if self.arduplane_loiter_radii and item.command == 18:
            radius_m = abs(item.param3)
            # AP_Mission truncates to a uint8 of metres, or of tens of metres above 255 m.
            stored_m = float(int(radius_m)) if radius_m <= 255 else 10.0 * min(255, int(radius_m * 0.1))
            item.param3 = -stored_m if item.param3 < 0 else stored_m
        return item

    def _handle(self, message) -> None:
        kind = message.get_type()
        if kind == "MISSION_COUNT":
            if self.refuse_with is not None:
                self.mav.mission_ack_send(255, 190, self.refuse_with, 0)
                return
            self._expected = message.count
            self._staging = {}
            if message.count == 0:
                self.items = []
                self.mav.mission_ack_send(255, 190, 0, 0)
            else:
                self._request(self._next_missing())
        elif kind in ("MISSION_ITEM_INT", "MISSION_ITEM") and self._expected:
            if self.stale_ack_after_first_item and not self._staging:
                self.mav.mission_ack_send(255, 190, 0, 0)
            self._staging[message.seq] = message
            missing = self._next_missing()
            if missing is None:
                self.items = [self._stored(seq, self._staging[seq]) for seq in range(self._expected)]
                self._expected = 0
                if self.send_final_ack:
                    self.mav.mission_ack_send(255, 190, 0, 0)
            else:
                self._request(missing)
        elif kind == "MISSION_REQUEST_LIST":
            if self.refuse_download_with is not None and self.refuse_download_at_item is None:
                self.mav.mission_ack_send(255, 190, self.refuse_download_with, 0)
            else:
                self.mav.mission_count_send(255, 190, len(self.items), 0)
        elif (
            kind == "MISSION_REQUEST_INT"
            and self.refuse_download_with is not None
            and message.seq == self.refuse_download_at_item
        ):
            self.mav.mission_ack_send(255, 190, self.refuse_download_with, 0)
        elif kind == "MISSION_REQUEST_INT" and message.seq < len(self.items):
            item = self.items[message.seq]
            x, y = (
                (item.x, item.y)
                if item.get_type() == "MISSION_ITEM_INT"
                else (
                    round(item.x * 1e7) if item.command != 178 else int(item.x),
                    round(item.y * 1e7) if item.command != 178 else int(item.y),
                )
            )
            self.mav.mission_item_int_send(
                255,
                190,
                message.seq,
                item.frame,
                item.command,
                0,
                item.autocontinue,
                item.param1,
                item.param2,
                item.param3,
                item.param4,
                x,
                y,
                item.z,
                0,
            )
        elif kind == "MISSION_SET_CURRENT":
            self.current = message.seq
            self.mav.mission_current_send(self.current)
        elif kind == "COMMAND_LONG" and message.command == 176:
            self.custom_mode = int(message.param2)
            self.mav.command_ack_send(176, 0)
