"""Mission execution: which item is current, what it asks of the guidance law, when it is reached.

This is the part of an autopilot that turns stored mission items into legs to fly. It works in the
local plane; item positions are converted with links.geodesy's LocalFrame around the configured origin.

Semantics (documented, ArduPlane-like):
- Items are flown from seq 0 (from `first_flown_seq`, 1 in the ArduPilot storage mode, whose item 0 is
  home; setting a lower current item starts there instead, as ArduPilot does). A nav item at lat/lon
  0/0 means the vehicle's own position (ArduPilot's
  convention), so a single zeroed item (how MAVSDK "clears" an ArduPilot-type vehicle) is harmless;
  except when the origin is near 0/0 itself, where 0/0 is an ordinary place in the local frame.
  Uploads with a position beyond the local frame's range are refused (MAV_MISSION_INVALID_PARAM5_X).
- NAV_WAYPOINT: a straight leg from the previous waypoint (or from where the vehicle was when the leg
  started, for the first leg and after a loiter) to the item, with cross-track correction. Reached on
  passing the plane through the waypoint perpendicular to the leg, or within param2 metres if set.
  When the next nav item is also a waypoint the corner is flown by (as ArduPlane and PX4 do): the leg
  ends r*tan(turn/2) before the waypoint and an arc of radius r = 1.05 x the vehicle's own minimum,
  tangent to both legs, joins the next leg (reported reached where the arc starts). Turns over 150 deg
  and corners too short for the fillet are flown by overshooting instead. Densified arcs are thus
  flown close to the arc.
- NAV_ARC_WAYPOINT: an arc from the previous position to the exit point (x, y) turning by param1
  degrees (positive clockwise). Reached when the vehicle has swept that angle about the arc centre.
- NAV_LOITER_TURNS: param1 turns (fractions allowed) about (x, y), radius |param3| (positive
  clockwise; 0 or NaN: the default loiter radius). Turns are counted once the vehicle is on the circle.
- NAV_LOITER_TIME (param1 seconds) and NAV_LOITER_UNLIM orbit the same way, by time or forever.
- DO_CHANGE_SPEED: param2 m/s (ignored if <= 0), executed when it becomes current. param1 = 0 sets the airspeed;
  param1 = 1 a ground speed, held as such (sim.aircraft: the airspeed follows the wind along the course). With
  `ground_speed_is_minimum` (ArduPlane), param1 = 1 only sets a minimum ground speed under the cruise speed.
- DO_FOLLOW completes at once, leaving the path alone: it names the UAV's mother (param1, her system id),
  which the recovery reads from the stored mission (sim.mission_items.planned_mother_id).
- Other commands are skipped with a message. After the last item the vehicle holds its heading:
  it keeps flying straight, at its speed and altitude, as it did before it had a mission.
- Altitude: z sets the target altitude (relative frames: above the origin; absolute frames: MSL);
  z = 0 keeps the current target, so no item can fly the aircraft into the ground.
- Legs end where they end, not at the next step: each command says how long the current leg has left to
  fly (NavCommand.leg_remaining_s) and the aircraft ends its step there and asks again (sim.aircraft), so a
  turn starts at its junction. Switching at the first step past it instead flew up to one step (10 m at
  100 m/s and 0.1 s) beyond each junction with the old turn rate, a heading error the guidance then took
  tens of seconds to remove: 1.8 m off a 2 km turn entered from a line and about 2 m behind schedule per
  change of curvature. In wind, that time is at the ground speed along the leg (sim.kinematics).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from links.geodesy import GeodeticPoint, LocalFrame, LocalPoint
from sim import mission_items as mi
from sim.autopilot_path import CirclePath, FlightPath, LinePath
from sim.guidance import GuidanceTuning, circle_turn_rate, line_turn_rate
from sim.kinematics import KinematicState, VehicleLimits, ground_speed_on_course_m_s

# A loiter starts counting turns when the vehicle is within this band of the circle.
_ORBIT_CAPTURE_FRACTION = 0.05
_ORBIT_CAPTURE_MIN_M = 5.0
# Fly-by fillets at this multiple of the vehicle's own minimum turn radius (margin to correct errors).
FLY_BY_RADIUS_FACTOR = 1.05
_TWO_PI = 2.0 * math.pi
# DO_CHANGE_SPEED param1 (SPEED_TYPE_GROUNDSPEED).
_SPEED_TYPE_GROUND = 1
# A leg is done this close to its end: an aircraft that ends its step at the end of a leg (leg_remaining_s)
# lands there only to rounding, and must then see the leg done rather than split its step again.
REACHED_TOLERANCE_M = 1e-3


@dataclass(frozen=True, slots=True)
class ItemReached:
    seq: int


@dataclass(frozen=True, slots=True)
class CurrentChanged:
    seq: int


@dataclass(frozen=True, slots=True)
class NavigatorMessage:
    text: str
    severity: int = 6  # MAV_SEVERITY_INFO


@dataclass(frozen=True, slots=True)
class SpeedChanged:
    speed_m_s: float
    # A ground speed to hold (DO_CHANGE_SPEED param1 = 1), not an airspeed.
    over_ground: bool = False


NavigatorEvent = ItemReached | CurrentChanged | NavigatorMessage | SpeedChanged


@dataclass(frozen=True, slots=True)
class NavCommand:
    turn_rate_rad_s: float
    target_up_m: float
    # Simulated seconds until the current leg ends, flown at the present speed (inf: no end in sight, or
    # none). The command holds until then only: the next leg starts at the end of this one.
    leg_remaining_s: float = math.inf
    # The path the leg follows (None: hold course), for autopilots that track it themselves (sim.autopilot).
    path: FlightPath | None = None


class _LineLeg:
    """Line following towards a waypoint, optionally entered through a fly-by fillet from the previous leg."""

    def __init__(
        self,
        start: LocalPoint,
        end: LocalPoint,
        acceptance_m: float,
        fly_by: _FlyBy | None = None,
        entry: _OrbitLeg | None = None,
    ):
        self.start, self.end, self.acceptance_m = start, end, acceptance_m
        self.length_m = math.hypot(end.east_m - start.east_m, end.north_m - start.north_m)
        self.fly_by = fly_by
        self.entry = entry

    def turn_rate(self, state: KinematicState, limits: VehicleLimits, tuning: GuidanceTuning, time_s: float) -> float:
        if self.entry is not None:
            return self.entry.turn_rate(state, limits, tuning, time_s)
        return line_turn_rate(
            state, self.start.east_m, self.start.north_m, self.end.east_m, self.end.north_m, limits, tuning
        )

    def path(self) -> FlightPath:
        if self.entry is not None:
            return self.entry.path()
        return LinePath(self.start.east_m, self.start.north_m, self.end.east_m, self.end.north_m)

    def is_done(self, state: KinematicState, time_s: float) -> bool:
        if self.entry is not None:
            if not self.entry.is_done(state, time_s):
                return False
            self.entry = None
        if self.length_m < 1e-6:
            return True
        if self._to_go_m(state) <= REACHED_TOLERANCE_M:
            return True
        return (
            self.acceptance_m > 0
            and math.hypot(state.east_m - self.end.east_m, state.north_m - self.end.north_m) <= self.acceptance_m
        )

    def remaining_s(self, state: KinematicState, time_s: float) -> float:
        """Until the plane where this leg ends (its waypoint, or where its fly-by fillet starts) is passed."""
        if self.entry is not None:
            return self.entry.remaining_s(state, time_s)
        if self.length_m < 1e-6:
            return 0.0
        course = math.atan2(self.end.north_m - self.start.north_m, self.end.east_m - self.start.east_m)
        return _time_to_cover_s(max(self._to_go_m(state), 0.0), ground_speed_on_course_m_s(state, course))

    def _to_go_m(self, state: KinematicState) -> float:
        """Along the leg, from the vehicle to where it ends (negative: past it)."""
        dx, dy = self.end.east_m - self.start.east_m, self.end.north_m - self.start.north_m
        along_m = ((state.east_m - self.start.east_m) * dx + (state.north_m - self.start.north_m) * dy) / self.length_m
        anticipation_m = self.fly_by.anticipation_m if self.fly_by is not None else 0.0
        return self.length_m - anticipation_m - along_m

    def exit_fillet(self) -> _OrbitLeg | None:
        """The arc tangent to this leg and the next one, flown from where this leg ended early."""
        fly_by = self.fly_by
        if fly_by is None or fly_by.anticipation_m <= 0 or self.length_m < 1e-6:
            return None
        unit_east = (self.end.east_m - self.start.east_m) / self.length_m
        unit_north = (self.end.north_m - self.start.north_m) / self.length_m
        tangent_east = self.end.east_m - fly_by.anticipation_m * unit_east
        tangent_north = self.end.north_m - fly_by.anticipation_m * unit_north
        radius_m = fly_by.anticipation_m / math.tan(abs(fly_by.turn_rad) / 2.0)
        side = 1.0 if fly_by.turn_rad > 0 else -1.0  # left turns: centre on the left-hand normal
        centre = LocalPoint(tangent_east - side * radius_m * unit_north, tangent_north + side * radius_m * unit_east)
        start_bearing = math.atan2(tangent_north - centre.north_m, tangent_east - centre.east_m)
        return _OrbitLeg(centre, radius_m, fly_by.turn_rad < 0, abs(fly_by.turn_rad), start_bearing_rad=start_bearing)


@dataclass(frozen=True, slots=True)
class _FlyBy:
    anticipation_m: float
    turn_rad: float  # signed, positive left


class _OrbitLeg:
    """Circle following with swept-angle bookkeeping: arcs, loiter turns, loiter time, loiter forever."""

    def __init__(
        self,
        centre: LocalPoint,
        radius_m: float,
        clockwise: bool,
        sweep_rad: float,
        duration_s: float = math.inf,
        start_bearing_rad: float | None = None,
    ):
        self.centre, self.radius_m, self.clockwise = centre, radius_m, clockwise
        self.sweep_rad, self.duration_s = sweep_rad, duration_s
        # Arcs count from their geometric start; loiters from where the vehicle joins the circle.
        self._start_bearing = start_bearing_rad
        self._last_bearing: float | None = None
        self._swept_rad = 0.0
        self._joined_time_s: float | None = None

    def turn_rate(self, state: KinematicState, limits: VehicleLimits, tuning: GuidanceTuning, time_s: float) -> float:
        return circle_turn_rate(
            state, self.centre.east_m, self.centre.north_m, self.radius_m, self.clockwise, limits, tuning
        )

    def path(self) -> FlightPath:
        return CirclePath(self.centre.east_m, self.centre.north_m, self.radius_m, self.clockwise)

    def is_done(self, state: KinematicState, time_s: float) -> bool:
        dx, dy = state.east_m - self.centre.east_m, state.north_m - self.centre.north_m
        bearing = math.atan2(dy, dx)
        direction = -1.0 if self.clockwise else 1.0
        if self._last_bearing is None:
            if self._start_bearing is None:
                band = max(_ORBIT_CAPTURE_FRACTION * self.radius_m, _ORBIT_CAPTURE_MIN_M)
                if abs(math.hypot(dx, dy) - self.radius_m) > band:
                    return False
                self._joined_time_s = time_s
            else:
                self._joined_time_s = time_s
                self._swept_rad = direction * math.remainder(bearing - self._start_bearing, _TWO_PI)
            self._last_bearing = bearing
        else:
            self._swept_rad += direction * math.remainder(bearing - self._last_bearing, _TWO_PI)
            self._last_bearing = bearing
        joined_time_s = self._joined_time_s
        assert joined_time_s is not None  # set with _last_bearing, on the first step on the circle
        to_go_m = (self.sweep_rad - self._swept_rad) * math.hypot(dx, dy)
        return to_go_m <= REACHED_TOLERANCE_M or time_s - joined_time_s >= self.duration_s

    def remaining_s(self, state: KinematicState, time_s: float) -> float:
        """Until the sweep or the duration is done, from the angle swept as of the last is_done (this state's)."""
        if self._joined_time_s is None:
            return math.inf  # a loiter not joined yet: it ends no sooner than it is joined
        dx, dy = state.east_m - self.centre.east_m, state.north_m - self.centre.north_m
        tangent_course = math.atan2(dy, dx) + (-0.5 if self.clockwise else 0.5) * math.pi
        sweep_s = _time_to_cover_s(
            max(self.sweep_rad - self._swept_rad, 0.0) * math.hypot(dx, dy),
            ground_speed_on_course_m_s(state, tangent_course),
        )
        duration_s = self.duration_s - (time_s - self._joined_time_s)
        return max(min(sweep_s, duration_s), 0.0)


def _time_to_cover_s(distance_m: float, ground_speed_m_s: float) -> float:
    """At this ground speed along the leg (in calm air the airspeed); never, when the wind stops all progress."""
    return distance_m / ground_speed_m_s if ground_speed_m_s > 0 else math.inf


# The legs a mission item is flown as.
_Leg = _LineLeg | _OrbitLeg


class Navigator:
    """Holds the active mission and the current item, and turns them into turn-rate commands."""

    def __init__(
        self,
        origin: GeodeticPoint,
        limits: VehicleLimits,
        tuning: GuidanceTuning,
        default_loiter_radius_m: float,
        first_flown_seq: int = 0,
        ground_speed_is_minimum: bool = False,
    ):
        self.origin = origin
        self.limits = limits
        self.tuning = tuning
        self.default_loiter_radius_m = default_loiter_radius_m
        # ArduPilot: 1 (item 0 is home and never flown); set-current below it means this item.
        self.first_flown_seq = first_flown_seq
        # ArduPlane: DO_CHANGE_SPEED with param1 = 1 (ground speed) only sets a minimum ground speed.
        self.ground_speed_is_minimum = ground_speed_is_minimum
        self._cruise_speed_m_s: float | None = None
        self._min_ground_speed_m_s = 0.0
        self.mission: tuple[mi.MissionItem, ...] = ()
        self.current_seq = 0
        self.finished = False
        self._leg: _Leg | None = None
        self._leg_origin: LocalPoint | None = None
        self._target_up_m: float | None = None
        self._events: list[NavigatorEvent] = []
        self._null_island_far: bool | None = None
        self._entry_fillet: _OrbitLeg | None = None

    # -- mission management (called by the MAVLink side) --------------------------------------------------

    def replace_mission(self, items: tuple[mi.MissionItem, ...]) -> None:
        """Install a complete, accepted mission and restart it from its first flown item."""
        self.mission = tuple(items)
        if not self.set_current(self.first_flown_seq):
            # Nothing to fly (ArduPilot: a mission of only its home item): complete at once.
            self.current_seq = 0
            self.finished = True
            self._forget_leg()
            self._events.append(CurrentChanged(0))

    def set_current(self, seq: int) -> bool:
        if self.mission and 0 <= seq < self.first_flown_seq:
            seq = self.first_flown_seq  # as ArduPilot: MISSION_SET_CURRENT 0 starts at item 1
        if self.mission and not 0 <= seq < len(self.mission):
            return False
        self.current_seq = seq if self.mission else 0
        self.finished = False
        self._forget_leg()
        self._events.append(CurrentChanged(self.current_seq))
        return True

    def _forget_leg(self) -> None:
        """Drop the leg in progress: the next item starts from wherever the vehicle is then."""
        self._leg = None
        self._leg_origin = None
        self._entry_fillet = None

    def drain_events(self) -> list[NavigatorEvent]:
        events, self._events = self._events, []
        return events

    @property
    def has_mission(self) -> bool:
        return bool(self.mission)

    # -- flying --------------------------------------------------------------------------------------------

    def command(self, state: KinematicState, time_s: float) -> NavCommand:
        """The turn rate and altitude to fly now; advances through reached items first."""
        if self._target_up_m is None:
            self._target_up_m = state.up_m
        # Each pass either flies the current leg or consumes one item, so this ends within len(mission).
        for _ in range(len(self.mission) + 1):
            if not self.mission or self.finished:
                return NavCommand(0.0, self._target_up_m)
            if self._leg is None:
                self._leg = self._start_item(self.mission[self.current_seq], state)
            if self._leg is not None and not self._leg.is_done(state, time_s):
                return NavCommand(
                    self._leg.turn_rate(state, self.limits, self.tuning, time_s),
                    self._target_up_m,
                    self._leg.remaining_s(state, time_s),
                    self._leg.path(),
                )
            self._advance(state)
        return NavCommand(0.0, self._target_up_m)

    def _advance(self, state: KinematicState) -> None:
        leg = self._leg
        item = self.mission[self.current_seq]
        if item.command in mi.NAV_COMMANDS:
            self._events.append(ItemReached(item.seq))
            # Where the next leg starts: the waypoint or arc exit just reached; after a loiter, wherever
            # the vehicle leaves the circle. DO items leave it unchanged.
            if isinstance(leg, _LineLeg):
                self._leg_origin = leg.end
                self._entry_fillet = leg.exit_fillet()
            elif item.command == mi.NAV_ARC_WAYPOINT:
                self._leg_origin = self._item_position(item, state)
            else:
                self._leg_origin = None
        self._leg = None
        if not isinstance(leg, _LineLeg) and item.command in mi.NAV_COMMANDS:
            self._entry_fillet = None
        if self.current_seq + 1 < len(self.mission):
            self.current_seq += 1
            self._events.append(CurrentChanged(self.current_seq))
        else:
            self.finished = True
            self._events.append(NavigatorMessage("Mission complete: holding course"))

    def _item_position(self, item: mi.MissionItem, state: KinematicState) -> LocalPoint:
        if item.is_at_null_island and self._null_island_is_out_of_range:
            return LocalPoint(state.east_m, state.north_m)
        try:
            return self._to_local(item.lat_deg, item.lon_deg)
        except ValueError:  # out of the local frame's range; uploads are checked, so only a defence
            self._events.append(NavigatorMessage(f"Item {item.seq} out of range: flying to own position", 4))
            return LocalPoint(state.east_m, state.north_m)

    def check_item(self, item: mi.MissionItem) -> int:
        """MISSION_ACCEPTED, or why this vehicle cannot fly the item's position (beyond the local frame)."""
        if item.command not in mi.NAV_COMMANDS or (item.is_at_null_island and self._null_island_is_out_of_range):
            return mi.MISSION_ACCEPTED
        try:
            self._to_local(item.lat_deg, item.lon_deg)
        except ValueError:
            return mi.MISSION_INVALID_PARAM5_X
        return mi.MISSION_ACCEPTED

    def _to_local(self, lat_deg: float, lon_deg: float) -> LocalPoint:
        """A position in the local plane; GeodesyError (a ValueError) beyond the local frame's range."""
        # Built per call rather than held: around an origin LocalFrame refuses (too near a pole) each item
        # position is then refused as out of range, and the vehicle still flies.
        east_m, north_m, _up_m = LocalFrame(self.origin).to_local(lat_deg, lon_deg)
        return LocalPoint(east_m, north_m)

    @property
    def _null_island_is_out_of_range(self) -> bool:
        """Whether lat/lon 0/0 can only mean ArduPilot's 'own position' (it is no place this vehicle flies)."""
        if self._null_island_far is None:
            try:
                self._to_local(0.0, 0.0)
                self._null_island_far = False
            except ValueError:
                self._null_island_far = True
        return self._null_island_far

    def _leg_start(self, state: KinematicState) -> LocalPoint:
        return self._leg_origin if self._leg_origin is not None else LocalPoint(state.east_m, state.north_m)

    def _update_altitude(self, item: mi.MissionItem) -> None:
        if item.z != 0 and math.isfinite(item.z):
            self._target_up_m = item.z - self.origin.alt_m if item.frame in mi.ABSOLUTE_ALT_FRAMES else item.z

    def _start_item(self, item: mi.MissionItem, state: KinematicState) -> _Leg | None:
        """The leg for a nav item, or None for an item that completes at once."""
        if item.command == mi.DO_CHANGE_SPEED:
            if math.isfinite(item.param2) and item.param2 > 0:
                over_ground = item.param1 == _SPEED_TYPE_GROUND and not self.ground_speed_is_minimum
                self._events.append(SpeedChanged(self._speed_after_change(item, state), over_ground))
            return None
        if item.command == mi.DO_FOLLOW:
            return None
        if item.command not in mi.NAV_COMMANDS:
            self._events.append(NavigatorMessage(f"Skipping unsupported command {item.command}", severity=4))
            return None
        self._update_altitude(item)
        target = self._item_position(item, state)
        if item.command == mi.NAV_WAYPOINT:
            acceptance_m = item.param2 if math.isfinite(item.param2) and item.param2 > 0 else 0.0
            start = self._leg_start(state)
            entry, self._entry_fillet = self._entry_fillet, None
            return _LineLeg(start, target, acceptance_m, self._fly_by(start, target, state), entry)
        if item.command == mi.NAV_ARC_WAYPOINT:
            return self._arc_leg(self._leg_start(state), target, item.param1)
        radius_m = abs(item.param3) if math.isfinite(item.param3) and item.param3 != 0 else self.default_loiter_radius_m
        clockwise = not (math.isfinite(item.param3) and item.param3 < 0)
        if item.command == mi.NAV_LOITER_TURNS:
            return _OrbitLeg(target, radius_m, clockwise, sweep_rad=_TWO_PI * item.param1)
        if item.command == mi.NAV_LOITER_TIME:
            return _OrbitLeg(target, radius_m, clockwise, sweep_rad=math.inf, duration_s=item.param1)
        return _OrbitLeg(target, radius_m, clockwise, sweep_rad=math.inf)  # NAV_LOITER_UNLIM

    def _speed_after_change(self, item: mi.MissionItem, state: KinematicState) -> float:
        """The speed to fly after a DO_CHANGE_SPEED whose param2 is a valid speed.

        Without wind, air and ground speed are equal, so a minimum ground speed is a floor under the cruise
        speed: it only speeds the vehicle up when the cruise speed is slower.
        """
        if not self.ground_speed_is_minimum:
            return float(item.param2)
        if self._cruise_speed_m_s is None:
            self._cruise_speed_m_s = state.speed_m_s
        if item.param1 == _SPEED_TYPE_GROUND:
            self._min_ground_speed_m_s = float(item.param2)
        else:
            self._cruise_speed_m_s = float(item.param2)
        return max(self._cruise_speed_m_s, self._min_ground_speed_m_s)

    def _fly_by(self, start: LocalPoint, corner: LocalPoint, state: KinematicState) -> _FlyBy | None:
        """Fly-by geometry if the next nav item is a waypoint (as ArduPlane and PX4 do), else None.

        The fillet radius is FLY_BY_RADIUS_FACTOR times the vehicle's own minimum, so the vehicle still has
        turn rate left to correct errors on it; the anticipation is that radius * tan(turn / 2), capped by
        the legs' lengths (a shorter anticipation means a tighter fillet: never tighter than the vehicle).
        """
        following = next(
            (item for item in self.mission[self.current_seq + 1 :] if item.command in mi.NAV_COMMANDS), None
        )
        if following is None or following.command != mi.NAV_WAYPOINT:
            return None
        after = self._item_position(following, state)
        length_in = math.hypot(corner.east_m - start.east_m, corner.north_m - start.north_m)
        length_out = math.hypot(after.east_m - corner.east_m, after.north_m - corner.north_m)
        if length_in < 1e-6 or length_out < 1e-6:
            return None
        course_in = math.atan2(corner.north_m - start.north_m, corner.east_m - start.east_m)
        course_out = math.atan2(after.north_m - corner.north_m, after.east_m - corner.east_m)
        turn = math.remainder(course_out - course_in, 2.0 * math.pi)
        if abs(turn) < 1e-6 or abs(turn) > math.radians(150.0):
            return None  # straight on, or a reversal better flown by overshooting
        radius_m = FLY_BY_RADIUS_FACTOR * self.limits.min_turn_radius_m
        anticipation_m = radius_m * math.tan(abs(turn) / 2.0)
        limit_m = min(length_in, length_out)
        if anticipation_m > limit_m:
            if limit_m / math.tan(abs(turn) / 2.0) < self.limits.min_turn_radius_m:
                return None
            anticipation_m = limit_m
        return _FlyBy(anticipation_m, turn)

    @staticmethod
    def _arc_leg(start: LocalPoint, end: LocalPoint, arc_angle_deg: float) -> _Leg | None:
        chord_m = math.hypot(end.east_m - start.east_m, end.north_m - start.north_m)
        sweep_rad = math.radians(abs(arc_angle_deg))
        if chord_m < 1e-6:
            return None
        if sweep_rad < 1e-9:
            return _LineLeg(start, end, 0.0)
        arc = arc_geometry(start, end, arc_angle_deg)
        start_bearing = math.atan2(start.north_m - arc.centre.north_m, start.east_m - arc.centre.east_m)
        return _OrbitLeg(arc.centre, arc.radius_m, arc.clockwise, sweep_rad, start_bearing_rad=start_bearing)


@dataclass(frozen=True, slots=True)
class ArcGeometry:
    centre: LocalPoint
    radius_m: float
    clockwise: bool


def arc_geometry(start: LocalPoint, end: LocalPoint, arc_angle_deg: float) -> ArcGeometry:
    """The circle of an arc from start to end that turns by arc_angle_deg (positive clockwise)."""
    chord_east, chord_north = end.east_m - start.east_m, end.north_m - start.north_m
    chord_m = math.hypot(chord_east, chord_north)
    half_angle = 0.5 * math.radians(abs(arc_angle_deg))
    radius_m = chord_m / (2.0 * math.sin(half_angle))
    # Signed distance from the chord's midpoint to the centre, towards the turn side (negative past 180 deg).
    offset_m = radius_m * math.cos(half_angle)
    clockwise = arc_angle_deg > 0
    side = 1.0 if clockwise else -1.0
    # Right-hand normal of the chord direction (east, north) is (north, -east).
    normal_east, normal_north = side * chord_north / chord_m, -side * chord_east / chord_m
    centre = LocalPoint(
        start.east_m + 0.5 * chord_east + offset_m * normal_east,
        start.north_m + 0.5 * chord_north + offset_m * normal_north,
    )
    return ArcGeometry(centre, radius_m, clockwise)
