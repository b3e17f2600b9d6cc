"""The mother aircraft's route as the mission its autopilot holds (and a ground station can download).

Item 0 sets the speed (DO_CHANGE_SPEED), item 1 is the route's start point, then one item per segment:
a line ends at a NAV_WAYPOINT, an arc becomes NAV_ARC_WAYPOINTs (param1 = arc angle, compass sense,
positive clockwise) of at most 180 degrees each, so no arc is ambiguous near a full turn.
"""

from __future__ import annotations

import math

from links.geodesy import GeodeticPoint
from links.mission_items import SPEED_TYPE_AIRSPEED, to_deg_e7
from planner.path import Path, Segment, advance_pose
from sim import mission_items as mi
from sim.geodesy import local_to_latlon

_MAX_ARC_PIECE_RAD = math.pi
# Segments shorter than this are corners, not legs: a route decoded from a mission (links.mission_encoding)
# holds 1e-13 m arcs of radius 1e-6 m where its legs meet. They get no mission item of their own (an item
# at the previous item's position would be a zero-length leg), and no turn radius (sim.config).
DEGENERATE_SEGMENT_M = 1e-3


def _split(segment: Segment) -> list[Segment]:
    if segment.is_line:
        return [segment]
    pieces = max(1, math.ceil(abs(segment.turn_rad) / _MAX_ARC_PIECE_RAD - 1e-9))
    return [Segment(segment.curvature_per_m, segment.length_m / pieces)] * pieces


def route_to_mission(
    route: Path, speed_m_s: float, up_m: float, origin: GeodeticPoint, speed_type: int = SPEED_TYPE_AIRSPEED
) -> tuple[mi.MissionItem, ...]:
    """The route's mission; speed_type is DO_CHANGE_SPEED's param1 (airspeed, or SPEED_TYPE_GROUNDSPEED)."""
    items: list[mi.MissionItem] = []

    def add(frame: int, command: int, params: tuple[float, float, float, float], x: int, y: int, z: float) -> None:
        items.append(mi.MissionItem(len(items), frame, command, 0, 1, *params, x, y, z))

    def add_nav(command: int, param1: float, east_m: float, north_m: float) -> None:
        latlon = local_to_latlon(east_m, north_m, origin)
        add(
            mi.FRAME_GLOBAL_RELATIVE_ALT_INT,
            command,
            (param1, 0.0, 0.0, 0.0),
            to_deg_e7(latlon.lat_deg),
            to_deg_e7(latlon.lon_deg),
            up_m,
        )

    add(mi.FRAME_MISSION, mi.DO_CHANGE_SPEED, (float(speed_type), speed_m_s, -1.0, 0.0), 0, 0, 0.0)
    pose = route.start
    add_nav(mi.NAV_WAYPOINT, 0.0, pose.east_m, pose.north_m)
    for segment in route.segments:
        if segment.length_m < DEGENERATE_SEGMENT_M:
            pose = advance_pose(pose, segment)  # a corner: the next item's leg starts from here
            continue
        for piece in _split(segment):
            pose = advance_pose(pose, piece)
            if piece.is_line:
                add_nav(mi.NAV_WAYPOINT, 0.0, pose.east_m, pose.north_m)
            else:
                # Planner arcs turn left for positive angles; MAVLink's arc angle is positive clockwise.
                add_nav(mi.NAV_ARC_WAYPOINT, -math.degrees(piece.turn_rad), pose.east_m, pose.north_m)
    return tuple(items)
