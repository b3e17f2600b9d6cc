"""The mother aircraft's route: download her mission, decode it into the planner's Path, and place her on it.

The geometry (the nearest route point to her position and heading, and the route ahead of it) is the
planner's pure planner.route.locate_on_route / route_ahead; this module adds the MAVLink download, and what her
mission adds to her position: the item she flies (MISSION_CURRENT) names the leg she is on, which tells apart the
legs of a route that runs over itself (a position alone cannot).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from links.errors import LinksError
from links.geodesy import LocalFrame
from links.mission_encoding import EncodingError, ItemLeg, decode_mission, leg_of_item
from links.mission_items import MissionItem
from links.mission_protocol import MissionClient
from links.telemetry import TelemetryError, TelemetryRegistry
from planner.path import Path
from planner.route import RouteError, RoutePosition, locate_on_route, route_ahead


class MotherRouteError(LinksError, RuntimeError):
    """The mother's mission is not a route, or her position cannot be placed on it."""


@dataclass(frozen=True, slots=True)
class MotherRoute:
    system_id: int
    path: Path  # the whole route the mission describes, in the local plane it was decoded in
    speed_m_s: float | None  # from the mission's DO_CHANGE_SPEED, if any
    item_count: int  # items in the mission as downloaded, skipped ones included
    corner_count: int  # heading jumps in the mission (0 for a mission of lines and arcs)
    item_legs: tuple[ItemLeg, ...] = ()  # the stretch of path each position item flies, by its seq


@dataclass(frozen=True, slots=True)
class MotherOnRoute:
    position: RoutePosition  # where the mother is on her route now
    remaining: Path  # the route from that point on
    pose_time_boot_s: float  # vehicle time of the position used


def download_mother_route(client: MissionClient, frame: LocalFrame, skip_items: int = 0) -> MotherRoute:
    """Download the mother's mission (client targets her system id) and decode it as her route, after
    skip_items items that are not part of it (ArduPilot: its home in item 0).

    Raises MissionProtocolError when the download fails and MotherRouteError when the mission is not a route
    of lines and arcs."""
    return decode_mother_route(client.system_id, client.download(), frame, skip_items)


def decode_mother_route(
    system_id: int, items: Sequence[MissionItem], frame: LocalFrame, skip_items: int = 0
) -> MotherRoute:
    """The route a mother's mission describes (see download_mother_route)."""
    try:
        decoded = decode_mission(items, frame, skip_items=skip_items)
    except EncodingError as error:
        raise MotherRouteError(f"mother {system_id}'s mission is not a route of lines and arcs: {error}") from error
    return MotherRoute(
        system_id=system_id,
        path=decoded.path,
        speed_m_s=decoded.speed_m_s,
        item_count=len(items),
        corner_count=decoded.corner_count,
        item_legs=decoded.item_legs,
    )


# An autopilot makes the next item current before it reaches a waypoint (ArduPlane within WP_RADIUS, 90 m by
# default, or sooner as it anticipates the turn), and MISSION_CURRENT and her position are not sent together (at
# 150 m/s a second is 150 m): her current leg is widened by this at both ends, so that she is placed where she is
# while she finishes the leg before, not snapped to the current leg's start. Legs that overlap are a loop apart,
# tens of kilometres for a mother, so the margin does not bring the other pass back in.
CURRENT_LEG_MARGIN_M = 1000.0
# Farther than this from her current item's leg, she is not flying it (another mode than AUTO, or her mission
# changed since it was read): she is placed on her whole route, as without the item.
MAX_LEG_OFFSET_M = 2000.0


def current_leg_range_m(item_legs: Sequence[ItemLeg], current_seq: int | None) -> tuple[float, float] | None:
    """The along-track range of the leg mission item current_seq flies, widened by CURRENT_LEG_MARGIN_M; None when
    the seq is unknown or names no leg (a speed change, the first position, a seq outside the mission)."""
    leg = leg_of_item(item_legs, current_seq)
    if leg is None:
        return None
    return (leg.start_m - CURRENT_LEG_MARGIN_M, leg.end_m + CURRENT_LEG_MARGIN_M)


def locate_on_mission_route(
    path: Path,
    item_legs: Sequence[ItemLeg],
    current_seq: int | None,
    east_m: float,
    north_m: float,
    heading_rad: float | None,
    max_leg_offset_m: float = MAX_LEG_OFFSET_M,
) -> RoutePosition:
    """Where a mother is on her route, on the leg of her current mission item when it is known and she is within
    max_leg_offset_m of it; else anywhere on the route (locate_on_route's tie rule: the earliest of overlapping
    passes). Routes without items (predicted from her track) pass no item_legs. Raises planner's RouteError."""
    leg_range_m = current_leg_range_m(item_legs, current_seq)
    if leg_range_m is not None:
        on_leg = locate_on_route(path, east_m, north_m, heading_rad, along_track_range_m=leg_range_m)
        if on_leg.distance_m <= max_leg_offset_m:
            return on_leg
    return locate_on_route(path, east_m, north_m, heading_rad)


def locate_mother(route: MotherRoute, registry: TelemetryRegistry, frame: LocalFrame) -> MotherOnRoute:
    """Place the mother's latest pose (from the registry) on her route, on the leg of her current mission item
    when she reported one (locate_on_mission_route); frame is the one route was decoded in."""
    try:
        state = registry.get(route.system_id)
    except TelemetryError as error:
        raise MotherRouteError(str(error)) from error
    if state.pose is None:
        raise MotherRouteError(f"no position heard from the mother (system {route.system_id}) yet")
    east_m, north_m, _ = frame.to_local(state.pose.lat_deg, state.pose.lon_deg)
    try:
        position = locate_on_mission_route(
            route.path,
            route.item_legs,
            state.mission.current_seq,
            float(east_m),
            float(north_m),
            state.pose.heading_rad,
        )
        remaining = route_ahead(route.path, position.along_track_m)
    except RouteError as error:
        raise MotherRouteError(f"mother (system {route.system_id}): {error}") from error
    return MotherOnRoute(position=position, remaining=remaining, pose_time_boot_s=state.pose.time_boot_s)
