"""A registry of vehicles and their latest state, fed by MavlinkConnection.

A system id becomes a vehicle when its autopilot's HEARTBEAT is heard (other traffic from unknown ids is
ignored, so a stray or spoofed position without a heartbeat never creates one). Type, autopilot, mode and
armed come from that component only (links.connection.names_vehicle): a gimbal or companion computer
on the same id (MAV_AUTOPILOT_INVALID) changes only the link health. Its role is `mother` if its id
is the configured mother id, `uav` if it is among the configured UAV ids (or any id when none are
configured), else `other`.

Times: `last_heard_s` is monotonic ground time (for staleness, which is about the link). Everything
about the vehicle's state carries vehicle time: time_boot_s from the message's own time_boot_ms, and
vehicle UTC from SYSTEM_TIME (its UTC minus its boot time gives the offset applied to every later
timestamp). So a SITL that runs faster than real time is handled the same as a real aircraft.

Packet loss is counted per (system, component) from MAVLink sequence numbers: a jump of n means n-1
frames were lost (a duplicate or reordered frame, seen as a jump > 128, is not counted as loss).

Spoofing (without signing anyone can send any system id): with `RoleConfig.only_configured_ids`, an id that
is neither the mother's nor a configured UAV id never enters the registry. With `expire_after_s`, a vehicle
unheard that long is dropped, so a one-off HEARTBEAT does not leave a vehicle behind forever. Which
address speaks for a vehicle is the connection's business (links.connection: sticky addresses).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from typing import cast

from links.connection import MavlinkConnection, Received, names_vehicle
from links.errors import LinksError
from links.mavlink_dialect import get_mavutil
from links.mavlink_messages import (
    GlobalPositionIntMessage,
    HeartbeatMessage,
    MavlinkMessage,
    SequenceMessage,
    SystemTimeMessage,
    VfrHudMessage,
)
from planner.angles import compass_deg_to_math_rad

ROLE_UAV = "uav"
ROLE_MOTHER = "mother"
ROLE_OTHER = "other"
DEFAULT_STALE_AFTER_S = 3.0
# MAV_STATE_STANDBY: a vehicle on the ground, ready; a recovered UAV reports it once aboard the mother.
MAV_STATE_STANDBY = 3
_PRUNE_PERIOD_S = 1.0
# Below this ground speed the course over ground falls back to the heading.
MIN_COURSE_SPEED_M_S = 1.0
# A VFR_HUD airspeed above this is a garbled or hostile value, not a reading (the planner's own bound).
MAX_AIRSPEED_M_S = 1000.0
_UINT16_UNKNOWN = 65535


class TelemetryError(LinksError, LookupError):
    """A vehicle is unknown to the registry, or has not reported what was asked for."""


@dataclass(frozen=True, slots=True)
class VehiclePose:
    lat_deg: float
    lon_deg: float
    alt_m: float  # above mean sea level
    relative_alt_m: float
    heading_deg: float  # compass, 0 = north, clockwise: where the nose points (GLOBAL_POSITION_INT hdg)
    ground_speed_m_s: float
    climb_m_s: float
    time_boot_s: float  # the vehicle's clock when the position was measured
    # Compass course over ground from the velocity (vx, vy), where the vehicle is going: what predicts its
    # position (wind makes it differ from the heading). The heading when slower than MIN_COURSE_SPEED_M_S,
    # where the velocity's direction is noise.
    course_deg: float
    # Whether the vehicle reported its heading (GLOBAL_POSITION_INT hdg), rather than it being read off the velocity:
    # only a reported heading tells the wind (VehicleState.wind_m_s).
    heading_reported: bool = True

    @property
    def heading_rad(self) -> float:
        """Planner convention: radians CCW from east."""
        return compass_deg_to_math_rad(self.heading_deg)

    @property
    def course_rad(self) -> float:
        """Course over ground in the planner convention: radians CCW from east."""
        return compass_deg_to_math_rad(self.course_deg)


@dataclass(frozen=True, slots=True)
class LinkHealth:
    last_heard_s: float  # monotonic ground time
    received: int
    lost: int

    @property
    def loss_fraction(self) -> float:
        total = self.received + self.lost
        return self.lost / total if total else 0.0


@dataclass(frozen=True, slots=True)
class MissionProgress:
    current_seq: int | None = None
    total_items: int | None = None
    last_reached_seq: int | None = None


@dataclass(frozen=True, slots=True)
class VehicleState:
    system_id: int
    component_id: int
    role: str
    vehicle_type: int
    autopilot: int
    mode: str
    custom_mode: int
    armed: bool
    pose: VehiclePose | None
    mission: MissionProgress
    link: LinkHealth
    # Vehicle UTC minus vehicle boot time, from SYSTEM_TIME; None until one is heard.
    utc_at_boot_s: float | None = None
    latest_time_boot_s: float | None = None
    # MAV_STATE from the HEARTBEAT (0: MAV_STATE_UNINIT, until one is heard); STANDBY is a vehicle on the ground.
    system_status: int = 0
    # VFR_HUD airspeed (m/s); None until one is heard, or when it is not a plausible airspeed.
    airspeed_m_s: float | None = None

    def wind_m_s(self) -> tuple[float, float] | None:
        """The wind this vehicle flies in, (east, north) m/s, by the wind triangle: its ground velocity less its
        airspeed along its heading. None without a reported heading, an airspeed, or ground speed to read the course
        from (the triangle needs all three; a vehicle on the ground tells nothing)."""
        pose = self.pose
        airspeed = self.airspeed_m_s
        if (
            pose is None
            or airspeed is None
            or not pose.heading_reported
            or pose.ground_speed_m_s <= MIN_COURSE_SPEED_M_S
        ):
            return None
        course, heading = math.radians(pose.course_deg), math.radians(pose.heading_deg)
        return (
            pose.ground_speed_m_s * math.sin(course) - airspeed * math.sin(heading),
            pose.ground_speed_m_s * math.cos(course) - airspeed * math.cos(heading),
        )

    def pose_utc_s(self) -> float | None:
        """The vehicle's UTC time at which `pose` was measured."""
        if self.pose is None or self.utc_at_boot_s is None:
            return None
        return self.utc_at_boot_s + self.pose.time_boot_s

    def age_s(self, now_s: float | None = None) -> float:
        """Seconds of ground (monotonic) time since anything was heard."""
        return (time.monotonic() if now_s is None else now_s) - self.link.last_heard_s

    def is_stale(self, stale_after_s: float = DEFAULT_STALE_AFTER_S, now_s: float | None = None) -> bool:
        return self.age_s(now_s) > stale_after_s


@dataclass(frozen=True)
class RoleConfig:
    mother_system_id: int | None = None
    # Empty: every vehicle that is not the mother is a UAV.
    uav_system_ids: frozenset[int] = field(default_factory=frozenset)
    # True (and UAV ids given): only the mother and the configured UAVs are kept; others are ignored rather
    # than listed with the role `other`.
    only_configured_ids: bool = False
    # Several mothers: the others than mother_system_id (the first), each one also of role `mother`.
    other_mother_system_ids: frozenset[int] = field(default_factory=frozenset)

    @property
    def mother_system_ids(self) -> frozenset[int]:
        first = frozenset() if self.mother_system_id is None else frozenset({self.mother_system_id})
        return first | self.other_mother_system_ids

    def admits(self, system_id: int) -> bool:
        if not self.only_configured_ids or not self.uav_system_ids:
            return True
        return system_id in self.mother_system_ids or system_id in self.uav_system_ids

    def role_of(self, system_id: int) -> str:
        if system_id in self.mother_system_ids:
            return ROLE_MOTHER
        if not self.uav_system_ids or system_id in self.uav_system_ids:
            return ROLE_UAV
        return ROLE_OTHER


class _SequenceCounter:
    def __init__(self) -> None:
        self.last: dict[int, int] = {}
        self.received = 0
        self.lost = 0

    def count(self, component_id: int, seq: int) -> None:
        self.received += 1
        previous = self.last.get(component_id)
        self.last[component_id] = seq
        if previous is None:
            return
        gap = (seq - previous) % 256
        if 1 < gap <= 128:
            self.lost += gap - 1


class TelemetryRegistry:
    """The vehicles heard on a connection and each one's latest state (`VehicleState`: role, mode, armed,
    pose in vehicle time, mission progress, link health).

    Thread-safe: `on_message` runs on the link reader threads (`attach` subscribes it), and the queries
    (`get`, `vehicles`, `mother`, `stale_system_ids`, `wait_for_pose`) return immutable snapshots.

    Parameters
    ----------
    roles : RoleConfig, optional
        The mother's system id and the UAVs' (none: every other vehicle is a UAV); with
        `only_configured_ids`, other ids are never registered.
    expire_after_s : float or None, optional
        A vehicle unheard this long (ground seconds) is dropped; None: never.

    Raises
    ------
    ValueError
        If `expire_after_s` is not positive.

    Examples
    --------
    A vehicle appears with its autopilot's HEARTBEAT (here one encoded and parsed by pymavlink, as a link
    would deliver it):

    >>> import time
    >>> from links.connection import Received
    >>> from links.mavlink_dialect import get_dialect
    >>> d = get_dialect()
    >>> heartbeat = d.MAVLink_heartbeat_message(
    ...     d.MAV_TYPE_FIXED_WING, d.MAV_AUTOPILOT_ARDUPILOTMEGA,
    ...     d.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | d.MAV_MODE_FLAG_SAFETY_ARMED, 10, d.MAV_STATE_ACTIVE, 3)
    >>> frame = heartbeat.pack(d.MAVLink(None, srcSystem=7, srcComponent=1))
    >>> registry = TelemetryRegistry(RoleConfig(mother_system_id=250))
    >>> registry.on_message(Received(d.MAVLink(None).parse_char(frame), 0, time.monotonic(), None))
    >>> state = registry.get(7)
    >>> state.role, state.mode, state.armed, state.pose
    ('uav', 'AUTO', True, None)
    >>> registry.get(8)
    Traceback (most recent call last):
    ...
    links.telemetry.TelemetryError: vehicle 8 has not been heard (no HEARTBEAT yet)
    """

    def __init__(self, roles: RoleConfig = RoleConfig(), expire_after_s: float | None = None):
        if expire_after_s is not None and not expire_after_s > 0:
            raise ValueError(f"expire_after_s must be positive (or None: never), got {expire_after_s}")
        self.roles = roles
        # None: a vehicle once heard stays. Otherwise one unheard for this long (ground seconds) is dropped.
        self.expire_after_s = expire_after_s
        self._lock = threading.Lock()
        self._states: dict[int, VehicleState] = {}
        self._sequences: dict[int, _SequenceCounter] = {}
        self._pruned_s = float("-inf")

    def attach(self, connection: MavlinkConnection) -> TelemetryRegistry:
        connection.subscribe(self.on_message)
        return self

    def on_message(self, received: Received) -> None:
        message = received.message
        system_id = message.get_srcSystem()
        if not self.roles.admits(system_id):
            return
        kind = message.get_type()
        with self._lock:
            self._prune_locked(received.received_s)
            state = self._states.get(system_id)
            heartbeat = cast(HeartbeatMessage, message) if kind == "HEARTBEAT" else None
            if heartbeat is not None and not names_vehicle(heartbeat, state.component_id if state else None):
                if state is None:
                    return
                kind = "HEARTBEAT of another component"  # a gimbal or companion: link health only
                heartbeat = None
            if state is None:
                if heartbeat is None:
                    return
                state = self._new_state(system_id, heartbeat, received.received_s)
            counter = self._sequences.setdefault(system_id, _SequenceCounter())
            counter.count(message.get_srcComponent(), message.get_seq())
            state = replace(state, link=LinkHealth(received.received_s, counter.received, counter.lost))
            self._states[system_id] = _apply(state, kind, message)

    def _new_state(self, system_id: int, heartbeat: HeartbeatMessage, received_s: float) -> VehicleState:
        return VehicleState(
            system_id,
            heartbeat.get_srcComponent(),
            self.roles.role_of(system_id),
            heartbeat.type,
            heartbeat.autopilot,
            "",
            0,
            False,
            None,
            MissionProgress(),
            LinkHealth(received_s, 0, 0),
        )

    def _prune_locked(self, now_s: float, force: bool = False) -> None:
        """Drop vehicles unheard for expire_after_s (at most once a second unless forced; lock held)."""
        if self.expire_after_s is None or (not force and now_s - self._pruned_s < _PRUNE_PERIOD_S):
            return
        self._pruned_s = now_s
        for system_id in [
            sid for sid, state in self._states.items() if now_s - state.link.last_heard_s > self.expire_after_s
        ]:
            del self._states[system_id]
            self._sequences.pop(system_id, None)

    # -- queries -------------------------------------------------------------------------------------------

    def get(self, system_id: int) -> VehicleState:
        """The vehicle's latest state.

        Parameters
        ----------
        system_id : int
            Its MAVLink system id.

        Returns
        -------
        VehicleState
            An immutable snapshot; `pose` is None until a GLOBAL_POSITION_INT is heard.

        Raises
        ------
        TelemetryError
            If no HEARTBEAT of the vehicle has been heard, or it has been unheard for `expire_after_s`.
        """
        now_s = time.monotonic()
        with self._lock:
            self._prune_locked(now_s)
            state = self._states.get(system_id)
        if state is not None and self.expire_after_s is not None and state.age_s(now_s) > self.expire_after_s:
            state = None  # expired since the last pruning
        if state is None:
            expiry = f" or unheard for more than {self.expire_after_s:g} s" if self.expire_after_s is not None else ""
            raise TelemetryError(f"vehicle {system_id} has not been heard (no HEARTBEAT yet{expiry})")
        return state

    def stale_system_ids(self, stale_after_s: float = DEFAULT_STALE_AFTER_S) -> frozenset[int]:
        """Vehicles in the registry unheard for more than stale_after_s: no live plan should name them."""
        now_s = time.monotonic()
        return frozenset(sid for sid, state in self.vehicles().items() if state.is_stale(stale_after_s, now_s))

    def vehicles(self, role: str | None = None) -> dict[int, VehicleState]:
        """Every vehicle in the registry (expired ones dropped first), stale or not.

        Parameters
        ----------
        role : str or None, optional
            Only vehicles of this role (ROLE_UAV, ROLE_MOTHER, ROLE_OTHER); None: all.

        Returns
        -------
        dict[int, VehicleState]
            By system id, in ascending order.
        """
        with self._lock:
            self._prune_locked(time.monotonic(), force=True)
            states = dict(self._states)
        return {sid: s for sid, s in sorted(states.items()) if role is None or s.role == role}

    def mother(self) -> VehicleState:
        if self.roles.mother_system_id is None:
            raise TelemetryError("no mother system id is configured")
        return self.get(self.roles.mother_system_id)

    def wait_for_pose(self, system_ids: Iterable[int], timeout_s: float) -> dict[int, VehicleState]:
        """States of those of `system_ids` that have a pose within timeout_s (bounded polling)."""
        wanted = set(system_ids)
        deadline = time.monotonic() + timeout_s
        while True:
            states = {sid: s for sid, s in self.vehicles().items() if sid in wanted and s.pose is not None}
            if len(states) == len(wanted) or time.monotonic() >= deadline:
                return states
            time.sleep(0.02)


def _apply(state: VehicleState, kind: str, message: MavlinkMessage) -> VehicleState:
    """The state after one message of type `kind` (as checked); unknown kinds change only the link health."""
    if kind == "HEARTBEAT":
        heartbeat = cast(HeartbeatMessage, message)
        mavutil = get_mavutil()
        armed = bool(heartbeat.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        mode: str = mavutil.mode_string_v10(heartbeat)
        return replace(
            state,
            component_id=heartbeat.get_srcComponent(),
            vehicle_type=heartbeat.type,
            autopilot=heartbeat.autopilot,
            mode=mode,
            custom_mode=heartbeat.custom_mode,
            armed=armed,
            system_status=heartbeat.system_status,
        )
    if kind == "GLOBAL_POSITION_INT":
        position = cast(GlobalPositionIntMessage, message)
        north_m_s, east_m_s = position.vx / 100.0, position.vy / 100.0
        heading_reported = position.hdg != _UINT16_UNKNOWN
        if heading_reported:
            heading_deg = position.hdg / 100.0
        elif math.hypot(north_m_s, east_m_s) > 0.1:
            heading_deg = math.degrees(math.atan2(east_m_s, north_m_s)) % 360.0
        else:
            heading_deg = state.pose.heading_deg if state.pose else 0.0
        ground_speed_m_s = math.hypot(north_m_s, east_m_s)
        course_deg = (
            math.degrees(math.atan2(east_m_s, north_m_s)) % 360.0
            if ground_speed_m_s > MIN_COURSE_SPEED_M_S
            else heading_deg
        )
        pose = VehiclePose(
            position.lat / 1e7,
            position.lon / 1e7,
            position.alt / 1000.0,
            position.relative_alt / 1000.0,
            heading_deg,
            ground_speed_m_s,
            -position.vz / 100.0,
            position.time_boot_ms / 1000.0,
            course_deg,
            heading_reported,
        )
        return replace(state, pose=pose, latest_time_boot_s=pose.time_boot_s)
    if kind == "SYSTEM_TIME":
        system_time = cast(SystemTimeMessage, message)
        time_boot_s = system_time.time_boot_ms / 1000.0
        utc_at_boot = (
            system_time.time_unix_usec / 1e6 - time_boot_s if system_time.time_unix_usec else state.utc_at_boot_s
        )
        return replace(state, utc_at_boot_s=utc_at_boot, latest_time_boot_s=time_boot_s)
    if kind == "VFR_HUD":
        airspeed_m_s = float(cast(VfrHudMessage, message).airspeed)
        plausible = math.isfinite(airspeed_m_s) and 0.0 <= airspeed_m_s <= MAX_AIRSPEED_M_S
        return replace(state, airspeed_m_s=airspeed_m_s if plausible else None)
    if kind == "MISSION_CURRENT":
        current = cast(SequenceMessage, message)
        total = getattr(current, "total", None)  # a MAVLink 2 extension: absent from older senders
        total = None if total in (None, _UINT16_UNKNOWN) else total
        return replace(state, mission=replace(state.mission, current_seq=current.seq, total_items=total))
    if kind == "MISSION_ITEM_REACHED":
        reached = cast(SequenceMessage, message)
        return replace(state, mission=replace(state.mission, last_reached_seq=reached.seq))
    return state
