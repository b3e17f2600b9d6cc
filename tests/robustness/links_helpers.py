"""Helpers for the links robustness tests: simulators with chosen ids and keys, missions for them, a vehicle
that talks but will not listen, a spoofer, and a generator of mutated MAVLink frames. Loopback only."""

from __future__ import annotations

import contextlib
import threading
import time

import numpy as np

from gcs.core.config import Settings
from links.geodesy import GeodeticPoint, LocalFrame
from links.mavlink_dialect import get_dialect, get_mavutil
from links.mission_encoding import EncodingOptions, encode_path
from planner.path import Path, Pose
from sim.config import SimConfig
from sim.lossy_link import LossSettings
from sim.scenario import parse_scenario
from sim.simulator import SimulatorProcess
from tests.links.path_fixtures import random_path
from tests.links.sim_fixtures import ORIGIN, swarm_scenario
from tests.links.udp_helpers import BackgroundPeer

FRAME = LocalFrame(GeodeticPoint(ORIGIN["lat_deg"], ORIGIN["lon_deg"], ORIGIN["alt_m"]))
GRID_SPACING_M = 5000.0


def grid_east_north_m(system_id: int) -> tuple[float, float]:
    """Where the simulated UAV with this id starts: a 6-wide grid of 5 km cells, by id."""
    index = system_id - 1
    return GRID_SPACING_M * (index % 6), GRID_SPACING_M * (index // 6)


def scenario_for(uav_ids) -> dict:
    """tests.links.sim_fixtures' swarm, with the UAV ids chosen (each placed on the grid by its id)."""
    document = swarm_scenario(0)
    document["uavs"] = [
        {"id": sid, "east_m": grid_east_north_m(sid)[0], "north_m": grid_east_north_m(sid)[1], "heading_deg": 45.0}
        for sid in uav_ids
    ]
    return document


@contextlib.contextmanager
def simulator(
    uav_ids,
    *,
    mother_system_id: int = 250,
    signing_key: bytes | None = None,
    link_url: str = "udpin:127.0.0.1:0",
    drop_fraction: float = 0.0,
    seed: int = 0,
):
    """The project's simulator flying these UAV ids and a mother, on loopback."""
    config = SimConfig(
        parse_scenario(scenario_for(uav_ids)),
        link_urls=(link_url,),
        mother_system_id=mother_system_id,
        signing_key=signing_key,
        loss=LossSettings(drop_fraction=drop_fraction, seed=seed),
        start_utc_s=1_700_000_000.0,
    )
    with SimulatorProcess(config) as process:
        yield process


def missions_for(uav_ids, seed: int, segment_count: int = 5) -> dict:
    """A random arc-profile mission per UAV, starting at its grid position (seeded)."""
    rng = np.random.default_rng(seed)
    missions = {}
    for sid in uav_ids:
        shape = random_path(rng, segment_count=segment_count)
        east_m, north_m = grid_east_north_m(sid)
        path = Path(Pose(east_m, north_m, shape.start.heading_rad), shape.segments)
        missions[sid] = encode_path(path, FRAME, EncodingOptions(speed_m_s=100.0)).items
    return missions


def service_settings(**values) -> Settings:
    """gcs Settings for a VehicleLink in a test, independent of the RECOVERY_* environment."""
    values.setdefault("mother_system_id", 250)
    return Settings(_env_file=None, **values)


class ChattyDeafVehicle(BackgroundPeer):
    """A pymavlink vehicle on udpout to a ground station that sends HEARTBEAT and MISSION_CURRENT many times a
    second (as autopilots stream it) and ignores the first `ignore_counts` MISSION_COUNTs (None: all of them).
    After that it takes the mission as the protocol says: requests every item in order, then ACCEPTED."""

    def __init__(self, gcs_port: int, system_id: int, ignore_counts: int | None, chatter_period_s: float = 0.05):
        self.connection = get_mavutil().mavlink_connection(
            f"udpout:127.0.0.1:{gcs_port}", source_system=system_id, source_component=1
        )
        self.mav = self.connection.mav
        self.ignore_counts = ignore_counts
        self.chatter_period_s = chatter_period_s
        self.counts_received = 0
        self.mission_current_sent = 0
        self.items: dict[int, object] = {}
        self.accepted = threading.Event()
        self._expected = 0
        super().__init__(f"chatty-deaf-{system_id}")

    def _close(self) -> None:
        self.connection.close()

    def _run(self) -> None:
        next_chatter_s = 0.0
        while not self._stop.is_set():
            now_s = time.monotonic()
            if now_s >= next_chatter_s:
                next_chatter_s = now_s + self.chatter_period_s
                self.mav.heartbeat_send(1, 3, 0, 0, 4)  # fixed wing, ArduPilot, active
                self.mav.mission_current_send(0)
                self.mission_current_sent += 1
            message = self.connection.recv_match(blocking=True, timeout=0.01)
            if message is not None:
                self._handle(message)

    def _handle(self, message) -> None:
        kind = message.get_type()
        if kind == "MISSION_COUNT":
            self.counts_received += 1
            if self.ignore_counts is None or self.counts_received <= self.ignore_counts:
                return
            self._expected = message.count
            self.items = {}
            self.mav.mission_request_int_send(255, 190, 0, 0)
        elif kind == "MISSION_ITEM_INT" and self._expected:
            self.items[message.seq] = message
            if len(self.items) == self._expected:
                self._expected = 0
                self.mav.mission_ack_send(255, 190, 0, 0)
                self.accepted.set()
            else:
                self.mav.mission_request_int_send(255, 190, len(self.items), 0)


class Spoofer:
    """Sends, from its own loopback socket, HEARTBEATs and positions claiming to be `system_id`."""

    def __init__(self, port: int, system_id: int, lat_deg: float = 10.0, lon_deg: float = 10.0):
        self.connection = get_mavutil().mavlink_connection(
            f"udpout:127.0.0.1:{port}", source_system=system_id, source_component=1
        )
        self.lat_deg = lat_deg
        self.lon_deg = lon_deg
        self.sent = 0

    def send_once(self) -> None:
        mav = self.connection.mav
        mav.heartbeat_send(1, 3, 0, 0, 4)  # fixed wing, ArduPilot: it claims to be an autopilot
        mav.global_position_int_send(
            int(time.monotonic() * 1000) % 2**32,
            round(self.lat_deg * 1e7),
            round(self.lon_deg * 1e7),
            500_000,
            100_000,
            1000,
            0,
            0,
            9000,
        )
        self.sent += 2

    def send_for(self, seconds: float, period_s: float = 0.02, during=None) -> None:
        """Spoof for `seconds` (bounded), calling `during()` after each burst (e.g. to sample telemetry)."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.send_once()
            if during is not None:
                during()
            time.sleep(period_s)

    def close(self) -> None:
        self.connection.close()

    def __enter__(self) -> Spoofer:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()


# -- fuzzing -------------------------------------------------------------------------------------------------

MUTATIONS = (
    "bit flips",
    "truncated",
    "wrong CRC",
    "wrong length",
    "spoofed id",
    "garbage",
    "two frames, one cut",
    "v1 frame",
    "unknown message id",
)


def _valid_frame(rng: np.random.Generator, system_id: int) -> bytes:
    """A well-formed MAVLink 2 frame from `system_id` of a type the ground side acts on."""
    d = get_dialect()
    sender = d.MAVLink(None, srcSystem=system_id, srcComponent=1)
    sender.seq = int(rng.integers(0, 256))
    choice = int(rng.integers(0, 6))
    if choice == 0:
        message = d.MAVLink_heartbeat_message(1, 3, 0, 0, 4, 3)
    elif choice == 1:
        message = d.MAVLink_global_position_int_message(
            int(rng.integers(0, 2**32)),
            int(rng.integers(-900_000_000, 900_000_000)),
            int(rng.integers(-1_800_000_000, 1_800_000_000)),
            int(rng.integers(-(2**31), 2**31)),
            int(rng.integers(-(2**31), 2**31)),
            int(rng.integers(-(2**15), 2**15)),
            int(rng.integers(-(2**15), 2**15)),
            int(rng.integers(-(2**15), 2**15)),
            int(rng.integers(0, 2**16)),
        )
    elif choice == 2:
        message = d.MAVLink_system_time_message(int(rng.integers(0, 2**63)), int(rng.integers(0, 2**32)))
    elif choice == 3:
        message = d.MAVLink_mission_current_message(int(rng.integers(0, 2**16)))
    elif choice == 4:
        message = d.MAVLink_mission_request_int_message(255, 190, int(rng.integers(0, 2**16)), 0)
    else:
        text = bytes(rng.integers(0, 256, int(rng.integers(1, 50)), dtype=np.uint8))
        message = d.MAVLink_statustext_message(int(rng.integers(0, 256)), text)
    return bytes(message.pack(sender))


def mutated_frame(rng: np.random.Generator, kind: str, spoofed_ids, foreign_ids) -> bytes:
    """One hostile datagram of the given MUTATIONS kind. `spoofed_ids` are real vehicles' ids (sent from the
    wrong address); `foreign_ids` are ids the link must not admit."""
    ids = list(spoofed_ids) + list(foreign_ids)
    frame = bytearray(_valid_frame(rng, int(rng.choice(ids))))
    if kind == "bit flips":
        for _ in range(int(rng.integers(1, 4))):
            position = int(rng.integers(0, len(frame)))
            frame[position] ^= 1 << int(rng.integers(0, 8))
    elif kind == "truncated":
        frame = frame[: int(rng.integers(1, len(frame)))]
    elif kind == "wrong CRC":
        frame[-1] ^= 0xFF
    elif kind == "wrong length":
        frame[1] = (frame[1] + int(rng.integers(1, 255))) % 256
    elif kind == "spoofed id":
        pass  # valid, CRC and all: only the address (or the id itself) gives it away
    elif kind == "garbage":
        frame = bytearray(rng.integers(0, 256, int(rng.integers(1, 300)), dtype=np.uint8))
        if rng.uniform() < 0.5:
            frame[0] = 0xFD  # looks like the start of a frame
    elif kind == "two frames, one cut":
        second = _valid_frame(rng, int(rng.choice(ids)))
        frame = frame[: int(rng.integers(1, len(frame)))] + bytearray(second)
    elif kind == "v1 frame":
        d = get_dialect()
        sender = d.MAVLink(None, srcSystem=int(rng.choice(ids)), srcComponent=1)
        sender.WIRE_PROTOCOL_VERSION = "1.0"
        frame = bytearray(d.MAVLink_heartbeat_message(1, 3, 0, 0, 4, 3).pack(sender, force_mavlink1=True))
        if rng.uniform() < 0.5:
            frame[int(rng.integers(0, len(frame)))] ^= 0x10
    elif kind == "unknown message id":
        frame[7], frame[8], frame[9] = 0xEE, 0xEE, 0x0E  # no such message in any dialect
    return bytes(frame)
