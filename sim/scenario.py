"""The few fields of the planner's scenario JSON that the simulator needs, parsed here on purpose.

The simulator does not depend on the service's pydantic models (gcs/): it reads only what it flies
and ignores every other field, so the scenario format can grow without breaking it. As in that format,
only `mother.route` and `uavs` are required; the rest defaults to the planner's values
(planner.problem.RecoveryParameters). Airspeeds must be the planner's (1 to 1000 m/s). Headings in the
file are compass degrees (0 = north, clockwise); positions are metres in the local east/north plane
around `origin` (default: links.geodesy's DEFAULT_ORIGIN, as on the ground side).

Several mother aircraft: `mothers: [{system_id, speed_m_s, route, service_time_s?}, ...]` instead of `mother`
(giving both is an error). Each needs her own MAVLink system id, unique and no UAV's; her speed defaults as
`mother.speed_m_s` does and her service time to `recovery.service_time_s`. The single `mother` block is one
mother, whose system id the simulator's settings decide (sim.config).

`wind` (optional, for the simulator: the planner ignores wind, as the paper does) is `{speed_m_s, from_deg,
gusts?: {intensity: light|moderate|severe, or sigma_m_s, seed?, altitude_m?}, mother_speed_type?}`: a steady wind
(its speed and the compass direction it blows FROM) and Dryden turbulence (sim.wind; MIL-F-8785C's intensity and
scale length at altitude_m above ground, default the simulator's cruise altitude, 100 m). No `wind`: calm air. The
steady wind must be slower than every aircraft's airspeed, or it could not make headway. `mother_speed_type` says
how the mothers hold their speed in it: `airspeed` (the default) or `ground_speed` (their route missions'
DO_CHANGE_SPEED is then of the ground-speed type).

`events` (optional, for the simulator: the planner's reader accepts the field and plans without it) lists
faults to inject; see sim.faults. Events given
apart from the document (`extra_events` of parse_scenario) are validated with the scenario's own, as one list.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path as FilePath
from typing import Any

from links.geodesy import DEFAULT_ORIGIN, GeodeticPoint
from planner.angles import compass_deg_to_math_rad
from planner.path import Path, Pose, Segment
from planner.problem import MAX_SPEED_M_S, MIN_SPEED_M_S, RecoveryParameters
from sim.errors import ScenarioError
from sim.faults import (
    CAPTURE_FAILED,
    EVENT_KINDS,
    MOTHER_REROUTE,
    UAV_JOIN,
    UAV_LINK_LOSS,
    UAV_LOITER,
    CaptureFailed,
    FaultEvent,
    MotherReroute,
    UavJoin,
    UavLinkLoss,
    UavLoiter,
    UavStart,
)
from sim.wind import DEFAULT_GUST_ALTITUDE_M, GUST_INTENSITIES, NO_WIND, DrydenGusts, WindField

__all__ = ["SimMother", "SimScenario", "UavStart", "load_scenario", "parse_event_flag", "parse_scenario"]

# The fields each event kind takes; any other is refused, so a misspelt one is not silently ignored.
_EVENT_FIELDS = {
    UAV_LOITER: frozenset({"kind", "at_s", "uav_id", "duration_s"}),
    MOTHER_REROUTE: frozenset({"kind", "at_s", "segments", "system_id"}),
    CAPTURE_FAILED: frozenset({"kind", "at_s", "uav_id"}),
    UAV_JOIN: frozenset({"kind", "at_s", "uavs"}),
    UAV_LINK_LOSS: frozenset({"kind", "at_s", "uav_id", "duration_s"}),
}


@dataclass(frozen=True, slots=True)
class SimMother:
    """One mother aircraft: the scenario's `mother`, or an entry of its `mothers`."""

    speed_m_s: float
    route: Path
    service_time_s: float  # hers, else the scenario's recovery.service_time_s
    system_id: int | None  # None only for a `mother` block without one (the simulator's setting decides)
    field: str  # where she was given, "mother" or "mothers[1]", for messages


@dataclass(frozen=True)
class SimScenario:
    uav_speed_m_s: float
    uav_turn_radius_m: float
    mothers: tuple[SimMother, ...]  # at least one, in the order given
    service_time_s: float  # recovery.service_time_s: the default of every mother's
    uavs: tuple[UavStart, ...]
    origin: GeodeticPoint
    events: tuple[FaultEvent, ...] = ()  # in the order they are applied: by at_s, then as listed
    # Given as `mothers` (each with her system id) rather than as the single `mother` block.
    mothers_listed: bool = False
    wind: WindField = NO_WIND  # the air mass every aircraft flies in (sim.wind)
    # How every mother holds her route's speed (wind.mother_speed_type): as an airspeed (a crewed aircraft's way),
    # or as a ground speed, so that she keeps the calm-air schedule a plan times her by (sim.aircraft).
    mother_speed_type: str = "airspeed"

    @property
    def joined_uavs(self) -> tuple[UavStart, ...]:
        """The UAVs that join in flight (uav_join events), in the order they join."""
        return tuple(start for event in self.events if isinstance(event, UavJoin) for start in event.uavs)

    # The first mother's, as when a scenario had only one.
    @property
    def mother_speed_m_s(self) -> float:
        return self.mothers[0].speed_m_s

    @property
    def mother_route(self) -> Path:
        return self.mothers[0].route

    @property
    def mother_system_id(self) -> int | None:
        """The first mother's system id: the scenario's mother.system_id (None if not given), or mothers[0]'s."""
        return self.mothers[0].system_id


def load_scenario(path: str | FilePath) -> SimScenario:
    """The scenario in a JSON file. `recovery sim` reads files with gcs.scenario_io's stricter reader (size,
    nesting and number limits); this one only makes sure that every failure is a ScenarioError."""
    try:
        document = json.loads(FilePath(path).read_bytes().decode("utf-8-sig"))
    except (OSError, ValueError, RecursionError) as error:  # ValueError: bad JSON, not UTF-8, 5000 digits
        raise ScenarioError("file", f"cannot read {path}: {error}") from None
    return parse_scenario(document)


def parse_scenario(document: dict[str, Any], extra_events: Sequence[tuple[str, Any]] = ()) -> SimScenario:
    """The scenario in a parsed JSON document; ScenarioError (naming the field) if it cannot be flown.

    extra_events are (field name for messages, event object) pairs given apart from the document (the CLI's
    --event and --events), checked with the document's own `events` as one list.
    """
    if not isinstance(document, dict):
        raise ScenarioError("(root)", "must be a JSON object")
    uav = _optional_object(document, "uav")
    recovery = _optional_object(document, "recovery")
    defaults = RecoveryParameters()
    service_time_s = _number(
        recovery, "service_time_s", "recovery.service_time_s", minimum=0.0, default=defaults.service_time_s
    )
    mothers_listed = "mothers" in document
    if mothers_listed and "mother" in document:
        raise ScenarioError(
            "mothers", "give either `mother` (one mother aircraft) or `mothers` (a list of them), not both"
        )
    if mothers_listed:
        mothers = _mothers(document["mothers"], service_time_s)
    else:
        mothers = (_mother(_object(document, "mother"), "mother", service_time_s, system_id_required=False),)
    uavs = _uav_starts(document.get("uavs"), "uavs", may_be_empty=True)
    scenario = SimScenario(
        uav_speed_m_s=_airspeed(uav, "speed_m_s", "uav.speed_m_s", defaults.uav_speed_m_s),
        uav_turn_radius_m=_positive(uav, "turn_radius_m", "uav.turn_radius_m", defaults.uav_turn_radius_m),
        mothers=mothers,
        service_time_s=service_time_s,
        uavs=uavs,
        origin=_origin(document.get("origin")),
        events=_events(document.get("events"), extra_events, uavs),
        mothers_listed=mothers_listed,
        wind=_wind(document.get("wind")),
        mother_speed_type=_mother_speed_type(document.get("wind")),
    )
    check_wind(scenario)
    if mothers_listed:
        _check_mother_ids_are_no_uavs(scenario)
    return scenario


_WIND_FIELDS = frozenset({"speed_m_s", "from_deg", "gusts", "mother_speed_type"})
MOTHER_SPEED_TYPES = ("airspeed", "ground_speed")
_GUST_FIELDS = frozenset({"intensity", "sigma_m_s", "seed", "altitude_m"})


def _wind(value: Any) -> WindField:
    if value is None:
        return NO_WIND
    if not isinstance(value, dict):
        raise ScenarioError("wind", "must be a JSON object {speed_m_s, from_deg, gusts?}")
    _refuse_unknown(value, _WIND_FIELDS, "wind")
    speed_m_s = _number(value, "speed_m_s", "wind.speed_m_s", minimum=0.0, default=0.0)
    from_deg = _number(value, "from_deg", "wind.from_deg", default=0.0)
    gusts = value.get("gusts")
    return WindField(speed_m_s, from_deg % 360.0, None if gusts is None else _gusts(gusts))


def _mother_speed_type(wind: Any) -> str:
    """wind.mother_speed_type (wind itself is checked by _wind first): airspeed unless given."""
    speed_type = wind.get("mother_speed_type", "airspeed") if isinstance(wind, dict) else "airspeed"
    if speed_type not in MOTHER_SPEED_TYPES:
        raise ScenarioError(
            "wind.mother_speed_type", f"must be one of {', '.join(MOTHER_SPEED_TYPES)}, got {speed_type!r}"
        )
    return str(speed_type)


def _gusts(value: Any) -> DrydenGusts:
    if not isinstance(value, dict):
        raise ScenarioError("wind.gusts", "must be a JSON object {intensity or sigma_m_s, seed?, altitude_m?}")
    _refuse_unknown(value, _GUST_FIELDS, "wind.gusts")
    altitude_m = _positive(value, "altitude_m", "wind.gusts.altitude_m", default=DEFAULT_GUST_ALTITUDE_M)
    seed = value.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ScenarioError("wind.gusts.seed", f"must be an integer >= 0, got {seed!r}")
    if ("intensity" in value) == ("sigma_m_s" in value):
        raise ScenarioError(
            "wind.gusts", f"give either intensity ({', '.join(GUST_INTENSITIES)}) or sigma_m_s (m/s), one of them"
        )
    if "intensity" in value:
        intensity = value["intensity"]
        if intensity not in GUST_INTENSITIES:
            raise ScenarioError(
                "wind.gusts.intensity", f"must be one of {', '.join(GUST_INTENSITIES)}, got {intensity!r}"
            )
        return DrydenGusts.of_intensity(intensity, altitude_m, seed)
    return DrydenGusts.of_sigma(_positive(value, "sigma_m_s", "wind.gusts.sigma_m_s"), altitude_m, seed)


def check_wind(scenario: SimScenario) -> None:
    """ScenarioError unless every aircraft is faster than the steady wind (it could not make headway)."""
    wind = scenario.wind
    speeds = [("uav.speed_m_s", scenario.uav_speed_m_s)] + [
        (f"{mother.field}.speed_m_s", mother.speed_m_s) for mother in scenario.mothers
    ]
    field, slowest_m_s = min(speeds, key=lambda named: named[1])
    if wind.speed_m_s >= slowest_m_s:
        raise ScenarioError(
            "wind.speed_m_s",
            f"{wind.speed_m_s:g} m/s is not slower than the airspeed {field} = {slowest_m_s:g} m/s: that aircraft "
            "could not fly upwind",
        )


def _refuse_unknown(value: dict[str, Any], allowed: frozenset[str], field: str) -> None:
    unknown = sorted(str(key) for key in value if key not in allowed)
    if unknown:
        raise ScenarioError(
            f"{field}.{unknown[0]}", f"is not a field of {field} (its fields: {', '.join(sorted(allowed))})"
        )


def _mothers(value: Any, service_time_s: float) -> tuple[SimMother, ...]:
    if not isinstance(value, list) or not value:
        raise ScenarioError("mothers", "must be a non-empty list of {system_id, speed_m_s, route, service_time_s?}")
    mothers: list[SimMother] = []
    for index, entry in enumerate(value):
        field = f"mothers[{index}]"
        if not isinstance(entry, dict):
            raise ScenarioError(field, "must be a JSON object {system_id, speed_m_s, route, service_time_s?}")
        mother = _mother(entry, field, service_time_s, system_id_required=True)
        earlier = next((other for other in mothers if other.system_id == mother.system_id), None)
        if earlier is not None:
            raise ScenarioError(
                f"{field}.system_id",
                f"system id {mother.system_id} is also {earlier.field}'s: each mother needs her own",
            )
        mothers.append(mother)
    return tuple(mothers)


def _mother(entry: dict[str, Any], field: str, service_time_s: float, system_id_required: bool) -> SimMother:
    if system_id_required and entry.get("system_id") is None:
        raise ScenarioError(f"{field}.system_id", "missing: each of several mothers needs her MAVLink system id")
    return SimMother(
        speed_m_s=_airspeed(entry, "speed_m_s", f"{field}.speed_m_s", RecoveryParameters().mother_speed_m_s),
        route=_route(_object(entry, "route", f"{field}.route"), f"{field}.route"),
        service_time_s=_number(entry, "service_time_s", f"{field}.service_time_s", minimum=0.0, default=service_time_s),
        system_id=_optional_system_id(entry, "system_id", f"{field}.system_id"),
        field=field,
    )


def _check_mother_ids_are_no_uavs(scenario: SimScenario) -> None:
    owners = {start.uav_id: f"uavs[{index}]" for index, start in enumerate(scenario.uavs)}
    for event in scenario.events:
        if isinstance(event, UavJoin):
            owners.update({start.uav_id: f"{event.field}.uavs[{i}]" for i, start in enumerate(event.uavs)})
    for mother in scenario.mothers:
        if mother.system_id in owners:
            raise ScenarioError(
                f"{mother.field}.system_id",
                f"system id {mother.system_id} is also the id of the UAV {owners[mother.system_id]}: pick another",
            )


def _object(parent: dict[str, Any], key: str, field: str | None = None) -> dict[str, Any]:
    value = parent.get(key)
    if not isinstance(value, dict):
        raise ScenarioError(field or key, "missing or not a JSON object")
    return value


def _optional_object(parent: dict[str, Any], key: str) -> dict[str, Any]:
    value = parent.get(key, {})
    if not isinstance(value, dict):
        raise ScenarioError(key, "must be a JSON object")
    return value


def _number(
    parent: dict[str, Any], key: str, field: str, minimum: float | None = None, default: float | None = None
) -> float:
    value = parent.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ScenarioError(field, f"must be a finite number, got {value!r}")
    if minimum is not None and value < minimum:
        raise ScenarioError(field, f"must be >= {minimum}, got {value}")
    return float(value)


def _positive(parent: dict[str, Any], key: str, field: str, default: float | None = None) -> float:
    value = _number(parent, key, field, default=default)
    if value <= 0:
        raise ScenarioError(field, f"must be positive, got {value}")
    return value


def _airspeed(parent: dict[str, Any], key: str, field: str, default: float) -> float:
    value = _number(parent, key, field, default=default)
    if not MIN_SPEED_M_S <= value <= MAX_SPEED_M_S:
        raise ScenarioError(
            field, f"must be an airspeed between {MIN_SPEED_M_S:g} and {MAX_SPEED_M_S:g} m/s, got {value:g}"
        )
    return value


def _system_id(value: Any, field: str) -> int:
    # 0 is MAVLink's broadcast address and 255 the ground station's by convention: neither can be a vehicle.
    if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= 254:
        raise ScenarioError(field, f"must be an integer MAVLink system id in 1..254, got {value!r}")
    return value


def _optional_system_id(parent: dict[str, Any], key: str, field: str) -> int | None:
    value = parent.get(key)
    return None if value is None else _system_id(value, field)


def _uav_starts(entries: Any, field: str, may_be_empty: bool) -> tuple[UavStart, ...]:
    """The scenario's UAVs, or those a join brings (which must bring one at least), each id once."""
    if not isinstance(entries, list) or not (entries or may_be_empty):
        what = "a list" if may_be_empty else "a non-empty list"
        raise ScenarioError(field, f"must be {what} of {{id, east_m, north_m, heading_deg}}")
    uavs = tuple(_uav_start(entry, f"{field}[{index}]") for index, entry in enumerate(entries))
    ids = [start.uav_id for start in uavs]
    if len(set(ids)) != len(ids):
        raise ScenarioError(field, f"UAV ids must be unique, got {ids}")
    return uavs


def _uav_start(entry: Any, field: str) -> UavStart:
    if not isinstance(entry, dict):
        raise ScenarioError(field, "must be a JSON object")
    return UavStart(
        uav_id=_system_id(entry.get("id"), f"{field}.id"),
        east_m=_number(entry, "east_m", f"{field}.east_m"),
        north_m=_number(entry, "north_m", f"{field}.north_m"),
        heading_deg=_number(entry, "heading_deg", f"{field}.heading_deg"),
    )


def _route(route: dict[str, Any], field: str) -> Path:
    start = _object(route, "start", f"{field}.start")
    pose = Pose(
        _number(start, "east_m", f"{field}.start.east_m"),
        _number(start, "north_m", f"{field}.start.north_m"),
        compass_deg_to_math_rad(_number(start, "heading_deg", f"{field}.start.heading_deg")),
    )
    entries = route.get("segments")
    if not isinstance(entries, list):
        raise ScenarioError(f"{field}.segments", "must be a list")
    return Path(pose, tuple(_segment(entry, f"{field}.segments[{index}]") for index, entry in enumerate(entries)))


def _segment(entry: Any, field: str) -> Segment:
    if not isinstance(entry, dict):
        raise ScenarioError(field, "must be a JSON object")
    kind = entry.get("kind")
    # Zero is allowed, as in the scenario format: such a segment is a corner (see sim.route_mission).
    length_m = _number(entry, "length_m", f"{field}.length_m", minimum=0.0)
    if kind == "line":
        return Segment.line(length_m)
    if kind == "arc":
        radius_m = _positive(entry, "radius_m", f"{field}.radius_m")
        turn = entry.get("turn")
        if turn not in ("left", "right"):
            raise ScenarioError(f"{field}.turn", f"must be 'left' or 'right', got {turn!r}")
        turn_rad = length_m / radius_m
        return Segment.arc(radius_m, turn_rad if turn == "left" else -turn_rad)
    raise ScenarioError(f"{field}.kind", f"must be 'line' or 'arc', got {kind!r}")


def _origin(value: Any) -> GeodeticPoint:
    if value is None:
        return DEFAULT_ORIGIN
    if not isinstance(value, dict):
        raise ScenarioError("origin", "must be a JSON object {lat_deg, lon_deg, alt_m}")
    lat = _number(value, "lat_deg", "origin.lat_deg")
    lon = _number(value, "lon_deg", "origin.lon_deg")
    if not (-90 < lat < 90 and -180 <= lon <= 180):
        raise ScenarioError("origin", f"lat/lon out of range: {lat}, {lon}")
    alt = _number(value, "alt_m", "origin.alt_m") if "alt_m" in value else DEFAULT_ORIGIN.alt_m
    return GeodeticPoint(lat, lon, alt)


def _events(value: Any, extra_events: Sequence[tuple[str, Any]], uavs: tuple[UavStart, ...]) -> tuple[FaultEvent, ...]:
    if value is None:
        value = []
    if not isinstance(value, list):
        raise ScenarioError("events", "must be a list of {kind, at_s, ...} objects")
    entries = [(f"events[{index}]", entry) for index, entry in enumerate(value)] + list(extra_events)
    parsed = [_event(entry, field) for field, entry in entries]
    # Applied by time, then as listed: every check below follows that order.
    ordered = sorted(parsed, key=lambda event: event.at_s)
    present: dict[int, str] = {start.uav_id: "the scenario's uavs" for start in uavs}
    # Per UAV and kind of fault that lasts (loiter, link loss): when the last one ends, and where it was given.
    ends_s: dict[tuple[int, str], tuple[float, str]] = {}
    for event in ordered:
        if isinstance(event, UavJoin):
            for index, start in enumerate(event.uavs):
                if start.uav_id in present:
                    raise ScenarioError(
                        f"{event.field}.uavs[{index}].id",
                        f"UAV {start.uav_id} is already in {present[start.uav_id]}; a joining UAV needs a new id",
                    )
                present[start.uav_id] = f"the UAVs joined by {event.field}"
        elif isinstance(event, UavLoiter | CaptureFailed | UavLinkLoss):
            if event.uav_id not in present:
                raise ScenarioError(
                    f"{event.field}.uav_id", f"no UAV {event.uav_id} in the scenario (or joined before at_s)"
                )
            if isinstance(event, UavLoiter | UavLinkLoss):
                state = "loitering" if isinstance(event, UavLoiter) else "out of radio contact"
                previous = ends_s.get((event.uav_id, event.kind))
                if previous is not None and event.at_s < previous[0]:
                    raise ScenarioError(
                        f"{event.field}.at_s",
                        f"UAV {event.uav_id} is still {state} then, from {previous[1]} (until "
                        f"{previous[0]:g} s): start it at or after that",
                    )
                ends_s[(event.uav_id, event.kind)] = (event.at_s + event.duration_s, event.field)
    return tuple(ordered)


def _event(entry: Any, field: str) -> FaultEvent:
    if not isinstance(entry, dict):
        raise ScenarioError(field, "must be a JSON object {kind, at_s, ...}")
    kind = entry.get("kind")
    if kind not in EVENT_KINDS:
        raise ScenarioError(f"{field}.kind", f"must be one of {', '.join(EVENT_KINDS)}, got {kind!r}")
    unknown = sorted(str(key) for key in entry if key not in _EVENT_FIELDS[kind])
    if unknown:
        allowed = ", ".join(sorted(_EVENT_FIELDS[kind]))
        raise ScenarioError(f"{field}.{unknown[0]}", f"is not a field of a {kind} event (its fields: {allowed})")
    if "at_s" not in entry:
        raise ScenarioError(f"{field}.at_s", "missing: the simulated time of the event, in seconds from the start")
    at_s = _number(entry, "at_s", f"{field}.at_s", minimum=0.0)
    if kind == UAV_LOITER:
        return UavLoiter(
            at_s,
            _system_id(entry.get("uav_id"), f"{field}.uav_id"),
            _positive(entry, "duration_s", f"{field}.duration_s"),
            field,
        )
    if kind == UAV_LINK_LOSS:
        return UavLinkLoss(
            at_s,
            _system_id(entry.get("uav_id"), f"{field}.uav_id"),
            _positive(entry, "duration_s", f"{field}.duration_s"),
            field,
        )
    if kind == CAPTURE_FAILED:
        return CaptureFailed(at_s, _system_id(entry.get("uav_id"), f"{field}.uav_id"), field)
    if kind == MOTHER_REROUTE:
        segments = entry.get("segments")
        if not isinstance(segments, list) or not segments:
            raise ScenarioError(f"{field}.segments", "must be a non-empty list of route segments (line or arc)")
        return MotherReroute(
            at_s,
            tuple(_segment(segment, f"{field}.segments[{index}]") for index, segment in enumerate(segments)),
            field,
            _optional_system_id(entry, "system_id", f"{field}.system_id"),
        )
    return UavJoin(at_s, _uav_starts(entry.get("uavs"), f"{field}.uavs", may_be_empty=False), field)


def parse_event_flag(text: str, field: str) -> Any:
    """An event given on the command line: 'KIND:key=value,...' with numeric values (the kinds whose fields
    are all numbers: uav_loiter, capture_failed, uav_link_loss), or a JSON object for any kind. ScenarioError
    names `field`."""
    stripped = text.strip()
    if stripped.startswith("{"):
        try:
            return json.loads(stripped)
        except (ValueError, RecursionError) as error:
            raise ScenarioError(field, f"is not a JSON object: {error}") from None
    kind, separator, rest = stripped.partition(":")
    if not separator or not kind:
        raise ScenarioError(
            field,
            "must look like KIND:key=value,... (e.g. uav_loiter:at_s=300,uav_id=5,duration_s=120) or be a "
            f"JSON object, got {text!r}",
        )
    entry: dict[str, Any] = {"kind": kind}
    for pair in filter(None, (part.strip() for part in rest.split(","))):
        key, equals, value = pair.partition("=")
        if not equals or not key:
            raise ScenarioError(field, f"{pair!r} is not key=value")
        entry[key.strip()] = _flag_number(value.strip(), f"{field}.{key.strip()}")
    return entry


def _flag_number(text: str, field: str) -> int | float:
    try:
        return int(text)
    except ValueError:
        pass
    try:
        value = float(text)
    except ValueError:
        raise ScenarioError(field, f"must be a number, got {text!r} (give other values as a JSON object)") from None
    if not math.isfinite(value):
        raise ScenarioError(field, f"must be a finite number, got {text!r}")
    return value
