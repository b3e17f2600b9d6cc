"""The mother aircraft's route: download her mission, decode it into the planner's Path, and place her on it.

The geometry (the nearest route point to her position and heading, and the route ahead of it) is the
planner's pure planner.route.locate_on_route / route_ahead; this module adds the MAVLink download.
"""

from __future__ import annotations

from dataclasses import dataclass

from links.geodesy import LocalFrame
from links.mission_encoding import EncodingError, decode_mission
from links.mission_protocol import MissionClient, MissionProtocolError
from links.telemetry import TelemetryError, TelemetryRegistry
from planner.path import Path
from planner.route import RouteError, RoutePosition, locate_on_route, route_ahead


class MotherRouteError(RuntimeError):
    """The mother's route could not be downloaded, decoded, or her position placed on it."""


@dataclass(frozen=True)
class MotherRoute:
    route: Path  # the whole route the mission describes
    position: RoutePosition  # where the mother is on it now
    remaining: Path  # the route from that point on
    speed_m_s: float | None  # from the mission's DO_CHANGE_SPEED, if any
    pose_time_boot_s: float  # vehicle time of the position used
    corner_count: int  # heading jumps in the mission (0 for a mission of lines and arcs)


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
    try:
        position = locate_on_route(decoded.path, float(east_m), float(north_m), state.pose.heading_rad)
        remaining = route_ahead(decoded.path, position.along_track_m)
    except RouteError as error:
        raise MotherRouteError(f"mother (system {client.system_id}): {error}") from error
    return MotherRoute(decoded.path, position, remaining, decoded.speed_m_s, state.pose.time_boot_s,
                       decoded.corner_count)

