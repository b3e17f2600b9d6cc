"""Mission files users expect: QGroundControl `.plan` (JSON, mission version 2) and `QGC WPL 110` text.

Both write every item as is, item 0 first. The readers exist so a file can be checked and uploaded;
tests also load the WPL files with pymavlink's own loader (mavwp).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from typing import Any

from links.errors import LinksError
from links.mission_items import DEG_E7_PER_DEG, MissionItem, from_deg_e7, to_deg_e7

WPL_HEADER = "QGC WPL 110"
MAV_AUTOPILOT_GENERIC = 0
MAV_TYPE_FIXED_WING = 1


class MissionFileError(LinksError, ValueError):
    """A mission file is malformed or of an unsupported version."""


def _position_or_zero(item: MissionItem) -> tuple[float, float]:
    return (from_deg_e7(item.x), from_deg_e7(item.y)) if item.is_position else (float(item.x), float(item.y))


def to_qgc_plan(
    items: Sequence[MissionItem],
    cruise_speed_m_s: float | None = None,
    firmware_type: int = MAV_AUTOPILOT_GENERIC,
    vehicle_type: int = MAV_TYPE_FIXED_WING,
) -> dict[str, Any]:
    """A QGroundControl plan document (the JSON QGC writes with File > Save)."""
    plan_items = []
    for index, item in enumerate(items):
        x, y = _position_or_zero(item)
        plan_items.append(
            {
                "type": "SimpleItem",
                "autoContinue": bool(item.autocontinue),
                "command": item.command,
                "doJumpId": index + 1,
                "frame": item.frame,
                "params": [_json_number(value) for value in (*item.params(), x, y, item.z)],
                "Altitude": item.z,
                "AltitudeMode": 1,
                "AMSLAltAboveTerrain": None,
            }
        )
    first_position = next((item for item in items if item.is_position), None)
    home = [first_position.lat_deg, first_position.lon_deg, first_position.z] if first_position else [0, 0, 0]
    return {
        "fileType": "Plan",
        "groundStation": "swarm-recovery",
        "version": 1,
        "mission": {
            "version": 2,
            "firmwareType": firmware_type,
            "vehicleType": vehicle_type,
            "cruiseSpeed": cruise_speed_m_s if cruise_speed_m_s is not None else 15,
            "hoverSpeed": 5,
            "plannedHomePosition": home,
            "items": plan_items,
        },
        "geoFence": {"version": 2, "circles": [], "polygons": []},
        "rallyPoints": {"version": 2, "points": []},
    }


def write_qgc_plan_text(
    items: Sequence[MissionItem],
    cruise_speed_m_s: float | None = None,
    firmware_type: int = MAV_AUTOPILOT_GENERIC,
    vehicle_type: int = MAV_TYPE_FIXED_WING,
) -> str:
    """to_qgc_plan's document as the text of a .plan file."""
    plan = to_qgc_plan(items, cruise_speed_m_s=cruise_speed_m_s, firmware_type=firmware_type, vehicle_type=vehicle_type)
    return json.dumps(plan, indent=2) + "\n"


def read_qgc_plan_text(text: str) -> tuple[MissionItem, ...]:
    try:
        document = json.loads(text)
    except json.JSONDecodeError as error:
        raise MissionFileError(f"not a QGroundControl plan: {error}") from error
    if document.get("fileType") != "Plan" or document.get("mission", {}).get("version") != 2:
        raise MissionFileError("not a QGroundControl plan with mission version 2")
    items = []
    for index, entry in enumerate(document["mission"].get("items", [])):
        if entry.get("type") != "SimpleItem":
            raise MissionFileError(f"item {index}: only SimpleItem is supported, got {entry.get('type')!r}")
        p1, p2, p3, p4, x, y, z = (math.nan if value is None else float(value) for value in entry["params"])
        probe = MissionItem(int(entry["command"]))
        x_int, y_int = (to_deg_e7(x), to_deg_e7(y)) if probe.is_position else (int(x), int(y))
        items.append(
            MissionItem(
                int(entry["command"]),
                int(entry["frame"]),
                p1,
                p2,
                p3,
                p4,
                x_int,
                y_int,
                z,
                int(bool(entry.get("autoContinue", True))),
            )
        )
    return tuple(items)


def write_wpl_text(items: Sequence[MissionItem]) -> str:
    """QGC WPL 110: one tab-separated line per item, `current` set on item 0 as QGC and MAVProxy write.

    Latitude and longitude are written 0.4e-7 deg away from zero from our degE7 value: MAVProxy turns
    them into degE7 with int() (truncating, so 47.4129313 can become 474129312), readers that round
    are unaffected, and both then get exactly our value.
    """
    lines = [WPL_HEADER]
    for index, item in enumerate(items):
        if item.is_position:
            x_text, y_text = _wpl_degrees(item.x), _wpl_degrees(item.y)
        else:
            x_text, y_text = _wpl_number(float(item.x)), _wpl_number(float(item.y))
        fields = [
            str(index),
            "1" if index == 0 else "0",
            str(item.frame),
            str(item.command),
            *(_wpl_number(value) for value in item.params()),
            x_text,
            y_text,
            _wpl_number(item.z),
            str(item.autocontinue),
        ]
        lines.append("\t".join(fields))
    return "\n".join(lines) + "\n"


def read_wpl_text(text: str) -> tuple[MissionItem, ...]:
    lines = [line.strip() for line in text.splitlines()]
    if not lines or lines[0] != WPL_HEADER:
        raise MissionFileError(f"not a {WPL_HEADER} file (first line {lines[0] if lines else ''!r})")
    items = []
    for number, line in enumerate(lines[1:], start=2):
        if not line or line.startswith("#"):
            continue
        fields = line.split()
        if len(fields) != 12:
            raise MissionFileError(f"line {number}: expected 12 fields, got {len(fields)}")
        command = int(fields[3])
        p1, p2, p3, p4, x, y, z = (float(value) for value in fields[4:11])
        x_int, y_int = (to_deg_e7(x), to_deg_e7(y)) if MissionItem(command).is_position else (int(x), int(y))
        items.append(MissionItem(command, int(fields[2]), p1, p2, p3, p4, x_int, y_int, z, int(fields[11])))
    return tuple(items)


def _wpl_degrees(angle_e7: int) -> str:
    return f"{(angle_e7 + math.copysign(0.4, angle_e7)) / DEG_E7_PER_DEG:.9f}"


def _json_number(value: float) -> float | None:
    return None if math.isnan(value) else value


def _wpl_number(value: float) -> str:
    # repr keeps the float exactly, so a written file reads back to the same values.
    return repr(float(value))
