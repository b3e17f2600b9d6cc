"""The MAVLink numbers spelled out in sim.mission_items are the dialect's."""

from __future__ import annotations

from links.mavlink_dialect import get_dialect
from sim import mission_items as mi


def test_spelled_out_constants_match_pymavlink():
    d = get_dialect()
    pairs = {
        mi.NAV_WAYPOINT: d.MAV_CMD_NAV_WAYPOINT,
        mi.NAV_LOITER_UNLIM: d.MAV_CMD_NAV_LOITER_UNLIM,
        mi.NAV_LOITER_TURNS: d.MAV_CMD_NAV_LOITER_TURNS,
        mi.NAV_LOITER_TIME: d.MAV_CMD_NAV_LOITER_TIME,
        mi.NAV_ARC_WAYPOINT: d.MAV_CMD_NAV_ARC_WAYPOINT,
        mi.DO_CHANGE_SPEED: d.MAV_CMD_DO_CHANGE_SPEED,
        mi.DO_FOLLOW: d.MAV_CMD_DO_FOLLOW,
        mi.FRAME_GLOBAL: d.MAV_FRAME_GLOBAL,
        mi.FRAME_MISSION: d.MAV_FRAME_MISSION,
        mi.FRAME_GLOBAL_RELATIVE_ALT: d.MAV_FRAME_GLOBAL_RELATIVE_ALT,
        mi.FRAME_GLOBAL_INT: d.MAV_FRAME_GLOBAL_INT,
        mi.FRAME_GLOBAL_RELATIVE_ALT_INT: d.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        mi.FRAME_GLOBAL_TERRAIN_ALT: d.MAV_FRAME_GLOBAL_TERRAIN_ALT,
        mi.FRAME_GLOBAL_TERRAIN_ALT_INT: d.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
        mi.MISSION_TYPE_ALL: d.MAV_MISSION_TYPE_ALL,
    }
    for ours, theirs in pairs.items():
        assert ours == theirs
    for name in (
        "ACCEPTED",
        "ERROR",
        "UNSUPPORTED_FRAME",
        "UNSUPPORTED",
        "NO_SPACE",
        "INVALID_PARAM1",
        "INVALID_PARAM3",
        "INVALID_PARAM5_X",
        "INVALID_PARAM6_Y",
        "INVALID_SEQUENCE",
        "DENIED",
        "OPERATION_CANCELLED",
    ):
        assert getattr(mi, f"MISSION_{name}") == getattr(d, f"MAV_MISSION_{name}"), name
