"""How ArduPilot's AP_Mission stores a mission, for the opt-in `mission_storage="ardupilot"` mode.

Modelled on libraries/AP_Mission/AP_Mission.cpp:
- Item 0 is the home slot. Whatever was uploaded there, the vehicle keeps its own home, and a download
  returns that home as a NAV_WAYPOINT in MAV_FRAME_GLOBAL (absolute altitude). AUTO flies from item 1.
- NAV_LOITER_TURNS packs turns and radius into one 16-bit field: whole turns (at most 255) in the low
  byte, the radius in whole metres in the high byte up to 255 m, above that in 10 m steps (truncated,
  at most 2550 m) with a flag; the sign of param3 (direction) is kept apart. A download unpacks it.
"""

from __future__ import annotations

import math
from dataclasses import replace

from sim import mission_items as mi

MISSION_STORAGE_VERBATIM = "verbatim"
MISSION_STORAGE_ARDUPILOT = "ardupilot"
MISSION_STORAGES = (MISSION_STORAGE_VERBATIM, MISSION_STORAGE_ARDUPILOT)
# The item ArduPilot starts AUTO at: item 0 is home and is never flown.
ARDUPILOT_FIRST_FLOWN_SEQ = 1

_BYTE_MAX = 255
_LARGE_RADIUS_STEP_M = 10


def home_item(lat_e7: int, lon_e7: int, alt_msl_m: float) -> mi.MissionItem:
    """Item 0 as ArduPilot returns it: its home, as a waypoint in the global frame (altitude above MSL)."""
    return mi.MissionItem(
        0, mi.FRAME_GLOBAL, mi.NAV_WAYPOINT, 0, 1, 0.0, 0.0, 0.0, 0.0, lat_e7, lon_e7, float(alt_msl_m)
    )


def packed_loiter_radius_m(radius_m: float) -> float:
    """param3 after AP_Mission's packing: whole metres to 255 m, then 10 m steps (truncated); sign kept."""
    if not math.isfinite(radius_m):
        return 0.0  # a uint16 cast of NaN: ArduPilot then flies its default loiter radius
    magnitude_m = abs(radius_m)
    if magnitude_m <= _BYTE_MAX:
        stored_m = float(int(magnitude_m))
    else:
        stored_m = float(min(int(magnitude_m) // _LARGE_RADIUS_STEP_M, _BYTE_MAX) * _LARGE_RADIUS_STEP_M)
    return -stored_m if radius_m < 0 else stored_m


def packed_loiter_turns(turns: float) -> float:
    """param1 after AP_Mission's packing: whole turns, at most 255."""
    return float(min(int(turns), _BYTE_MAX))


def stored_item(item: mi.MissionItem) -> mi.MissionItem:
    """One uploaded item as AP_Mission keeps it (only NAV_LOITER_TURNS changes here)."""
    if item.command != mi.NAV_LOITER_TURNS:
        return item
    return replace(item, param1=packed_loiter_turns(item.param1), param3=packed_loiter_radius_m(item.param3))


def stored_mission(items: tuple[mi.MissionItem, ...], home: mi.MissionItem) -> tuple[mi.MissionItem, ...]:
    """An accepted upload as ArduPilot stores it: its own home in item 0, loiter radii packed."""
    if not items:
        return ()
    return (home,) + tuple(stored_item(item) for item in items[1:])
