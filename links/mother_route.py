"""The mother aircraft's route: download her mission, decode it into the planner's Path, and place her on it.

The geometry (the nearest route point to her position and heading, and the route ahead of it) is the
planner's pure planner.route.locate_on_route / route_ahead; this module adds the MAVLink download.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from links.errors import LinksError
from links.geodesy import LocalFrame
from links.mission_encoding import EncodingError, decode_mission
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
    )


def locate_mother(route: MotherRoute, registry: TelemetryRegistry, frame: LocalFrame) -> MotherOnRoute:
    """Place the mother's latest pose (from the registry) on her route; frame is the one route was decoded in."""
    try:
        state = registry.get(route.system_id)
    except TelemetryError as error:
        raise MotherRouteError(str(error)) from error
    if state.pose is None:
        raise MotherRouteError(f"no position heard from the mother (system {route.system_id}) yet")
    east_m, north_m, _ = frame.to_local(state.pose.lat_deg, state.pose.lon_deg)
    try:
        position = locate_on_route(route.path, float(east_m), float(north_m), state.pose.heading_rad)
        remaining = route_ahead(route.path, position.along_track_m)
    except RouteError as error:
        raise MotherRouteError(f"mother (system {route.system_id}): {error}") from error
    return MotherOnRoute(position=position, remaining=remaining, pose_time_boot_s=state.pose.time_boot_s)
