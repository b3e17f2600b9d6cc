"""The hard-coded MAVLink numbers in links.mission_items agree with pymavlink's dialect."""

import links.mission_items as items
from links.mavlink_dialect import get_dialect


def test_constants_match_pymavlink():
    dialect = get_dialect()
    for name in (
        "MAV_CMD_NAV_WAYPOINT",
        "MAV_CMD_NAV_LOITER_TURNS",
        "MAV_CMD_NAV_ARC_WAYPOINT",
        "MAV_CMD_DO_CHANGE_SPEED",
        "MAV_FRAME_GLOBAL",
        "MAV_FRAME_MISSION",
        "MAV_FRAME_GLOBAL_RELATIVE_ALT",
        "MAV_MISSION_TYPE_MISSION",
    ):
        assert getattr(items, name) == getattr(dialect, name), name
    assert items.SPEED_TYPE_GROUNDSPEED == dialect.SPEED_TYPE_GROUNDSPEED


def test_deg_e7_rounds_instead_of_truncating():
    assert items.to_deg_e7(47.12345678) == 471234568
    assert items.to_deg_e7(-8.00000006) == -80000001
    assert items.from_deg_e7(471234568) == 47.1234568


def test_same_on_the_wire_uses_float32():
    sent = items.MissionItem(items.MAV_CMD_NAV_ARC_WAYPOINT, param1=123.456789012, x=1, y=2, z=100.1)
    received = items.MissionItem(
        items.MAV_CMD_NAV_ARC_WAYPOINT, param1=items.float32(123.456789012), x=1, y=2, z=items.float32(100.1)
    )
    assert items.same_on_the_wire(sent, received)
    assert not items.same_on_the_wire(sent, items.MissionItem(items.MAV_CMD_NAV_ARC_WAYPOINT, param1=123.5, x=1, y=2))
    assert not items.same_on_the_wire(sent, received.__class__(items.MAV_CMD_NAV_WAYPOINT, x=1, y=2))
