"""Read-back verification against what real autopilots store: ArduPilot's home in item 0, ArduPlane's
loiter radii in 10 m steps. The vehicle copies are built the way AP_Mission stores the items."""

import math
from dataclasses import replace

import pytest

from links.geodesy import GeodeticPoint, LocalFrame
from links.mission_encoding import EncodingOptions, encode_path
from links.mission_items import MAV_CMD_NAV_LOITER_TURNS, MAV_CMD_NAV_WAYPOINT, MAV_FRAME_GLOBAL, to_deg_e7
from links.mission_protocol import MissionProtocolError, verify_read_back
from planner.path import Path, Pose, Segment

FRAME = LocalFrame(GeodeticPoint(47.3977, 8.5456, 488.0))
LOITER_PATH = Path(Pose(0.0, 0.0, 0.3), (Segment.line(3000.0), Segment.arc(1234.5, -4 * math.pi), Segment.line(2000.0)))


def _with_ardupilot_home(items):
    home = replace(items[0], frame=MAV_FRAME_GLOBAL, x=to_deg_e7(47.1), y=to_deg_e7(8.2), z=612.0)
    return (home, *items[1:])


def _as_arduplane_stores(items):
    """AP_Mission keeps a loiter radius as a uint8 of metres, or of tens of metres above 255 m (truncated)."""

    def stored(item):
        if item.command != MAV_CMD_NAV_LOITER_TURNS:
            return item
        radius_m = abs(item.param3)
        stored_m = float(int(radius_m)) if radius_m <= 255 else 10.0 * min(255, int(radius_m * 0.1))
        return replace(item, param3=math.copysign(stored_m, item.param3))

    return tuple(stored(item) for item in items)


def test_home_item_is_only_checked_to_exist():
    items = encode_path(LOITER_PATH, FRAME, EncodingOptions(leading_home_item=True, speed_m_s=20.0)).items
    held = _with_ardupilot_home(items)
    with pytest.raises(MissionProtocolError, match="item 0 read back differs"):
        verify_read_back(1, items, held, False)
    verify_read_back(1, items, held, False, home_item=True)
    # Every other item is still compared exactly, and item 0 must still be there.
    moved = (*held[:2], replace(held[2], x=held[2].x + 1), *held[3:])
    with pytest.raises(MissionProtocolError, match="item 2 read back differs"):
        verify_read_back(1, items, moved, False, home_item=True)
    with pytest.raises(MissionProtocolError, match="holds 3 items"):
        verify_read_back(1, items, held[:3], False, home_item=True)


def test_loiter_radius_rounded_by_the_vehicle_is_accepted_with_its_step():
    items = encode_path(LOITER_PATH, FRAME, EncodingOptions(profile="loiter")).items
    held = _as_arduplane_stores(items)
    loiter = next(item for item in held if item.command == MAV_CMD_NAV_LOITER_TURNS)
    assert loiter.param3 == 1230.0  # the vehicle really changed it
    with pytest.raises(MissionProtocolError, match="read back differs"):
        verify_read_back(1, items, held, False)
    verify_read_back(1, items, held, False, loiter_radius_step_m=10.0)
    # More than a step off, or the other way round, is still a difference.
    for wrong_m in (1220.0, -1230.0):
        wrong = tuple(
            replace(item, param3=wrong_m) if item.command == MAV_CMD_NAV_LOITER_TURNS else item for item in held
        )
        with pytest.raises(MissionProtocolError, match="read back differs"):
            verify_read_back(1, items, wrong, False, loiter_radius_step_m=10.0)


def test_loiter_radius_the_encoder_rounded_must_match_exactly():
    items = encode_path(LOITER_PATH, FRAME, EncodingOptions(profile="loiter", loiter_radius_step_m=10.0)).items
    held = _as_arduplane_stores(items)
    assert held == items  # ArduPlane keeps a radius already on its step unchanged
    verify_read_back(1, items, held, False, loiter_radius_step_m=10.0)
    off_by_one = tuple(
        replace(item, param3=item.param3 + 1.0) if item.command == MAV_CMD_NAV_LOITER_TURNS else item for item in held
    )
    with pytest.raises(MissionProtocolError, match="read back differs"):
        verify_read_back(1, items, off_by_one, False, loiter_radius_step_m=10.0)


def test_waypoints_are_never_given_the_loiter_tolerance():
    items = encode_path(LOITER_PATH, FRAME, EncodingOptions(profile="loiter")).items
    changed = tuple(
        replace(item, param3=item.param3 + 5.0) if item.command == MAV_CMD_NAV_WAYPOINT else item for item in items
    )
    with pytest.raises(MissionProtocolError, match="item 0 read back differs"):
        verify_read_back(1, items, changed, False, loiter_radius_step_m=10.0)
