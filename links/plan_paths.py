"""The few fields of a plan JSON file (written by gcs/) that mission encoding and upload need.

Read here on purpose, leniently: links/ must not import gcs/, and a plan file stays usable by these
tools as the full format grows. Fields used: uavs[].id, uavs[].system_id (default: the id),
uavs[].recovered, uavs[].mother_system_id (a plan for several mothers: the mother recovering the UAV, null
for none; absent in a plan for one mother), uavs[].path {start {east_m, north_m, heading_deg}, segments
[{kind: line, length_m} | {kind: arc, length_m, radius_m, turn: left|right}]}, origin {lat_deg, lon_deg,
alt_m} (default links.geodesy.DEFAULT_ORIGIN, 0/0/0) and uav.speed_m_s. Headings are compass degrees.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path as FilePath
from typing import Any

from links.errors import LinksError
from links.geodesy import DEFAULT_ORIGIN, GeodeticPoint
from planner.angles import compass_deg_to_math_rad
from planner.path import Path, Pose, Segment


class PlanFileError(LinksError, ValueError):
    """The plan file is unreadable or a field this tool needs is missing or malformed (named in the message)."""


@dataclass(frozen=True, slots=True)
class PlannedUav:
    uav_id: int
    system_id: int
    recovered: bool
    path: Path | None
    # The mother aircraft recovering it, in a plan for several (its missions name her with DO_FOLLOW); None for one.
    mother_system_id: int | None = None


@dataclass(frozen=True)
class PlanPaths:
    uavs: tuple[PlannedUav, ...]
    origin: GeodeticPoint
    speed_m_s: float | None

    def uav(self, uav_id: int) -> PlannedUav:
        for uav in self.uavs:
            if uav.uav_id == uav_id:
                return uav
        raise PlanFileError(f"uavs: no UAV with id {uav_id} (ids in the plan: {[u.uav_id for u in self.uavs]})")


def load_plan_paths(file: str | FilePath) -> PlanPaths:
    try:
        document = json.loads(FilePath(file).read_text())
    except (OSError, json.JSONDecodeError) as error:
        raise PlanFileError(f"cannot read plan {file}: {error}") from error
    return read_plan_paths(document)


def _object(document: dict[str, Any], name: str) -> dict[str, Any]:
    """document[name], an object, or {} when it is absent or null."""
    entry = document.get(name)
    if entry is None:
        return {}
    if not isinstance(entry, dict):
        raise PlanFileError(f"{name}: must be an object, got {type(entry).__name__}")
    return entry


def read_plan_paths(document: Any) -> PlanPaths:
    if not isinstance(document, dict) or not isinstance(document.get("uavs"), list):
        raise PlanFileError("uavs: a plan needs a list of UAVs")
    uavs = tuple(_uav(entry, f"uavs[{index}]") for index, entry in enumerate(document["uavs"]))
    origin_entry = _object(document, "origin")
    origin = GeodeticPoint(
        _number(origin_entry, "lat_deg", "origin", DEFAULT_ORIGIN.lat_deg),
        _number(origin_entry, "lon_deg", "origin", DEFAULT_ORIGIN.lon_deg),
        _number(origin_entry, "alt_m", "origin", DEFAULT_ORIGIN.alt_m),
    )
    speed = _object(document, "uav").get("speed_m_s")
    if speed is not None and not (
        isinstance(speed, int | float) and not isinstance(speed, bool) and math.isfinite(speed) and speed > 0
    ):
        raise PlanFileError(f"uav.speed_m_s: must be a positive number, got {speed!r}")
    return PlanPaths(uavs, origin, None if speed is None else float(speed))


def _uav(entry: Any, field: str) -> PlannedUav:
    if not isinstance(entry, dict) or not isinstance(entry.get("id"), int):
        raise PlanFileError(f"{field}.id: every UAV needs an integer id")
    system_id = entry.get("system_id") or entry["id"]
    if not isinstance(system_id, int) or not 1 <= system_id <= 255:
        raise PlanFileError(f"{field}.system_id: must be a MAVLink system id 1..255, got {system_id!r}")
    path_entry = entry.get("path")
    path = None if path_entry is None else _path(path_entry, f"{field}.path")
    mother_system_id = entry.get("mother_system_id")
    if mother_system_id is not None and (
        isinstance(mother_system_id, bool) or not isinstance(mother_system_id, int) or not 1 <= mother_system_id <= 255
    ):
        raise PlanFileError(
            f"{field}.mother_system_id: must be a MAVLink system id 1..255 or null, got {mother_system_id!r}"
        )
    return PlannedUav(entry["id"], system_id, bool(entry.get("recovered", path is not None)), path, mother_system_id)


def _path(entry: Any, field: str) -> Path:
    if not isinstance(entry, dict) or not isinstance(entry.get("start"), dict):
        raise PlanFileError(f"{field}.start: a path needs a start pose")
    start = entry["start"]
    pose = Pose(
        _number(start, "east_m", f"{field}.start"),
        _number(start, "north_m", f"{field}.start"),
        compass_deg_to_math_rad(_number(start, "heading_deg", f"{field}.start")),
    )
    segments = entry.get("segments")
    if not isinstance(segments, list):
        raise PlanFileError(f"{field}.segments: must be a list")
    return Path(pose, tuple(_segment(s, f"{field}.segments[{i}]") for i, s in enumerate(segments)))


def _segment(entry: Any, field: str) -> Segment:
    if not isinstance(entry, dict):
        raise PlanFileError(f"{field}: must be an object")
    length_m = _number(entry, "length_m", field)
    if length_m < 0:
        raise PlanFileError(f"{field}.length_m: must be >= 0, got {length_m}")
    if entry.get("kind") == "line":
        return Segment.line(length_m)
    if entry.get("kind") == "arc":
        radius_m = _number(entry, "radius_m", field)
        if radius_m <= 0:
            raise PlanFileError(f"{field}.radius_m: must be positive, got {radius_m}")
        turn = entry.get("turn")
        if turn not in ("left", "right"):
            raise PlanFileError(f"{field}.turn: must be 'left' or 'right', got {turn!r}")
        return Segment((1.0 if turn == "left" else -1.0) / radius_m, length_m)
    raise PlanFileError(f"{field}.kind: must be 'line' or 'arc', got {entry.get('kind')!r}")


def _number(parent: dict[str, Any], key: str, field: str, default: float | None = None) -> float:
    value = parent.get(key, default)
    if not isinstance(value, int | float) or isinstance(value, bool) or not math.isfinite(value):
        raise PlanFileError(f"{field}.{key}: must be a finite number, got {value!r}")
    return float(value)
