"""A planner path to MAVLink mission items and back, in profiles that suit different autopilots.

Profiles (the first item is always DO_CHANGE_SPEED when a speed is given, then DO_FOLLOW when a mother is
named, then the path's start point as a NAV_WAYPOINT, which makes the start of the path the point the vehicle
first flies to):

- `arc` (default): NAV_WAYPOINT at each line end, NAV_ARC_WAYPOINT (cmd 36) for arcs: param1 the arc
  angle in degrees, positive clockwise, x/y the exit point; the arc starts at the previous position.
  Arcs are split into equal pieces of at most `max_arc_piece_deg` (180 by default). The spec only
  needs pieces under 359 deg; 180 keeps the chord long, so degE7 rounding of the end points moves the
  decoded arc by no more than it moves the points themselves (a 358 deg arc has a chord 3% of its radius
  and would magnify the rounding thirty-fold).
- `loiter`: full circles as NAV_LOITER_TURNS (cmd 18: param1 whole turns, param3 radius, positive
  clockwise, x/y the circle's centre; the preceding waypoint is the tangent point where the circle is
  entered and left). Other arcs are densified as in `waypoints`. Meant for ArduPlane, which flies loiter
  turns but not arc waypoints.
- `waypoints`: every arc densified into NAV_WAYPOINTs lying on the arc, so the polyline deviates from it
  by at most `chord_tolerance_m` (the sagitta). The polyline is shorter than the arc; the length change
  is reported in EncodedMission.length_change_m. For PX4 and anything that only flies straight lines.

Decoding turns items back into a planner Path. Headings are not in the items, so they are rebuilt from
geometry: a line's from its two end points, an arc's from its chord and param1. Heading jumps (the
corners of a polyline, and the microradian mismatches degE7 rounding leaves where legs meet) become
turns on a 1 micrometre radius (CORNER_RADIUS_M); jumps over CORNER_TOLERANCE_RAD are counted as
corners. So a waypoints mission still decodes to a Path that samples the polyline exactly.

With several mother aircraft, `mother_system_id` names the UAV's own: a MAV_CMD_DO_FOLLOW item (param1 her system
id, the MAVLink target of "begin following") right after the speed change, so it is in force from the start of the
mission. It carries no geometry: decoding reads it into DecodedMission.mother_system_id and the path is the same.
Without it (the default) missions are as they always were.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum

from links.errors import LinksError
from links.geodesy import LocalFrame
from links.mission_items import (
    MAV_CMD_DO_CHANGE_SPEED,
    MAV_CMD_DO_FOLLOW,
    MAV_CMD_NAV_ARC_WAYPOINT,
    MAV_CMD_NAV_LOITER_TURNS,
    MAV_CMD_NAV_WAYPOINT,
    MAV_FRAME_GLOBAL_RELATIVE_ALT,
    MAV_FRAME_MISSION,
    SPEED_TYPE_AIRSPEED,
    SPEED_TYPE_GROUNDSPEED,
    MissionItem,
    from_deg_e7,
    to_deg_e7,
)
from planner.angles import wrap_to_pi
from planner.path import Path, Pose, Segment, advance_pose


class MissionProfile(StrEnum):
    """How a path's arcs become mission items (see the module docstring)."""

    ARC = "arc"
    LOITER = "loiter"
    WAYPOINTS = "waypoints"


# The profiles' names, e.g. for a command line's choices.
PROFILES = tuple(profile.value for profile in MissionProfile)
DEFAULT_PROFILE = MissionProfile.ARC

# A corner (heading jump) in a decoded path is a turn on this radius: tiny enough that positions are
# the polyline's to a micrometre, finite so Path can integrate it.
CORNER_RADIUS_M = 1e-6
# Heading jumps above this are reported as corners; smaller ones come from degE7 rounding of short legs.
CORNER_TOLERANCE_RAD = 0.02
_FULL_TURN = 2.0 * math.pi
# Adjacent segments whose curvatures differ less than this are one segment.
_SAME_CURVATURE_PER_M = 1e-12
# Segments shorter than this are dropped before encoding.
_EMPTY_SEGMENT_M = 1e-6
# Chords finer than this (a sagitta of 10 cm) only multiply waypoints: no autopilot tracks a path that closely.
MIN_CHORD_TOLERANCE_M = 0.1


class EncodingError(LinksError, ValueError):
    """A path or a set of options cannot be encoded, or items cannot be decoded into a path."""


# With loiter_radius_step_m set, a loiter radius is stored as a count of steps in one byte, as ArduPilot's
# AP_Mission does above 255 m: 255 steps at most.
LOITER_RADIUS_STEPS_STORED = 255


@dataclass(frozen=True, slots=True)
class EncodingOptions:
    # A profile's name is accepted too, and taken as the MissionProfile it names.
    profile: MissionProfile = DEFAULT_PROFILE
    # None: no DO_CHANGE_SPEED item.
    speed_m_s: float | None = None
    # DO_CHANGE_SPEED param1. Airspeed (0) by default: ArduPlane and PX4 both take it as the cruise target.
    # ArduPlane reads ground speed (1) as the minimum ground speed only (Plane::do_change_speed), so the
    # planned speed would never be flown. Choose 1 for an autopilot that flies a ground speed target; the item
    # then follows the start waypoint (encode_path says why).
    speed_type: int = SPEED_TYPE_AIRSPEED
    altitude_m: float = 100.0
    altitude_frame: int = MAV_FRAME_GLOBAL_RELATIVE_ALT
    chord_tolerance_m: float = 1.0
    max_arc_piece_deg: float = 180.0
    # ArduPilot keeps its home position in item 0 and overwrites whatever is uploaded there; True puts a
    # placeholder waypoint (the start point) first so the speed change and the path survive.
    leading_home_item: bool = False
    # `loiter` profile: the step in which the autopilot stores a loiter radius (ArduPlane: 10 m above
    # 255 m). The radius is rounded to it, the circle stays tangent at the same point, and the length
    # change (2 pi turns x the rounding) is reported instead of being discovered in flight.
    loiter_radius_step_m: float | None = None
    # The UAV's mother aircraft (her MAVLink system id), named by a DO_FOLLOW item; None: no such item.
    mother_system_id: int | None = None

    def __post_init__(self) -> None:
        if self.profile not in PROFILES:
            raise EncodingError(f"unknown profile {self.profile!r}: choose one of {', '.join(PROFILES)}")
        object.__setattr__(self, "profile", MissionProfile(self.profile))
        if self.speed_m_s is not None and not (math.isfinite(self.speed_m_s) and self.speed_m_s > 0):
            raise EncodingError(f"speed_m_s must be positive, got {self.speed_m_s}")
        if self.speed_type not in (SPEED_TYPE_AIRSPEED, SPEED_TYPE_GROUNDSPEED):
            raise EncodingError(
                f"speed_type must be {SPEED_TYPE_AIRSPEED} (airspeed) or {SPEED_TYPE_GROUNDSPEED} "
                f"(ground speed), got {self.speed_type}"
            )
        if not (math.isfinite(self.chord_tolerance_m) and self.chord_tolerance_m >= MIN_CHORD_TOLERANCE_M):
            raise EncodingError(
                f"chord_tolerance_m must be at least {MIN_CHORD_TOLERANCE_M} m (finer makes millions "
                f"of waypoints and no autopilot flies closer), got {self.chord_tolerance_m}"
            )
        if not 1.0 <= self.max_arc_piece_deg < 359.0:
            raise EncodingError(f"max_arc_piece_deg must be in [1, 359), got {self.max_arc_piece_deg}")
        if self.loiter_radius_step_m is not None and not self.loiter_radius_step_m > 0:
            raise EncodingError(f"loiter_radius_step_m must be positive, got {self.loiter_radius_step_m}")
        if not math.isfinite(self.altitude_m):
            raise EncodingError(f"altitude_m must be finite, got {self.altitude_m}")
        mother = self.mother_system_id
        if mother is not None and (isinstance(mother, bool) or not isinstance(mother, int) or not 1 <= mother <= 255):
            raise EncodingError(f"mother_system_id must be a MAVLink system id 1..255, got {mother!r}")


def arc_piece_count(segment: Segment, max_arc_piece_deg: float) -> int:
    """How many NAV_ARC_WAYPOINT items fly an arc (`arc` profile)."""
    return max(1, math.ceil(abs(math.degrees(segment.turn_rad)) / max_arc_piece_deg - 1e-9))


def densified_piece_count(segment: Segment, chord_tolerance_m: float) -> int:
    """How many chords fly an arc within the tolerance: the largest angle per chord keeps its sagitta
    R (1 - cos(phi / 2)) within chord_tolerance_m."""
    radius_m = segment.radius_m
    max_piece_rad = math.pi if chord_tolerance_m >= radius_m else 2.0 * math.acos(1.0 - chord_tolerance_m / radius_m)
    if not max_piece_rad > 0:
        return 1  # a radius beyond 2^52 tolerances: within any flyable length the arc is straight to 1 ulp
    return max(1, math.ceil(abs(segment.turn_rad) / max_piece_rad - 1e-9))


@dataclass(frozen=True, slots=True)
class _LoiterSplit:
    """How the `loiter` profile flies an arc: full_turns loiter turns at radius_m (0 turns: none), then the rest
    of the arc as chords (None: nothing left)."""

    full_turns: int
    radius_m: float
    rest: Segment | None


def _loiter_split(segment: Segment, options: EncodingOptions) -> _LoiterSplit:
    full_turns = math.floor(abs(segment.turn_rad) / _FULL_TURN + 1e-9)
    if full_turns < 1:
        return _LoiterSplit(0, 0.0, segment)
    radius_m = segment.radius_m
    step_m = options.loiter_radius_step_m
    if step_m is not None:
        radius_m = max(step_m, round(radius_m / step_m) * step_m)
        if radius_m > LOITER_RADIUS_STEPS_STORED * step_m:
            # The autopilot cannot store this radius (ArduPlane: 255 steps of 10 m, 2550 m at most;
            # homotopy-2 loops reach 2R = 4 km): fly the circle as waypoints instead.
            return _LoiterSplit(0, 0.0, segment)
    remaining_m = segment.length_m - full_turns * _FULL_TURN * segment.radius_m
    rest = Segment(segment.curvature_per_m, remaining_m) if remaining_m > _EMPTY_SEGMENT_M else None
    return _LoiterSplit(full_turns, radius_m, rest)


def without_rounding_turns(path: Path) -> Path:
    """The decoded path as a person should read it: the corner turns that only absorb degE7 rounding where legs
    meet (CORNER_RADIUS_M arcs turning no more than CORNER_TOLERANCE_RAD) left out. Real corners stay. Positions
    move by at most a couple of centimetres; plan on the decoded path itself, which is exact."""
    kept = tuple(
        segment
        for segment in path.segments
        if not (
            segment.length_m <= 2.0 * CORNER_RADIUS_M * CORNER_TOLERANCE_RAD
            and abs(segment.turn_rad) <= CORNER_TOLERANCE_RAD
        )
    )
    return Path(path.start, kept)


def count_items(path: Path, options: EncodingOptions = EncodingOptions()) -> int:
    """How many items encode_path(path, ..., options) makes, without making them: to refuse a mission too
    large for the autopilot (MAVLink counts items in 16 bits) before spending the time to build it."""
    count = int(options.leading_home_item) + int(options.speed_m_s is not None) + 1
    count += int(options.mother_system_id is not None)
    for segment in canonical_segments(path):
        if segment.is_line:
            count += 1
        elif options.profile == MissionProfile.ARC:
            count += arc_piece_count(segment, options.max_arc_piece_deg)
        elif options.profile == MissionProfile.LOITER:
            split = _loiter_split(segment, options)
            count += (split.full_turns > 0) + (
                densified_piece_count(split.rest, options.chord_tolerance_m) if split.rest is not None else 0
            )
        else:
            count += densified_piece_count(segment, options.chord_tolerance_m)
    return count


@dataclass(frozen=True)
class EncodedMission:
    items: tuple[MissionItem, ...]
    profile: MissionProfile
    path_length_m: float
    # Length of the geometry the items describe: the path's for `arc` and full loiter circles, the
    # polyline's where arcs were densified.
    mission_length_m: float
    chord_tolerance_m: float

    @property
    def length_change_m(self) -> float:
        return self.mission_length_m - self.path_length_m


@dataclass(frozen=True, slots=True)
class ItemLeg:
    """What one position item flies, as arc lengths along the decoded path: from where the previous position item
    left off (its corner turn included) to the item's own point. seq is the item's place in the mission as given to
    decode_mission, the skipped leading items counted (ArduPilot's home is item 0), as a vehicle's MISSION_CURRENT
    names it. The legs tile the path: each starts where the one before ends, the first at 0, the last at its end."""

    seq: int
    start_m: float
    end_m: float


@dataclass(frozen=True)
class DecodedMission:
    path: Path
    speed_m_s: float | None
    altitude_m: float | None
    corner_count: int
    # Commands that carry no geometry and were passed over (e.g. DO_ commands other than speed and follow).
    skipped_commands: tuple[int, ...]
    # The mother the last DO_FOLLOW names (its param1); None without one, or when it is 0 (MAVLink's "stop").
    mother_system_id: int | None = None
    # The stretch of the path each position item flies, in route order (see ItemLeg).
    item_legs: tuple[ItemLeg, ...] = ()


def leg_of_item(item_legs: Sequence[ItemLeg], seq: int | None) -> ItemLeg | None:
    """The leg mission item `seq` flies (e.g. a vehicle's MISSION_CURRENT): None for None, the first position (no
    leg ends there), an item without geometry (a speed change, ArduPilot's home) or a seq outside the mission."""
    return next((leg for leg in item_legs if leg.seq == seq), None)


def canonical_segments(path: Path) -> tuple[Segment, ...]:
    """The path's segments with empty ones dropped and neighbours of equal curvature merged."""
    merged: list[Segment] = []
    for segment in path.segments:
        if segment.length_m <= _EMPTY_SEGMENT_M:
            continue
        if merged and abs(merged[-1].curvature_per_m - segment.curvature_per_m) <= _SAME_CURVATURE_PER_M:
            merged[-1] = Segment(merged[-1].curvature_per_m, merged[-1].length_m + segment.length_m)
        else:
            merged.append(segment)
    return tuple(merged)


def encode_path(path: Path, frame: LocalFrame, options: EncodingOptions = EncodingOptions()) -> EncodedMission:
    """Mission items that fly `path` (local plane of `frame`) in the chosen profile."""
    encoder = _Encoder(frame, options)
    if options.leading_home_item:
        encoder.add_waypoint(path.start)
    speed_change = (
        None
        if options.speed_m_s is None
        else MissionItem(
            MAV_CMD_DO_CHANGE_SPEED,
            MAV_FRAME_MISSION,
            float(options.speed_type),
            float(options.speed_m_s),
            -1.0,
            0.0,
            0,
            0,
            0.0,
        )
    )
    # A ground speed takes effect at the path's start, not before: a live plan predicts each UAV to its start at
    # the speed it makes good now (gcs.services.live_problem), which in wind is not the ground speed it is to hold.
    # An airspeed is set first, as always (it is the one the UAV flies already when the plan is its own).
    speed_at_start = options.speed_type == SPEED_TYPE_GROUNDSPEED
    if speed_change is not None and not speed_at_start:
        encoder.items.append(speed_change)
    if options.mother_system_id is not None:
        encoder.items.append(MissionItem(MAV_CMD_DO_FOLLOW, MAV_FRAME_MISSION, float(options.mother_system_id)))
    pose = path.start
    encoder.add_waypoint(pose)
    if speed_change is not None and speed_at_start:
        encoder.items.append(speed_change)
    for segment in canonical_segments(path):
        if segment.is_line:
            pose = advance_pose(pose, segment)
            encoder.add_waypoint(pose)
            encoder.mission_length_m += segment.length_m
        elif options.profile == MissionProfile.ARC:
            pose = encoder.add_arc_pieces(pose, segment)
        elif options.profile == MissionProfile.LOITER:
            pose = encoder.add_loiter_then_densify(pose, segment)
        else:
            pose = encoder.add_densified_arc(pose, segment)
    return EncodedMission(
        tuple(encoder.items), options.profile, path.length_m, encoder.mission_length_m, options.chord_tolerance_m
    )


class _Encoder:
    """Accumulates items; one method per way of flying a segment."""

    def __init__(self, frame: LocalFrame, options: EncodingOptions):
        self.frame = frame
        self.options = options
        self.items: list[MissionItem] = []
        self.mission_length_m = 0.0

    def _position_item(
        self, command: int, east_m: float, north_m: float, param1: float = 0.0, param3: float = 0.0
    ) -> MissionItem:
        lat_deg, lon_deg, _ = self.frame.to_geodetic(east_m, north_m)
        return MissionItem(
            command,
            self.options.altitude_frame,
            param1=param1,
            param3=param3,
            x=to_deg_e7(lat_deg),
            y=to_deg_e7(lon_deg),
            z=float(self.options.altitude_m),
        )

    def add_waypoint(self, pose: Pose) -> None:
        self.items.append(self._position_item(MAV_CMD_NAV_WAYPOINT, pose.east_m, pose.north_m))

    def add_arc_pieces(self, pose: Pose, segment: Segment) -> Pose:
        pieces = arc_piece_count(segment, self.options.max_arc_piece_deg)
        piece = Segment(segment.curvature_per_m, segment.length_m / pieces)
        for _ in range(pieces):
            pose = advance_pose(pose, piece)
            # MAVLink's arc angle is positive clockwise; the planner's turn is positive left.
            self.items.append(
                self._position_item(
                    MAV_CMD_NAV_ARC_WAYPOINT, pose.east_m, pose.north_m, param1=-math.degrees(piece.turn_rad)
                )
            )
        self.mission_length_m += segment.length_m
        return pose

    def add_loiter_then_densify(self, pose: Pose, segment: Segment) -> Pose:
        split = _loiter_split(segment, self.options)
        if split.full_turns:
            side = 1.0 if segment.curvature_per_m > 0 else -1.0
            centre_east = pose.east_m - side * split.radius_m * math.sin(pose.heading_rad)
            centre_north = pose.north_m + side * split.radius_m * math.cos(pose.heading_rad)
            self.items.append(
                self._position_item(
                    MAV_CMD_NAV_LOITER_TURNS,
                    centre_east,
                    centre_north,
                    param1=float(split.full_turns),
                    param3=-side * split.radius_m,
                )
            )
            self.mission_length_m += split.full_turns * _FULL_TURN * split.radius_m
        return pose if split.rest is None else self.add_densified_arc(pose, split.rest)

    def add_densified_arc(self, pose: Pose, segment: Segment) -> Pose:
        pieces = densified_piece_count(segment, self.options.chord_tolerance_m)
        piece = Segment(segment.curvature_per_m, segment.length_m / pieces)
        chord_m = 2.0 * segment.radius_m * math.sin(abs(piece.turn_rad) / 2.0)
        for _ in range(pieces):
            pose = advance_pose(pose, piece)
            self.items.append(self._position_item(MAV_CMD_NAV_WAYPOINT, pose.east_m, pose.north_m))
        self.mission_length_m += pieces * chord_m
        return pose


# ---------------------------------------------------------------------------------------------- decoding


@dataclass(frozen=True, slots=True)
class _Leg:
    """One piece of geometry between two known points, in the local plane."""

    kind: str  # "line", "arc" or "circle"
    start: tuple[float, float]
    end: tuple[float, float]
    item_index: int  # the item it ends at, among the items decoded (after skip_items)
    turn_rad: float = 0.0  # arcs and circles, positive left
    radius_m: float = 0.0  # circles only (arcs take theirs from the end points)
    centre: tuple[float, float] | None = None  # circles only


def decode_mission(items: Sequence[MissionItem], frame: LocalFrame, skip_items: int = 0) -> DecodedMission:
    """The path that `items` describe (inverse of encode_path for every profile).

    Each leg is rebuilt from its own two end points (and, for an arc, its angle), so its displacement is
    exactly the rounded chord and rounding errors never accumulate along the path. The headings where
    legs meet then differ by about rounding/leg length (microradians); those differences, and real
    corners, become corner turns. skip_items leaves out that many leading items, e.g. 1 for ArduPilot's
    home in item 0. DecodedMission.item_legs says which stretch of the path each position item flies.
    """
    legs, speed_m_s, altitude_m, skipped = _legs_from_items(items[skip_items:], frame)
    mother_system_id = _named_mother(items[skip_items:])
    if not legs:
        raise EncodingError("the mission has fewer than two positions: there is no path to decode")
    start = Pose(legs[0].start[0], legs[0].start[1], _leg_start_heading(legs[0]))
    segments: list[Segment] = []
    item_legs: list[ItemLeg] = []
    corners = 0
    heading = start.heading_rad
    along_m = 0.0
    for leg in legs:
        leg_start_m = along_m
        delta = wrap_to_pi(_leg_start_heading(leg) - heading)
        if abs(delta) > 1e-12:
            segments.append(Segment.arc(CORNER_RADIUS_M, delta))
            corners += abs(delta) > CORNER_TOLERANCE_RAD
            along_m += segments[-1].length_m
        segment = _leg_segment(leg)
        segments.append(segment)
        along_m += segment.length_m  # summed in route order, as planner.route measures along-track
        heading = _leg_start_heading(leg) + segment.turn_rad
        item_legs.append(ItemLeg(skip_items + leg.item_index, leg_start_m, along_m))
    return DecodedMission(
        Path(start, tuple(segments)),
        speed_m_s,
        altitude_m,
        corners,
        tuple(skipped),
        mother_system_id,
        tuple(item_legs),
    )


def _named_mother(items: Sequence[MissionItem]) -> int | None:
    follows = [item for item in items if item.command == MAV_CMD_DO_FOLLOW]
    if not follows:
        return None
    param1 = follows[-1].param1
    if not (math.isfinite(param1) and param1 == int(param1) and 0 <= param1 <= 255):
        raise EncodingError(f"DO_FOLLOW param1 {param1} is not a MAVLink system id (0..255)")
    return int(param1) or None


def _leg_start_heading(leg: _Leg) -> float:
    if leg.kind == "line":
        return _direction(leg.start, leg.end)
    if leg.kind == "arc":
        # A circular arc leaves at half its turn off the chord.
        return _direction(leg.start, leg.end) - leg.turn_rad / 2.0
    if leg.centre is None:
        raise EncodingError(f"a {leg.kind} leg needs its centre")  # _legs_from_items always gives circles one
    side = 1.0 if leg.turn_rad > 0 else -1.0
    return _direction(leg.start, leg.centre) - side * math.pi / 2.0


def _leg_segment(leg: _Leg) -> Segment:
    chord_m = math.dist(leg.start, leg.end)
    if leg.kind == "line":
        return Segment.line(chord_m)
    if leg.kind == "arc":
        return Segment.arc(chord_m / (2.0 * math.sin(abs(leg.turn_rad) / 2.0)), leg.turn_rad)
    return Segment.arc(leg.radius_m, leg.turn_rad)


def _legs_from_items(
    items: Sequence[MissionItem], frame: LocalFrame
) -> tuple[list[_Leg], float | None, float | None, list[int]]:
    """The legs, the speed (DO_CHANGE_SPEED), the altitude (of the last position) and the commands passed over."""
    legs: list[_Leg] = []
    speed_m_s: float | None = None
    altitude_m: float | None = None
    skipped: list[int] = []
    previous: tuple[float, float] | None = None
    for index, item in enumerate(items):
        if item.command == MAV_CMD_DO_CHANGE_SPEED:
            # Any speed type (airspeed, ground speed...) is the planned speed; -1 and 0 mean "no change".
            if item.param2 > 0:
                speed_m_s = float(item.param2)
            continue
        if item.command == MAV_CMD_DO_FOLLOW:
            continue  # no geometry: who the mother is (decode_mission reads it)
        if not item.is_position:
            if 16 <= item.command < 100:
                # A NAV command we cannot turn into lines and arcs (take-off, land, timed loiter...).
                raise EncodingError(f"item {index}: navigation command {item.command} has no line/arc meaning")
            skipped.append(item.command)
            continue
        east, north, _ = frame.to_local(from_deg_e7(item.x), from_deg_e7(item.y))
        point = (float(east), float(north))
        altitude_m = float(item.z)
        if item.command == MAV_CMD_NAV_WAYPOINT:
            if previous is not None and math.dist(previous, point) > 1e-6:
                legs.append(_Leg("line", previous, point, index))
            previous = point
            continue
        if previous is None:
            raise EncodingError(f"item {index}: command {item.command} needs a waypoint before it (its start)")
        if item.command == MAV_CMD_NAV_ARC_WAYPOINT:
            if not 0.0 < abs(item.param1) < 360.0:
                raise EncodingError(f"item {index}: arc angle {item.param1} deg outside (-360, 360) or zero")
            legs.append(_Leg("arc", previous, point, index, turn_rad=-math.radians(item.param1)))
            previous = point
        else:  # LOITER_TURNS: circles around `point`, entered and left at `previous`
            radius_m = abs(float(item.param3)) or math.dist(previous, point)
            if abs(math.dist(previous, point) - radius_m) > max(1.0, 1e-3 * radius_m):
                raise EncodingError(
                    f"item {index}: loiter circle of radius {radius_m:.1f} m is "
                    f"{math.dist(previous, point):.1f} m from the previous waypoint; it must pass through it"
                )
            # param3 positive = clockwise = a right turn, negative in the planner's convention.
            direction = -1.0 if item.param3 > 0 else 1.0
            turn = direction * _FULL_TURN * float(item.param1)
            legs.append(_Leg("circle", previous, previous, index, turn_rad=turn, radius_m=radius_m, centre=point))
            if float(item.param1) != round(float(item.param1)):
                raise EncodingError(f"item {index}: {item.param1} loiter turns; only whole turns decode")
    return legs, speed_m_s, altitude_m, skipped


def _direction(start: tuple[float, float], end: tuple[float, float]) -> float:
    return math.atan2(end[1] - start[1], end[0] - start[0])
