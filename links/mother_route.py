"""The mother aircraft's route: download her mission, decode it into the planner's Path, and place her on it.

`locate_on_route` finds the nearest point of the route to her current position (exact per segment:
projection onto lines, angle around the centre for arcs) and `remaining_route` cuts the route there,
so the planner gets the route from where she is now, as the problem definition expects.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from links.geodesy import LocalFrame
from links.mission_encoding import EncodingError, decode_mission
from links.mission_protocol import MissionClient, MissionProtocolError
from links.telemetry import TelemetryError, TelemetryRegistry
from planner.path import Path, Pose, Segment, advance_pose


class MotherRouteError(RuntimeError):
    """The mother's route could not be downloaded, decoded, or her position placed on it."""


@dataclass(frozen=True, slots=True)
class RoutePosition:
    along_track_m: float
    # Signed distance from the route: positive to the left of the direction of travel.
    cross_track_m: float
    segment_index: int


@dataclass(frozen=True)
class MotherRoute:
    route: Path  # the whole route the mission describes
    position: RoutePosition  # where the mother is on it now
    remaining: Path  # the route from that point on
    speed_m_s: float | None  # from the mission's DO_CHANGE_SPEED, if any
    pose_time_boot_s: float  # vehicle time of the position used
    corner_count: int  # heading jumps in the mission (0 for a mission of lines and arcs)


def locate_on_route(route: Path, east_m: float, north_m: float) -> RoutePosition:
    best = None
    offset_m = 0.0
    for index, (pose, segment) in enumerate(zip(route.segment_start_poses(), route.segments, strict=False)):
        along_m, distance_m, left_m = _nearest_on_segment(pose, segment, east_m, north_m)
        if best is None or distance_m < best[0] - 1e-9:
            best = (distance_m, RoutePosition(offset_m + along_m, left_m, index))
        offset_m += segment.length_m
    if best is None:
        raise MotherRouteError("the route has no segments")
    return best[1]


def _nearest_on_segment(pose: Pose, segment: Segment, east_m: float, north_m: float):
    """(distance along the segment, distance to it, signed left offset) of the nearest point."""
    dx, dy = east_m - pose.east_m, north_m - pose.north_m
    cos_h, sin_h = math.cos(pose.heading_rad), math.sin(pose.heading_rad)
    if segment.is_line:
        along = min(max(dx * cos_h + dy * sin_h, 0.0), segment.length_m)
        left = -dx * sin_h + dy * cos_h
        point = advance_pose(pose, segment, along)
        return along, math.hypot(east_m - point.east_m, north_m - point.north_m), left
    side = 1.0 if segment.curvature_per_m > 0 else -1.0
    radius = segment.radius_m
    centre_e, centre_n = pose.east_m - side * radius * sin_h, pose.north_m + side * radius * cos_h
    start_angle = math.atan2(pose.north_m - centre_n, pose.east_m - centre_e)
    swept = (side * (math.atan2(north_m - centre_n, east_m - centre_e) - start_angle)) % (2 * math.pi)
    candidates = [0.0, segment.length_m]
    if swept * radius <= segment.length_m:
        candidates.append(swept * radius)
    best = None
    for along in candidates:
        point = advance_pose(pose, segment, along)
        distance = math.hypot(east_m - point.east_m, north_m - point.north_m)
        if best is None or distance < best[1]:
            left = -(east_m - point.east_m) * math.sin(point.heading_rad) + (north_m - point.north_m) * math.cos(
                point.heading_rad)
            best = (along, distance, left)
    return best


def remaining_route(route: Path, along_track_m: float) -> Path:
    """The part of `route` after `along_track_m` (clipped to the route)."""
    along_track_m = min(max(along_track_m, 0.0), route.length_m)
    offset_m = 0.0
    for index, (pose, segment) in enumerate(zip(route.segment_start_poses(), route.segments, strict=False)):
        if along_track_m <= offset_m + segment.length_m or index == len(route.segments) - 1:
            into_m = min(along_track_m - offset_m, segment.length_m)
            start = advance_pose(pose, segment, into_m)
            rest = Segment(segment.curvature_per_m, segment.length_m - into_m)
            return Path(start, (rest, *route.segments[index + 1:])).without_empty_segments()
        offset_m += segment.length_m
    return route


def download_mother_route(client: MissionClient, registry: TelemetryRegistry, frame: LocalFrame,
                          skip_items: int = 0) -> MotherRoute:
    """Download the mother's mission (client targets her system id) and place her current pose on it."""
    try:
        items = client.download()
    except MissionProtocolError as error:
        raise MotherRouteError(f"cannot download the mother's mission: {error}") from error
    try:
        decoded = decode_mission(items, frame, skip_items=skip_items)
    except EncodingError as error:
        raise MotherRouteError(f"the mother's mission is not a route of lines and arcs: {error}") from error
    try:
        state = registry.get(client.system_id)
    except TelemetryError as error:
        raise MotherRouteError(str(error)) from error
    if state.pose is None:
        raise MotherRouteError(f"no position heard from the mother (system {client.system_id}) yet")
    east_m, north_m, _ = frame.to_local(state.pose.lat_deg, state.pose.lon_deg)
    position = locate_on_route(decoded.path, float(east_m), float(north_m))
    return MotherRoute(decoded.path, position, remaining_route(decoded.path, position.along_track_m),
                       decoded.speed_m_s, state.pose.time_boot_s, decoded.corner_count)

