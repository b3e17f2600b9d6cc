"""The few fields of the planner's scenario JSON that the simulator needs, parsed here on purpose.

The simulator does not depend on the service's pydantic models (gcs/): it reads only what it flies
and ignores every other field, so the scenario format can grow without breaking it. As in that format,
only `mother.route` and `uavs` are required; the rest defaults to the planner's values
(planner.problem.RecoveryParameters). Airspeeds must be the planner's (1 to 1000 m/s). Headings in the
file are compass degrees (0 = north, clockwise); positions are metres in the local east/north plane
around `origin` (default: links.geodesy's DEFAULT_ORIGIN, as on the ground side).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path as FilePath
from typing import Any

from links.geodesy import DEFAULT_ORIGIN, GeodeticPoint
from planner.angles import compass_deg_to_math_rad
from planner.path import Path, Pose, Segment
from planner.problem import MAX_SPEED_M_S, MIN_SPEED_M_S, RecoveryParameters
from sim.errors import ScenarioError


@dataclass(frozen=True, slots=True)
class UavStart:
    uav_id: int
    east_m: float
    north_m: float
    heading_deg: float


@dataclass(frozen=True)
class SimScenario:
    uav_speed_m_s: float
    uav_turn_radius_m: float
    mother_speed_m_s: float
    mother_route: Path
    service_time_s: float
    uavs: tuple[UavStart, ...]
    origin: GeodeticPoint
    mother_system_id: int | None = None  # the scenario's mother.system_id, when it gives one


def load_scenario(path: str | FilePath) -> SimScenario:
    """The scenario in a JSON file. `recovery sim` reads files with gcs.scenario_io's stricter reader (size,
    nesting and number limits); this one only makes sure that every failure is a ScenarioError."""
    try:
        document = json.loads(FilePath(path).read_bytes().decode("utf-8-sig"))
    except (OSError, ValueError, RecursionError) as error:  # ValueError: bad JSON, not UTF-8, 5000 digits
        raise ScenarioError("file", f"cannot read {path}: {error}") from None
    return parse_scenario(document)


def parse_scenario(document: dict[str, Any]) -> SimScenario:
    if not isinstance(document, dict):
        raise ScenarioError("(root)", "must be a JSON object")
    uav = _optional_object(document, "uav")
    mother = _object(document, "mother")
    recovery = _optional_object(document, "recovery")
    defaults = RecoveryParameters()
    uav_entries = document.get("uavs")
    if not isinstance(uav_entries, list):
        raise ScenarioError("uavs", "must be a list of {id, east_m, north_m, heading_deg}")
    uavs = tuple(_uav_start(entry, f"uavs[{index}]") for index, entry in enumerate(uav_entries))
    ids = [start.uav_id for start in uavs]
    if len(set(ids)) != len(ids):
        raise ScenarioError("uavs", f"UAV ids must be unique, got {ids}")
    return SimScenario(
        uav_speed_m_s=_airspeed(uav, "speed_m_s", "uav.speed_m_s", defaults.uav_speed_m_s),
        uav_turn_radius_m=_positive(uav, "turn_radius_m", "uav.turn_radius_m", defaults.uav_turn_radius_m),
        mother_speed_m_s=_airspeed(mother, "speed_m_s", "mother.speed_m_s", defaults.mother_speed_m_s),
        mother_route=_route(_object(mother, "route", "mother.route"), "mother.route"),
        service_time_s=_number(
            recovery, "service_time_s", "recovery.service_time_s", minimum=0.0, default=defaults.service_time_s
        ),
        uavs=uavs,
        origin=_origin(document.get("origin")),
        mother_system_id=_optional_system_id(mother, "system_id", "mother.system_id"),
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
