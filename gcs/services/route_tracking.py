"""Where the mother aircraft is along her route, and the part of the route still ahead of a point.

Pure geometry on planner Path values (local plane, metres, radians CCW from east).
"""

from __future__ import annotations

import math

import numpy as np

from planner.angles import wrap_to_pi
from planner.path import Path, Segment, advance_pose

# Route samples used to find the mother on it; the result is refined on the local tangent.
_SEARCH_SPACING_M = 25.0
# A sample only matches when the mother's heading agrees with the route's, so a route that passes near
# itself (a 270 degree turn) is not confused with its other leg.
_HEADING_MATCH_RAD = math.radians(60.0)


class RouteTrackingError(ValueError):
    """The mother is not on her route (too far off it, or past its end)."""


def locate_on_route(route: Path, east_m: float, north_m: float, heading_rad: float,
                    max_offset_m: float = 2000.0) -> float:
    """Arc length (m from the route start) of the route point nearest the given pose."""
    samples = route.sample_every(_SEARCH_SPACING_M)
    distance = np.hypot(samples.east_m - east_m, samples.north_m - north_m)
    heading_gap = np.abs(wrap_to_pi(samples.heading_rad - heading_rad))
    distance = np.where(heading_gap <= _HEADING_MATCH_RAD, distance, np.inf)
    index = int(np.argmin(distance))
    if not math.isfinite(distance[index]) or distance[index] > max_offset_m:
        nearest = float(np.min(np.hypot(samples.east_m - east_m, samples.north_m - north_m)))
        raise RouteTrackingError(f"the mother is {nearest:.0f} m from her route (or flies against it); "
                                 f"is the downloaded route the one she flies?")
    # Refine along the tangent of the nearest sample.
    heading = samples.heading_rad[index]
    along = ((east_m - samples.east_m[index]) * math.cos(heading)
             + (north_m - samples.north_m[index]) * math.sin(heading))
    return float(np.clip(samples.arc_length_m[index] + along, 0.0, route.length_m))


def route_ahead(route: Path, arc_length_m: float) -> Path:
    """The route from arc_length_m to its end, as a Path starting at that point."""
    if arc_length_m >= route.length_m:
        raise RouteTrackingError(f"the point {arc_length_m:.0f} m along is past the route's end "
                                 f"({route.length_m:.0f} m): the mother has no route left to recover on")
    poses = route.segment_start_poses()
    travelled_m = 0.0
    for index, segment in enumerate(route.segments):
        if travelled_m + segment.length_m > arc_length_m:
            into_m = arc_length_m - travelled_m
            start = advance_pose(poses[index], segment, into_m)
            rest = Segment(segment.curvature_per_m, segment.length_m - into_m)
            return Path(start, (rest, *route.segments[index + 1:]))
        travelled_m += segment.length_m
    raise RouteTrackingError("the route has no segment left")  # unreachable: guarded above
