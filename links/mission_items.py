"""Mission items as values, the way MISSION_ITEM_INT carries them.

The numbers below are MAVLink's (common.xml); tests/links/test_mission_items.py checks them against
pymavlink's dialect, so this module needs no pymavlink import and encoding stays pure.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_NAV_LOITER_TURNS = 18
MAV_CMD_NAV_ARC_WAYPOINT = 36
# "Begin following a target", param1 its system id (0: stop following). A DO command despite its number, which
# is in MAVLink's NAV range (16..99): a mission names a UAV's mother aircraft with it.
MAV_CMD_DO_FOLLOW = 32
MAV_CMD_DO_CHANGE_SPEED = 178

MAV_FRAME_GLOBAL = 0
MAV_FRAME_MISSION = 2
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3

MAV_MISSION_TYPE_MISSION = 0

SPEED_TYPE_AIRSPEED = 0
SPEED_TYPE_GROUNDSPEED = 1

# Commands whose x/y are a position (degE7) and z an altitude.
POSITION_COMMANDS = frozenset({MAV_CMD_NAV_WAYPOINT, MAV_CMD_NAV_LOITER_TURNS, MAV_CMD_NAV_ARC_WAYPOINT})

DEG_E7_PER_DEG = 10_000_000


def to_deg_e7(angle_deg: float) -> int:
    """degrees -> degE7 with round(): int() would truncate and bias every point by up to 1.1 cm."""
    return int(round(float(angle_deg) * DEG_E7_PER_DEG))


def from_deg_e7(angle_e7: int) -> float:
    return angle_e7 / DEG_E7_PER_DEG


@dataclass(frozen=True, slots=True)
class MissionItem:
    """One mission item. For position commands x, y are latitude and longitude in degE7 and z the
    altitude in metres in `frame`; otherwise x, y, z are plain parameters 5-7."""

    command: int
    frame: int = MAV_FRAME_GLOBAL_RELATIVE_ALT
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0
    autocontinue: int = 1

    @property
    def is_position(self) -> bool:
        return self.command in POSITION_COMMANDS

    @property
    def lat_deg(self) -> float:
        return from_deg_e7(self.x)

    @property
    def lon_deg(self) -> float:
        return from_deg_e7(self.y)

    def params(self) -> tuple[float, float, float, float]:
        return (self.param1, self.param2, self.param3, self.param4)


def float32(value: float) -> float:
    """The value a MAVLink float parameter arrives as (params 1-4 and z are float32 on the wire)."""
    (stored,) = struct.unpack("<f", struct.pack("<f", float(value)))
    return float(stored)


def same_on_the_wire(sent: MissionItem, received: MissionItem, position_tolerance_e7: int = 0) -> bool:
    """True when `received` is what a vehicle stores after being sent `sent` (float32 params, int x/y)."""
    if (sent.command, sent.frame, sent.autocontinue) != (received.command, received.frame, received.autocontinue):
        return False
    for sent_value, received_value in zip((*sent.params(), sent.z), (*received.params(), received.z), strict=True):
        a, b = float32(sent_value), float32(received_value)
        if a != b and not (math.isnan(a) and math.isnan(b)):
            return False
    return abs(sent.x - received.x) <= position_tolerance_e7 and abs(sent.y - received.y) <= position_tolerance_e7
