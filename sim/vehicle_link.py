"""The autopilot's MAVLink personality for one simulated aircraft.

It answers what a ground station asks (mission protocol, commands, parameters), streams telemetry at
wall-clock rates with simulated timestamps, and reports navigation events. It never touches sockets:
frames go out through `transmit(bytes)`, provided by the endpoint.

Identity: HEARTBEAT says fixed wing, ArduPilot autopilot, with ArduPlane custom modes (AUTO = 10,
CRUISE = 7), so MAVProxy and MAVSDK show and set modes by name. Component id 1 (autopilot).
Telemetry timestamps (time_boot_ms, SYSTEM_TIME) follow simulated time; SYSTEM_TIME's UTC is the
configured start time plus simulated time. Send rates are in wall seconds and can be changed with
MAV_CMD_SET_MESSAGE_INTERVAL.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from links.geodesy import GeodeticPoint
from links.mavlink_dialect import get_dialect
from links.mission_items import to_deg_e7
from planner.angles import math_rad_to_compass_deg
from sim.aircraft import MODE_AUTO, Aircraft
from sim.ardupilot_storage import stored_mission
from sim.geodesy import LatLon, local_to_latlon
from sim.kinematics import KinematicState
from sim.mavlink_message import MavlinkMessage
from sim.mission_items import MissionItem
from sim.mission_protocol import MissionServer, MissionTiming
from sim.navigator import CurrentChanged, ItemReached, NavigatorMessage
from sim.recovery import CAPTURE_REPORT_REPEATS
from sim.signing import ReplayGuard, signing_timestamp_now

AUTOPILOT_COMPONENT_ID = 1
# The shortest interval MAV_CMD_SET_MESSAGE_INTERVAL may set (100 Hz per message): a shorter one would make
# the stepping loop send telemetry on every pass, flooding the link and starving the other vehicles.
MIN_MESSAGE_INTERVAL_S = 0.01
_GRAVITY_M_S2 = 9.80665

# Message ids
HEARTBEAT, SYS_STATUS, SYSTEM_TIME, ATTITUDE, GLOBAL_POSITION_INT = 0, 1, 2, 30, 33
MISSION_CURRENT, VFR_HUD, AUTOPILOT_VERSION, HOME_POSITION = 42, 74, 148, 242


@dataclass(frozen=True, slots=True)
class TelemetryRates:
    """Default wall-clock intervals of the streamed messages, in seconds."""

    heartbeat_s: float = 1.0
    sys_status_s: float = 1.0
    system_time_s: float = 1.0
    global_position_int_s: float = 0.2
    attitude_s: float = 0.2
    vfr_hud_s: float = 0.5
    mission_current_s: float = 1.0

    def by_message_id(self) -> dict[int, float]:
        return {
            HEARTBEAT: self.heartbeat_s,
            SYS_STATUS: self.sys_status_s,
            SYSTEM_TIME: self.system_time_s,
            GLOBAL_POSITION_INT: self.global_position_int_s,
            ATTITUDE: self.attitude_s,
            VFR_HUD: self.vfr_hud_s,
            MISSION_CURRENT: self.mission_current_s,
        }


@dataclass(frozen=True, slots=True)
class SimClock:
    """Simulated time as the vehicle reports it."""

    time_s: float
    start_utc_s: float


class _FrameSink:
    """The file-like object pymavlink's encoder writes finished frames into."""

    def __init__(self, transmit: Callable[[bytes], None]):
        self._transmit = transmit

    def write(self, frame: bytes) -> None:
        self._transmit(bytes(frame))


class VehicleLink:
    def __init__(
        self,
        aircraft: Aircraft,
        origin: GeodeticPoint,
        transmit: Callable[[bytes], None],
        clock: Callable[[], SimClock],
        rates: TelemetryRates | None = None,
        mission_timing: MissionTiming | None = None,
        signing_key: bytes | None = None,
        malformed_count: Callable[[], int] = lambda: 0,
        stagger_s: float = 0.0,
        ardupilot_home: MissionItem | None = None,
    ):
        self.dialect = get_dialect()
        # ArduPilot storage mode: the home that item 0 always holds; None stores missions verbatim.
        self._ardupilot_home = ardupilot_home
        # Out of radio contact (an injected uav_link_loss): nothing goes out and what comes in is lost.
        self.radio_silent = False
        self.aircraft = aircraft
        self.origin = origin
        self._clock = clock
        self._malformed_count = malformed_count
        self._capture_reports_left = CAPTURE_REPORT_REPEATS
        self.encoder = self.dialect.MAVLink(
            _FrameSink(transmit), srcSystem=aircraft.system_id, srcComponent=AUTOPILOT_COMPONENT_ID
        )
        # With signing, this vehicle's own replay state (per sender stream; see sim.signing). Every link
        # that serves the vehicle shares it, as an autopilot shares one table across its channels.
        self.replay_guard: ReplayGuard | None = None
        if signing_key is not None:
            self.encoder.signing.secret_key = signing_key
            self.encoder.signing.sign_outgoing = True
            self.encoder.signing.timestamp = signing_timestamp_now()
            self.replay_guard = ReplayGuard()
        self.missions = MissionServer(
            self.encoder,
            self.send,
            self._install_mission,
            lambda: self.aircraft.navigator.mission,
            self._set_current,
            mission_timing or MissionTiming(),
            aircraft.navigator.check_item,
        )
        self._default_intervals = (rates or TelemetryRates()).by_message_id()
        self._intervals = dict(self._default_intervals)
        self._next_due: dict[int, float] = {}
        self._stagger_s = stagger_s
        self.unsupported_commands = 0
        self._params = _ParameterTable(self)
        # What this vehicle sends when asked (MAV_CMD_REQUEST_MESSAGE) or when a streamed message is due.
        self._senders: dict[int, Callable[[], None]] = {
            HEARTBEAT: self._send_heartbeat,
            SYS_STATUS: self._send_sys_status,
            SYSTEM_TIME: self._send_system_time,
            GLOBAL_POSITION_INT: self._send_global_position,
            ATTITUDE: self._send_attitude,
            VFR_HUD: self._send_vfr_hud,
            MISSION_CURRENT: self._send_mission_current,
            AUTOPILOT_VERSION: self._send_autopilot_version,
            HOME_POSITION: self._send_home_position,
        }

    @property
    def system_id(self) -> int:
        return self.aircraft.system_id

    def send(self, msg: MavlinkMessage) -> None:
        if not self.radio_silent:
            self.encoder.send(msg)

    # -- incoming ------------------------------------------------------------------------------------------

    def handle(self, msg: MavlinkMessage, now_s: float) -> bool:
        """A message addressed to this vehicle (or broadcast). False if it means nothing to an autopilot."""
        if self.radio_silent:
            return True  # lost on the way, as far as the autopilot is concerned
        if self.missions.handle(msg, now_s):
            if msg.get_type() == "MISSION_SET_CURRENT":
                self._send_mission_current()
            return True
        kind = msg.get_type()
        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            self._on_command(msg)
        elif kind == "SET_MODE":
            self.aircraft.set_mode(int(msg.custom_mode))
        elif kind == "PARAM_REQUEST_LIST":
            self._params.send_all()
        elif kind == "PARAM_REQUEST_READ":
            self._params.send_one(msg.param_id, msg.param_index)
        elif kind == "PARAM_SET":
            self._params.set(msg.param_id, msg.param_value)
        else:
            return False
        return True

    def _on_command(self, msg: MavlinkMessage) -> None:
        if msg.get_type() == "COMMAND_LONG":
            params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
        else:
            params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.x, msg.y, msg.z)
        result, follow_up = self._run_command(int(msg.command), params)
        self.send(
            self.encoder.command_ack_encode(msg.command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent())
        )
        if follow_up is not None:
            follow_up()

    def _run_command(self, command: int, params: tuple[float, ...]) -> tuple[int, Callable[[], None] | None]:
        """(MAV_RESULT, what to send after the ACK)."""
        d = self.dialect
        aircraft = self.aircraft
        navigator = aircraft.navigator
        if command == d.MAV_CMD_DO_SET_MODE:
            if not (math.isfinite(params[0]) and math.isfinite(params[1])):
                return d.MAV_RESULT_DENIED, None
            base_mode, custom_mode = int(params[0]), int(params[1])
            if base_mode & d.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                mode = custom_mode
            elif base_mode & d.MAV_MODE_FLAG_AUTO_ENABLED:
                mode = MODE_AUTO
            else:
                return d.MAV_RESULT_DENIED, None
            return (d.MAV_RESULT_ACCEPTED if aircraft.set_mode(mode) else d.MAV_RESULT_DENIED), None
        if command == d.MAV_CMD_MISSION_START:
            if not navigator.has_mission or not aircraft.set_mode(MODE_AUTO):
                return d.MAV_RESULT_DENIED, None
            first = int(params[0]) if math.isfinite(params[0]) else 0
            if first > 0 or navigator.finished:
                navigator.set_current(first if first < len(navigator.mission) else 0)
            return d.MAV_RESULT_ACCEPTED, None
        if command == d.MAV_CMD_DO_SET_MISSION_CURRENT:
            ok = math.isfinite(params[0]) and self._set_current(int(params[0]))
            return (d.MAV_RESULT_ACCEPTED, self._send_mission_current) if ok else (d.MAV_RESULT_DENIED, None)
        if command == d.MAV_CMD_DO_CHANGE_SPEED:
            speed_m_s = params[1]
            if speed_m_s == -1:
                return d.MAV_RESULT_ACCEPTED, None
            # param1 = 1: a ground speed, held as such (sim.aircraft), except as ArduPlane (a minimum there).
            over_ground = params[0] == 1 and not navigator.ground_speed_is_minimum
            accepted = aircraft.set_speed(speed_m_s, over_ground=over_ground)
            return (d.MAV_RESULT_ACCEPTED if accepted else d.MAV_RESULT_DENIED), None
        if command == d.MAV_CMD_REQUEST_MESSAGE:
            sender = self._senders.get(int(params[0]) if math.isfinite(params[0]) else -1)
            return (d.MAV_RESULT_ACCEPTED, sender) if sender else (d.MAV_RESULT_DENIED, None)
        if command == d.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            return d.MAV_RESULT_ACCEPTED, self._send_autopilot_version
        if command == d.MAV_CMD_SET_MESSAGE_INTERVAL:
            return (d.MAV_RESULT_ACCEPTED if self._set_interval(params[0], params[1]) else d.MAV_RESULT_DENIED), None
        if command == d.MAV_CMD_COMPONENT_ARM_DISARM:
            wants_armed = params[0] >= 0.5
            return (d.MAV_RESULT_ACCEPTED if wants_armed == aircraft.armed else d.MAV_RESULT_DENIED), None
        self.unsupported_commands += 1
        return d.MAV_RESULT_UNSUPPORTED, None

    def _set_interval(self, message_id_param: float, interval_us: float) -> bool:
        """Change a streamed message's interval (0: its default, negative: off); False if refused."""
        if not math.isfinite(message_id_param) or int(message_id_param) not in self._default_intervals:
            return False
        if not math.isfinite(interval_us) or 0 < interval_us < MIN_MESSAGE_INTERVAL_S * 1e6:
            return False  # NaN, or faster than the simulator streams: a flood, not a rate
        message_id = int(message_id_param)
        if interval_us == 0:
            self._intervals[message_id] = self._default_intervals[message_id]
        elif interval_us < 0:
            self._intervals[message_id] = math.inf
        else:
            self._intervals[message_id] = interval_us / 1e6
        self._next_due.pop(message_id, None)
        return True

    def _install_mission(self, items: tuple[MissionItem, ...]) -> None:
        if self._ardupilot_home is not None:
            items = stored_mission(items, self._ardupilot_home)
        self.aircraft.navigator.replace_mission(items)

    def _set_current(self, seq: int) -> bool:
        return self.aircraft.navigator.set_current(seq)

    # -- outgoing: events and telemetry --------------------------------------------------------------------

    def service(self, now_s: float) -> None:
        """Send event messages, due telemetry, and run mission-protocol timeouts."""
        self.missions.poll(now_s)
        for event in self.aircraft.drain_events():
            if isinstance(event, ItemReached):
                self.send(self.encoder.mission_item_reached_encode(event.seq))
            elif isinstance(event, CurrentChanged):
                self._send_mission_current()
            elif isinstance(event, NavigatorMessage):
                self.send(self.encoder.statustext_encode(event.severity, event.text[:50].encode()))
        for message_id, interval_s in self._intervals.items():
            due = self._next_due.get(message_id)
            if due is None:
                due = now_s + self._stagger_s % max(interval_s, 1e-3) if math.isfinite(interval_s) else math.inf
                self._next_due[message_id] = due
            if now_s >= due:
                self._senders[message_id]()  # streamed ids (TelemetryRates) all have a sender
                # Keep the rate, but never try to catch up a backlog after a stall.
                self._next_due[message_id] = max(due + interval_s, now_s)

    def next_due_s(self) -> float:
        return min(self._next_due.values(), default=0.0)

    def _time_boot_ms(self) -> int:
        return int(self._clock().time_s * 1000) & 0xFFFFFFFF

    def _send_heartbeat(self) -> None:
        d = self.dialect
        aircraft = self.aircraft
        if aircraft.capture_report is not None and self._capture_reports_left > 0:
            # The capture report again (its first copy went out as the capture's event): a STATUSTEXT is sent once
            # and may be lost, and a ground station that misses it would take the capture for a miss.
            self._capture_reports_left -= 1
            self.send(self.encoder.statustext_encode(d.MAV_SEVERITY_NOTICE, aircraft.capture_report[:50].encode()))
        base_mode = d.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | d.MAV_MODE_FLAG_STABILIZE_ENABLED
        if aircraft.mode == MODE_AUTO:
            base_mode |= d.MAV_MODE_FLAG_AUTO_ENABLED | d.MAV_MODE_FLAG_GUIDED_ENABLED
        if aircraft.armed:
            base_mode |= d.MAV_MODE_FLAG_SAFETY_ARMED
        status = d.MAV_STATE_STANDBY if aircraft.captured else d.MAV_STATE_ACTIVE
        self.send(
            self.encoder.heartbeat_encode(
                d.MAV_TYPE_FIXED_WING, d.MAV_AUTOPILOT_ARDUPILOTMEGA, base_mode, aircraft.mode, status
            )
        )

    def _send_sys_status(self) -> None:
        sensors = 0b101111  # gyro, accel, mag, absolute pressure, GPS
        self.send(
            self.encoder.sys_status_encode(
                sensors, sensors, sensors, 100, 12600, -1, -1, 0, min(self._malformed_count(), 0xFFFF), 0, 0, 0, 0
            )
        )

    def _send_system_time(self) -> None:
        clock = self._clock()
        self.send(self.encoder.system_time_encode(int((clock.start_utc_s + clock.time_s) * 1e6), self._time_boot_ms()))

    def _position(self) -> tuple[KinematicState, LatLon]:
        state = self.aircraft.state
        return state, local_to_latlon(state.east_m, state.north_m, self.origin)

    def _send_global_position(self) -> None:
        state, latlon = self._position()
        # vx, vy: the velocity over the ground (air velocity + wind); hdg: the heading, where the nose points.
        north_cm_s = state.ground_north_m_s * 100
        east_cm_s = state.ground_east_m_s * 100
        heading_cdeg = round(math_rad_to_compass_deg(state.heading_rad) * 100) % 36000
        # Saturated like an autopilot's fixed-width fields: vx/vy/vz are int16 cm/s, so above 327 m/s (the
        # simulator flies up to 1000 m/s) they read full scale instead of failing to pack.
        self.send(
            self.encoder.global_position_int_encode(
                self._time_boot_ms(),
                to_deg_e7(latlon.lat_deg),
                to_deg_e7(latlon.lon_deg),
                _saturated((self.origin.alt_m + state.up_m) * 1000, 32),
                _saturated(state.up_m * 1000, 32),
                _saturated(north_cm_s, 16),
                _saturated(east_cm_s, 16),
                _saturated(-state.climb_rate_m_s * 100, 16),
                heading_cdeg,
            )
        )

    def _send_attitude(self) -> None:
        state = self.aircraft.state
        # Coordinated turn: bank = atan(v * yaw rate / g); right turns (clockwise) bank right (positive).
        yaw_rate_rad_s = -state.turn_rate_rad_s
        roll = math.atan2(state.speed_m_s * yaw_rate_rad_s, _GRAVITY_M_S2)
        pitch = math.atan2(state.climb_rate_m_s, state.speed_m_s) if state.speed_m_s > 0 else 0.0
        yaw = math.remainder(math.radians(math_rad_to_compass_deg(state.heading_rad)), 2 * math.pi)
        self.send(self.encoder.attitude_encode(self._time_boot_ms(), roll, pitch, yaw, 0.0, 0.0, yaw_rate_rad_s))

    def _send_vfr_hud(self) -> None:
        state = self.aircraft.state
        heading_deg = round(math_rad_to_compass_deg(state.heading_rad)) % 360
        throttle = 0 if self.aircraft.captured else 60
        # Airspeed and ground speed differ in wind; the heading is the nose's, not the course.
        self.send(
            self.encoder.vfr_hud_encode(
                state.speed_m_s,
                state.ground_speed_m_s,
                heading_deg,
                throttle,
                self.origin.alt_m + state.up_m,
                state.climb_rate_m_s,
            )
        )

    def _send_mission_current(self) -> None:
        d = self.dialect
        navigator = self.aircraft.navigator
        if not navigator.has_mission:
            state = d.MISSION_STATE_NO_MISSION
        elif navigator.finished:
            state = d.MISSION_STATE_COMPLETE
        elif self.aircraft.mode == MODE_AUTO:
            state = d.MISSION_STATE_ACTIVE
        else:
            state = d.MISSION_STATE_PAUSED
        mission_mode = 1 if self.aircraft.mode == MODE_AUTO else 2
        self.send(
            self.encoder.mission_current_encode(navigator.current_seq, len(navigator.mission), state, mission_mode)
        )

    def _send_autopilot_version(self) -> None:
        d = self.dialect
        capabilities = (
            d.MAV_PROTOCOL_CAPABILITY_MISSION_INT
            | d.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
            | d.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
            | d.MAV_PROTOCOL_CAPABILITY_MAVLINK2
        )
        self.send(
            self.encoder.autopilot_version_encode(
                capabilities, 0x01000000, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, self.system_id
            )
        )

    def _send_home_position(self) -> None:
        home = self._ardupilot_home
        if home is not None:
            lat_e7, lon_e7, alt_m = home.x, home.y, home.z
        else:
            origin = self.origin
            lat_e7, lon_e7, alt_m = to_deg_e7(origin.lat_deg), to_deg_e7(origin.lon_deg), origin.alt_m
        self.send(
            self.encoder.home_position_encode(
                lat_e7, lon_e7, round(alt_m * 1000), 0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0
            )
        )


def _saturated(value: float, bits: int) -> int:
    """value rounded and clamped to a signed integer field of that many bits."""
    limit = 1 << (bits - 1)
    return min(max(round(value), -limit), limit - 1)


class _ParameterTable:
    """The few parameters ground stations ask for. All REAL32; read-only ones ignore PARAM_SET."""

    def __init__(self, link: VehicleLink):
        self._link = link

    def _entries(self) -> list[tuple[str, float, Callable[[float], object] | None]]:
        """(name, value, setter or None for a read-only one); a setter's result is not used."""
        link = self._link
        aircraft = link.aircraft
        navigator = aircraft.navigator
        return [
            ("SYSID_THISMAV", float(aircraft.system_id), None),
            ("TRIM_ARSPD_CM", aircraft.state.speed_m_s * 100.0, lambda value: aircraft.set_speed(value / 100.0)),
            (
                "WP_LOITER_RAD",
                navigator.default_loiter_radius_m,
                lambda value: setattr(navigator, "default_loiter_radius_m", abs(value)),
            ),
            ("SIM_TURN_RAD_M", aircraft.limits.min_turn_radius_m, None),
        ]

    def _send(self, index: int) -> None:
        entries = self._entries()
        name, value, _setter = entries[index]
        link = self._link
        link.send(
            link.encoder.param_value_encode(
                name.encode(), value, link.dialect.MAV_PARAM_TYPE_REAL32, len(entries), index
            )
        )

    def send_all(self) -> None:
        for index in range(len(self._entries())):
            self._send(index)

    def _index_of(self, name: str | bytes) -> int | None:
        text = name.decode() if isinstance(name, bytes) else str(name)
        names = [entry[0] for entry in self._entries()]
        return names.index(text) if text in names else None

    def send_one(self, name: str | bytes, index: int) -> None:
        """PARAM_REQUEST_READ: by index, or by name when the index is negative."""
        found = self._index_of(name) if index < 0 else index
        if found is not None and 0 <= found < len(self._entries()):
            self._send(found)

    def set(self, name: str | bytes, value: float) -> None:
        index = self._index_of(name)
        if index is None:
            return
        setter = self._entries()[index][2]
        if setter is not None and math.isfinite(value) and value > 0:
            setter(float(value))
        self._send(index)
