"""The service's link to the fleet, its one adapter to links/: MAVLink connections, the telemetry registry,
mission transfers, and a recorder of position tracks and capture reports for execution tracking. (Not to be
confused with sim.vehicle_link, the simulated vehicles' side of MAVLink.)

Everything the rest of gcs/ needs from the MAVLink links goes through here (encoding is services/missions.py's).
Upload results and progress are links' own values (links.mission_upload), used as they are rather than copied
into look-alikes.

Vehicle time: a vehicle's clock is its UTC from SYSTEM_TIME (utc at boot) plus the time_boot_ms of each
message. Capture reports (STATUSTEXT) carry no timestamp, so their vehicle time is extrapolated from the
vehicle's latest position timestamp at the vehicle clock's observed rate against the ground's monotonic
clock (1 for a real aircraft, the speedup for a fast SITL).

Spoofing with signing off: with RECOVERY_UAV_SYSTEM_IDS set, only those ids and the mothers' are heard at
all (links drops every other id before the registry, the mission target addresses and the transfers). A
vehicle's address is sticky while it is alive (links.connection), and a vehicle unheard for
`vehicle_expiry_s` is forgotten, so a one-off spoofed HEARTBEAT leaves nothing behind. `stale_system_ids()`
names the vehicles heard but stale, so that only plans naming them need be refused.
"""

from __future__ import annotations

import logging
import re
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import ClassVar, cast

from gcs.core.config import Settings
from gcs.errors import ServiceError
from links.connection import (
    DEFAULT_ADDRESS_TAKEOVER_AFTER_S,
    ConnectionSettings,
    LinkStatistics,
    MavlinkConnection,
    MavlinkConnectionError,
    Received,
    signing_key_from_passphrase,
)
from links.geodesy import LocalFrame
from links.mavlink_messages import HeartbeatMessage, StatusTextMessage
from links.mission_items import MissionItem
from links.mission_protocol import MissionClient, MissionProtocolError
from links.mission_upload import (
    UploadMonitor,
    UploadOptions,
    VehicleProgress,
    VehicleUploadResult,
    upload_missions,
)
from links.mother_route import MotherRoute, download_mother_route
from links.telemetry import ROLE_MOTHER, ROLE_UAV, RoleConfig, TelemetryError, TelemetryRegistry, VehicleState
from links.tlog import TlogStatus

__all__ = [
    "ROLE_MOTHER",
    "ROLE_UAV",
    "LinkUnavailableError",
    "MissionTransferError",
    "VehicleLink",
    "VehicleView",
    "TrackSample",
    "CaptureReport",
]

log = logging.getLogger(__name__)

# common.xml numbers, for asking a vehicle to stream positions faster.
MAV_CMD_SET_MESSAGE_INTERVAL = 511
GLOBAL_POSITION_INT_ID = 33
_MAV_TYPE_GCS = 6
# Ground seconds of samples used to estimate a vehicle clock's rate.
_CLOCK_RATE_WINDOW_S = 3.0
_TRACK_SAMPLES_KEPT = 100_000
_CAPTURE_WORDS = ("captured",)
# A vehicle unheard this long is forgotten, unless told otherwise: long past staleness (3 s by default), so a
# link that drops out for a few seconds keeps its vehicles, short enough that a spoofed or departed vehicle
# does not linger in /vehicles and /health.
DEFAULT_VEHICLE_EXPIRY_S = 30.0


class LinkUnavailableError(ServiceError, RuntimeError):
    """No MAVLink link is configured, or the link could not be opened."""

    http_status: ClassVar[int] = 503


class MissionTransferError(ServiceError, RuntimeError):
    """A mission download (e.g. the mother's route) failed; the message says which vehicle and why."""

    http_status: ClassVar[int] = 502


@dataclass(frozen=True, slots=True)
class VehicleView:
    """One vehicle as the service reports it."""

    system_id: int
    role: str
    mode: str
    armed: bool
    lat_deg: float | None
    lon_deg: float | None
    alt_m: float | None
    heading_deg: float | None
    ground_speed_m_s: float | None
    pose_utc_s: float | None  # vehicle UTC at which the position was measured (None: no SYSTEM_TIME yet)
    age_s: float  # ground seconds since anything was heard
    received: int
    lost: int
    loss_fraction: float
    mission_current_seq: int | None
    mission_total_items: int | None
    # Course over ground (compass deg): where the aircraft is going, which is what prediction and the
    # planned start need; it differs from the heading by the crab angle in a crosswind.
    course_deg: float | None = None
    # Unheard for longer than RECOVERY_STALE_AFTER_S: no live plan should name it (it is dropped altogether
    # after the vehicle expiry).
    stale: bool = False
    system_status: int = 0  # MAV_STATE of the latest HEARTBEAT
    airspeed_m_s: float | None = None  # VFR_HUD's
    # The wind it flies in by its own wind triangle (links.telemetry.VehicleState.wind_m_s), m/s; None: untold.
    wind_east_m_s: float | None = None
    wind_north_m_s: float | None = None

    @property
    def has_pose(self) -> bool:
        return self.lat_deg is not None

    @property
    def track_deg(self) -> float | None:
        """Course over ground when known, else the heading."""
        return self.course_deg if self.course_deg is not None else self.heading_deg


@dataclass(frozen=True, slots=True)
class TrackSample:
    utc_s: float  # vehicle time of the position
    lat_deg: float
    lon_deg: float
    heading_deg: float
    ground_speed_m_s: float


@dataclass(frozen=True, slots=True)
class CaptureReport:
    system_id: int
    utc_s: float  # estimated vehicle time of the report
    text: str


class _Track:
    def __init__(self) -> None:
        self.samples: deque[TrackSample] = deque(maxlen=_TRACK_SAMPLES_KEPT)
        # (ground monotonic s, vehicle utc s) of recent samples, for the clock rate.
        self.clock_points: deque[tuple[float, float]] = deque()

    def add(self, ground_s: float, sample: TrackSample) -> None:
        # Samples stay in vehicle-time order: a delayed or duplicated older report adds nothing, and the order
        # lets recent samples be read from the end (since()).
        if self.samples and sample.utc_s < self.samples[-1].utc_s:
            return
        self.samples.append(sample)
        self.clock_points.append((ground_s, sample.utc_s))
        while self.clock_points and ground_s - self.clock_points[0][0] > _CLOCK_RATE_WINDOW_S:
            self.clock_points.popleft()

    def since(self, since_utc_s: float, inclusive: bool = True) -> list[TrackSample]:
        """Samples at or after (inclusive) or strictly after since_utc_s, oldest first; reads only those."""
        recent = []
        for sample in reversed(self.samples):
            if sample.utc_s < since_utc_s or (not inclusive and sample.utc_s == since_utc_s):
                break
            recent.append(sample)
        recent.reverse()
        return recent

    def vehicle_time_at(self, ground_s: float) -> float | None:
        if not self.clock_points:
            return None
        g1, u1 = self.clock_points[-1]
        g0, u0 = self.clock_points[0]
        rate = (u1 - u0) / (g1 - g0) if g1 - g0 > 0.2 else 1.0
        return u1 + max(rate, 0.0) * (ground_s - g1)


# "... at 1700000123.456": the vehicle UTC seconds of the capture, at the end of a capture report.
_CAPTURE_INSTANT = re.compile(r"\bat (\d+(?:\.\d+)?)$")
# A reported instant this far from when the report was heard is not believed (a garbled or foreign text).
_CAPTURE_INSTANT_TOLERANCE_S = 600.0
# The same text from the same vehicle within this many vehicle seconds is one capture, reported again.
_CAPTURE_REPEAT_WINDOW_S = 120.0


def _reported_capture_utc_s(text: str, heard_utc_s: float) -> float | None:
    match = _CAPTURE_INSTANT.search(text)
    if match is None:
        return None
    utc_s = float(match.group(1))
    return utc_s if abs(utc_s - heard_utc_s) <= _CAPTURE_INSTANT_TOLERANCE_S else None


def _same_capture(report: CaptureReport, system_id: int, text: str, utc_s: float) -> bool:
    return (
        report.system_id == system_id and report.text == text and abs(report.utc_s - utc_s) <= _CAPTURE_REPEAT_WINDOW_S
    )


class TrackRecorder:
    """Position tracks and capture reports, fed on the link reader threads (after the registry)."""

    def __init__(self, registry: TelemetryRegistry):
        self._registry = registry
        self._lock = threading.Lock()
        self._tracks: dict[int, _Track] = {}
        self._captures: list[CaptureReport] = []

    def on_message(self, received: Received) -> None:
        message = received.message
        kind = message.get_type()
        if kind not in ("GLOBAL_POSITION_INT", "STATUSTEXT"):
            return
        system_id = message.get_srcSystem()
        try:
            state = self._registry.get(system_id)
        except TelemetryError:
            return
        if kind == "GLOBAL_POSITION_INT":
            utc_s = state.pose_utc_s()
            pose = state.pose
            if utc_s is None or pose is None:
                return
            sample = TrackSample(utc_s, pose.lat_deg, pose.lon_deg, pose.heading_deg, pose.ground_speed_m_s)
            with self._lock:
                self._tracks.setdefault(system_id, _Track()).add(received.received_s, sample)
            return
        status = cast(StatusTextMessage, message)
        text = status.text if isinstance(status.text, str) else bytes(status.text).decode(errors="replace")
        if not any(word in text.lower() for word in _CAPTURE_WORDS):
            return
        text = text.rstrip("\x00")
        with self._lock:
            track = self._tracks.get(system_id)
            heard_utc_s = track.vehicle_time_at(received.received_s) if track else None
            if heard_utc_s is None:
                return
            # The report's own instant when it gives one (the simulator's does), else when it was heard.
            utc_s = _reported_capture_utc_s(text, heard_utc_s) or heard_utc_s
            if any(_same_capture(report, system_id, text, utc_s) for report in self._captures):
                return  # a repeat of a report already heard (a vehicle repeats it, as one may be lost)
            self._captures.append(CaptureReport(system_id, utc_s, text))

    def track(self, system_id: int, since_utc_s: float = float("-inf")) -> list[TrackSample]:
        """The vehicle's samples at or after since_utc_s, oldest first."""
        with self._lock:
            track = self._tracks.get(system_id)
            return track.since(since_utc_s) if track else []

    def track_after(self, system_id: int, after_utc_s: float) -> list[TrackSample]:
        """The samples strictly after after_utc_s: what is new since the last one seen (cheap when few are)."""
        with self._lock:
            track = self._tracks.get(system_id)
            return track.since(after_utc_s, inclusive=False) if track else []

    def captures(self) -> list[CaptureReport]:
        with self._lock:
            return list(self._captures)

    def vehicle_now_utc_s(self, system_id: int) -> float | None:
        with self._lock:
            track = self._tracks.get(system_id)
            return track.vehicle_time_at(time.monotonic()) if track else None


def _view(state: VehicleState, now_s: float, stale_after_s: float) -> VehicleView:
    pose = state.pose
    wind = state.wind_m_s()
    return VehicleView(
        system_id=state.system_id,
        role=state.role,
        mode=state.mode,
        armed=state.armed,
        lat_deg=pose.lat_deg if pose else None,
        lon_deg=pose.lon_deg if pose else None,
        alt_m=pose.alt_m if pose else None,
        heading_deg=pose.heading_deg if pose else None,
        ground_speed_m_s=pose.ground_speed_m_s if pose else None,
        pose_utc_s=state.pose_utc_s(),
        age_s=state.age_s(now_s),
        received=state.link.received,
        lost=state.link.lost,
        loss_fraction=state.link.loss_fraction,
        mission_current_seq=state.mission.current_seq,
        mission_total_items=state.mission.total_items,
        course_deg=pose.course_deg if pose else None,
        stale=state.is_stale(stale_after_s, now_s),
        system_status=state.system_status,
        airspeed_m_s=state.airspeed_m_s,
        wind_east_m_s=None if wind is None else wind[0],
        wind_north_m_s=None if wind is None else wind[1],
    )


class VehicleLink:
    """The MAVLink side of the service. With no URLs configured it is closed: queries return nothing and
    transfers raise LinkUnavailableError.

    vehicle_expiry_s: a vehicle unheard this long (ground seconds) is forgotten; None gives
    DEFAULT_VEHICLE_EXPIRY_S, or twice RECOVERY_STALE_AFTER_S if that is longer.
    """

    def __init__(self, settings: Settings, vehicle_expiry_s: float | None = None):
        self.settings = settings
        self.mother_system_id = settings.mother_system_id
        # Every mother, the first (mother_system_id) first.
        self.mother_system_ids = settings.mother_system_id_list
        self.vehicle_expiry_s = (
            vehicle_expiry_s
            if vehicle_expiry_s is not None
            else max(DEFAULT_VEHICLE_EXPIRY_S, 2.0 * settings.stale_after_s)
        )
        if not self.vehicle_expiry_s > DEFAULT_ADDRESS_TAKEOVER_AFTER_S:
            raise ValueError(
                f"vehicle_expiry_s must be longer than {DEFAULT_ADDRESS_TAKEOVER_AFTER_S:g} s (the "
                f"address takeover time), got {self.vehicle_expiry_s}"
            )
        uav_ids = settings.uav_system_id_set
        # With UAV ids configured, nothing else is heard: neither as a vehicle nor as telemetry nor as a mission
        # target address. Without them every id is a candidate UAV, as before.
        self.allowed_system_ids = frozenset(uav_ids | set(self.mother_system_ids)) if uav_ids else None
        roles = RoleConfig(
            settings.mother_system_id,
            uav_ids,
            only_configured_ids=True,
            other_mother_system_ids=frozenset(self.mother_system_ids[1:]),
        )
        self._registry = TelemetryRegistry(
            roles,
            expire_after_s=self.vehicle_expiry_s,
        )
        self.recorder = TrackRecorder(self._registry)
        self._connection: MavlinkConnection | None = None
        # Commands to newly heard vehicles go out on this worker, never on a link's reader thread.
        self._commands: ThreadPoolExecutor | None = None
        self._rate_requested: set[int] = set()

    @property
    def is_open(self) -> bool:
        return self._connection is not None

    def open(self) -> VehicleLink:
        urls = self.settings.mavlink_url_list
        if not urls:
            return self
        key = None
        if self.settings.signing_passphrase is not None:
            key = signing_key_from_passphrase(self.settings.signing_passphrase.get_secret_value())
        # With a key, signing is required unless explicitly turned off: accepting unsigned traffic would let
        # anyone on the network put vehicles and positions into the registry that live plans are made from.
        connection_settings = ConnectionSettings(
            urls,
            gcs_system_id=self.settings.gcs_system_id,
            signing_key=key,
            signing_required=key is not None and self.settings.require_signing,
            allowed_system_ids=self.allowed_system_ids,
            vehicle_expiry_s=self.vehicle_expiry_s,
            tlog_dir=self.settings.tlog_dir,
            tlog_rotate_bytes=self.settings.tlog_rotate_bytes,
            tlog_rotate_s=self.settings.tlog_rotate_s,
        )
        try:
            connection = MavlinkConnection(connection_settings).open()
        except MavlinkConnectionError as error:
            raise LinkUnavailableError(str(error)) from error
        # Order matters: the recorder reads the registry's state for the same message.
        self._registry.attach(connection)
        connection.subscribe(self.recorder.on_message)
        self._connection = connection
        if self.settings.position_rate_hz > 0:
            self._commands = ThreadPoolExecutor(1, thread_name_prefix="vehicle-commands")
            connection.subscribe(self._on_heartbeat)
        return self

    def close(self) -> None:
        if self._commands is not None:
            self._commands.shutdown(wait=False, cancel_futures=True)
            self._commands = None
        if self._connection is not None:
            self._connection.close()
            self._connection = None

    def _on_heartbeat(self, received: Received) -> None:
        """Ask each vehicle, once, for positions at RECOVERY_POSITION_RATE_HZ (execution tracking measures
        miss distances from them; autopilots often stream only a few per second)."""
        message = received.message
        if message.get_type() != "HEARTBEAT" or cast(HeartbeatMessage, message).type == _MAV_TYPE_GCS:
            return
        system_id = message.get_srcSystem()
        if system_id in self._rate_requested or self._commands is None:
            return
        self._rate_requested.add(system_id)
        self._commands.submit(self._request_position_rate, system_id)

    def _request_position_rate(self, system_id: int) -> None:
        connection = self._connection
        if connection is None:
            return
        interval_us = 1e6 / self.settings.position_rate_hz
        try:
            MissionClient(connection, system_id).command(
                MAV_CMD_SET_MESSAGE_INTERVAL, [GLOBAL_POSITION_INT_ID, interval_us], "position rate"
            )
        except MissionProtocolError as error:
            log.warning("vehicle %d keeps its position rate: %s", system_id, error)

    def tlog_status(self) -> TlogStatus | None:
        """The telemetry logs' recorder (RECOVERY_TLOG_DIR): files, counts, the error that stopped it; None
        without logs or links."""
        return self._connection.tlog_status() if self._connection is not None else None

    def require_connection(self) -> MavlinkConnection:
        if self._connection is None:
            raise LinkUnavailableError(
                "no MAVLink link is configured: start the service with --mavlink URL (or RECOVERY_MAVLINK_URLS)"
            )
        return self._connection

    # -- telemetry -----------------------------------------------------------------------------------------

    def vehicles(self) -> dict[int, VehicleView]:
        """Every vehicle heard within the vehicle expiry (expired ones are gone), stale or not."""
        now_s = time.monotonic()
        stale_after_s = self.settings.stale_after_s
        return {sid: _view(state, now_s, stale_after_s) for sid, state in self._registry.vehicles().items()}

    def stale_system_ids(self) -> frozenset[int]:
        """Vehicles heard, but not within RECOVERY_STALE_AFTER_S: a live plan naming one must be refused, and
        one that names none of them need not be."""
        return self._registry.stale_system_ids(self.settings.stale_after_s)

    def link_statistics(self) -> list[LinkStatistics]:
        """Per link: frames passed on, and frames dropped (bad signature, malformed, foreign system id,
        another address using a live vehicle's id), bad checksums, and when the last message came (monotonic
        seconds, None before the first). Empty when no link is open."""
        connection = self._connection
        if connection is None:
            return []
        return list(connection.statistics())

    # -- missions ------------------------------------------------------------------------------------------

    def download_mother_route(
        self, frame: LocalFrame, skip_items: int = 0, mother_system_id: int | None = None
    ) -> MotherRoute:
        """A mother's mission (by default the first mother's) as her route in `frame` (links.mother_route),
        after skip_items items that are not part of it. Blocking (a download). MissionTransferError when she
        does not deliver it; links' MotherRouteError when it is not a route."""
        connection = self.require_connection()
        system_id = self.mother_system_id if mother_system_id is None else mother_system_id
        try:
            return download_mother_route(MissionClient(connection, system_id), frame, skip_items)
        except MissionProtocolError as error:
            raise MissionTransferError(str(error)) from error

    def upload(
        self,
        missions: Mapping[int, Sequence[MissionItem]],
        options: UploadOptions,
        on_progress: Callable[[dict[int, VehicleProgress]], None] | None = None,
        progress_period_s: float = 0.2,
    ) -> dict[int, VehicleUploadResult]:
        """Upload every vehicle's mission concurrently, one links result each; with options.start_item, make
        it current and switch to AUTO. on_progress is called periodically with every vehicle's progress.

        links.upload_missions runs each vehicle on its own thread and turns anything that goes wrong with one
        vehicle into that vehicle's failed result, so one vehicle's fault never discards the others' results.
        """
        connection = self.require_connection()
        monitor = UploadMonitor(sorted(missions), {sid: len(items) for sid, items in missions.items()})
        done = threading.Event()
        reporter = None
        if on_progress is not None:
            report_progress = on_progress

            def report() -> None:
                while not done.wait(progress_period_s):
                    report_progress(monitor.snapshot())

            reporter = threading.Thread(target=report, name="upload-progress", daemon=True)
            reporter.start()
        try:
            results = upload_missions(connection, missions, options, monitor)
        finally:
            done.set()
            if reporter is not None:
                reporter.join(timeout=2.0)
        if on_progress is not None:
            on_progress(monitor.snapshot())
        return results
