"""Mission items as the autopilot stores them: MISSION_ITEM_INT fields, as values.

The numbers below are MAVLink's (common.xml); they are spelled out here so the pure flight code does
not need pymavlink. Latitude/longitude are stored as degE7 integers (links.mission_items' scaling), exactly
as received, so a download returns bit for bit what was uploaded.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from links.mission_items import from_deg_e7

# MAV_CMD
NAV_WAYPOINT = 16
NAV_LOITER_UNLIM = 17
NAV_LOITER_TURNS = 18
NAV_LOITER_TIME = 19
NAV_ARC_WAYPOINT = 36
# A DO command despite its number (MAVLink's NAV range is 16..99): param1 the system id to follow, 0 none.
DO_FOLLOW = 32
DO_CHANGE_SPEED = 178
NAV_COMMANDS = frozenset({NAV_WAYPOINT, NAV_LOITER_UNLIM, NAV_LOITER_TURNS, NAV_LOITER_TIME, NAV_ARC_WAYPOINT})
FLOWN_COMMANDS = NAV_COMMANDS | {DO_CHANGE_SPEED}
# DO_FOLLOW param1 (a system id) bounds.
_MAX_SYSTEM_ID = 255

# MAV_FRAME
FRAME_GLOBAL = 0
FRAME_MISSION = 2
FRAME_GLOBAL_RELATIVE_ALT = 3
FRAME_GLOBAL_INT = 5
FRAME_GLOBAL_RELATIVE_ALT_INT = 6
FRAME_GLOBAL_TERRAIN_ALT = 10
FRAME_GLOBAL_TERRAIN_ALT_INT = 11
GLOBAL_FRAMES = frozenset(
    {
        FRAME_GLOBAL,
        FRAME_GLOBAL_RELATIVE_ALT,
        FRAME_GLOBAL_INT,
        FRAME_GLOBAL_RELATIVE_ALT_INT,
        FRAME_GLOBAL_TERRAIN_ALT,
        FRAME_GLOBAL_TERRAIN_ALT_INT,
    }
)
ABSOLUTE_ALT_FRAMES = frozenset({FRAME_GLOBAL, FRAME_GLOBAL_INT})

# MAV_MISSION_TYPE
MISSION_TYPE_MISSION = 0
MISSION_TYPE_ALL = 255

# MAV_MISSION_RESULT
MISSION_ACCEPTED = 0
MISSION_ERROR = 1
MISSION_UNSUPPORTED_FRAME = 2
MISSION_UNSUPPORTED = 3
MISSION_NO_SPACE = 4
MISSION_INVALID_PARAM1 = 6
MISSION_INVALID_PARAM3 = 8
MISSION_INVALID_PARAM5_X = 10
MISSION_INVALID_PARAM6_Y = 11
MISSION_INVALID_SEQUENCE = 13
MISSION_DENIED = 14
MISSION_OPERATION_CANCELLED = 15


@dataclass(frozen=True, slots=True)
class MissionItem:
    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float
    mission_type: int = MISSION_TYPE_MISSION

    @property
    def lat_deg(self) -> float:
        return from_deg_e7(self.x)

    @property
    def lon_deg(self) -> float:
        return from_deg_e7(self.y)

    @property
    def is_at_null_island(self) -> bool:
        """Whether x/y are lat/lon 0/0 exactly: on a nav item, ArduPilot's way of saying 'where the vehicle is'.

        Not links.mission_items' is_position (whether the command carries a position at all). Whether 0/0
        is read as the vehicle's own position is the navigator's decision: near 0/0 it is a real place.
        """
        return self.x == 0 and self.y == 0


def validate_item(item: MissionItem) -> int:
    """MISSION_ACCEPTED, or the MAV_MISSION_RESULT that rejects the whole upload."""
    if item.command in NAV_COMMANDS:
        if item.frame not in GLOBAL_FRAMES:
            return MISSION_UNSUPPORTED_FRAME
        if not -900_000_000 <= item.x <= 900_000_000:
            return MISSION_INVALID_PARAM5_X
        if not -1_800_000_000 <= item.y <= 1_800_000_000:
            return MISSION_INVALID_PARAM6_Y
    # NaN is MAVLink's "unset" for most params and is accepted; the ones below have no default.
    if item.command == NAV_ARC_WAYPOINT and not -359.0 <= item.param1 <= 359.0:
        return MISSION_INVALID_PARAM1
    if item.command == NAV_LOITER_TURNS and not (math.isfinite(item.param1) and item.param1 > 0):
        return MISSION_INVALID_PARAM1
    if item.command == NAV_LOITER_TIME and not (math.isfinite(item.param1) and item.param1 >= 0):
        return MISSION_INVALID_PARAM1
    if item.command == DO_FOLLOW and not (
        math.isfinite(item.param1) and item.param1 == int(item.param1) and 0 <= item.param1 <= _MAX_SYSTEM_ID
    ):
        return MISSION_INVALID_PARAM1  # not a system id: the mission would name no mother anyone can find
    return MISSION_ACCEPTED


def planned_mother_id(mission: Sequence[MissionItem]) -> int | None:
    """The mother a UAV's mission names: param1 of its last DO_FOLLOW item (MAVLink's "begin following a target",
    param1 the target's system id). None when it names none: no DO_FOLLOW, or the last one's param1 is 0 (MAVLink's
    "stop following")."""
    for item in reversed(mission):
        if item.command == DO_FOLLOW:
            system_id = int(item.param1) if math.isfinite(item.param1) else 0
            return system_id or None
    return None
