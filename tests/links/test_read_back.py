"""Read-back verification against what real autopilots store: ArduPilot's home in item 0."""

import math
from dataclasses import replace

import pytest

from links.geodesy import GeodeticPoint, LocalFrame
from links.mission_encoding import EncodingOptions, encode_path
from links.mission_items import MAV_FRAME_GLOBAL, to_deg_e7
from links.mission_protocol import MissionProtocolError, verify_read_back
from planner.path import Path, Pose, Segment

FRAME = LocalFrame(GeodeticPoint(47.3977, 8.5456, 488.0))
LOITER_PATH = Path(Pose(0.0, 0.0, 0.3), (Segment.line(3000.0), Segment.arc(1234.5, -4 * math.pi),
                                         Segment.line(2000.0)))


def _with_ardupilot_home(items):
    home = replace(items[0], frame=MAV_FRAME_GLOBAL, x=to_deg_e7(47.1), y=to_deg_e7(8.2), z=612.0)
    return (home, *items[1:])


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

