"""The mother aircraft's route, sampled in space and time (stage 1 of the paper).

The route is a Path that starts at the mother's pose at the planning epoch; she flies it at constant
speed, so sample k at arc length s_k is passed at t_k = s_k / speed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from planner.angles import wrap_to_pi
from planner.errors import PlannerError
from planner.path import Path, Pose, Segment, advance_pose


@dataclass(frozen=True)
class RouteSamples:
    """The route sampled every spacing: sample k at arc length k * spacing, passed at k * step, for
    k < regular_count; the route's end is the last sample, off the grid when the length is not a whole
    number of spacings."""

    arc_length_m: np.ndarray
    east_m: np.ndarray
    north_m: np.ndarray
    heading_rad: np.ndarray
    times_s: np.ndarray
    step_s: float | None = None
    regular_count: int = 0

    def __len__(self) -> int:
        return self.times_s.size

    def pose(self, index: int) -> Pose:
        return Pose(float(self.east_m[index]), float(self.north_m[index]), float(self.heading_rad[index]))


def sample_route(route: Path, mother_speed_m_s: float, spacing_m: float) -> RouteSamples:
    samples = route.sample_every(spacing_m)
    on_grid = samples.arc_length_m.size
    if samples.arc_length_m[-1] != (on_grid - 1) * spacing_m:
        on_grid -= 1  # the route's end, appended off the grid (Path.sample_every)
    return RouteSamples(
        arc_length_m=samples.arc_length_m,
        east_m=samples.east_m,
        north_m=samples.north_m,
        heading_rad=samples.heading_rad,
        times_s=samples.arc_length_m / mother_speed_m_s,
        step_s=spacing_m / mother_speed_m_s,
        regular_count=on_grid,
    )


def mother_position_at(route: Path, mother_speed_m_s: float, time_s: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Where the mother is at the given times (held at the route's end after she reaches it)."""
    samples = route.sample(np.asarray(time_s, dtype=float) * mother_speed_m_s)
    return samples.east_m, samples.north_m


class RouteError(PlannerError, ValueError):
    """A position cannot be placed on the route, or no route is left after it."""


@dataclass(frozen=True, slots=True)
class RoutePosition:
    along_track_m: float  # arc length from the route's start to the nearest route point
    cross_track_m: float  # signed distance from the route: positive to the left of travel
    distance_m: float  # unsigned distance to that nearest point
    segment_index: int


# By default a route point only matches an aircraft flying within 60 degrees of the route's heading
# there, so a route that passes near itself (a 270 degree turn) is not confused with its other leg.
DEFAULT_HEADING_TOLERANCE_RAD = math.radians(60.0)

# Two passes of the route over the same place (route points this close, aircraft distances this close) are one to a
# position's eye. The legs of a decoded mission that overlap differ by the degE7 rounding of their end points (about
# 1 cm) and a route's float arithmetic by micrometres: a metre is a hundred times that, still well under what a GPS
# fix tells apart, and small enough that legs visibly apart (parallel lanes a few metres off) go by distance.
ROUTE_TIE_TOLERANCE_M = 1.0


@dataclass(frozen=True, slots=True)
class _Candidate:
    position: RoutePosition
    east_m: float  # the route point's
    north_m: float


def locate_on_route(
    route: Path,
    east_m: float,
    north_m: float,
    heading_rad: float | None = None,
    heading_tolerance_rad: float = DEFAULT_HEADING_TOLERANCE_RAD,
    along_track_range_m: tuple[float, float] | None = None,
    tie_tolerance_m: float = ROUTE_TIE_TOLERANCE_M,
) -> RoutePosition:
    """The nearest admissible route point to a position.

    Exact per segment: projection onto lines, angle about the centre for arcs.

    Parameters
    ----------
    route
        The route, flown from its start.
    east_m, north_m
        The aircraft's position in the route's plane.
    heading_rad
        The aircraft's heading: only route points heading within `heading_tolerance_rad` of it are admissible.
        None: every point is.
    heading_tolerance_rad
        See heading_rad.
    along_track_range_m
        (first, last) arc lengths: only route points between them are admissible, e.g. the leg of the mission item
        the aircraft flies. When no admissible point lies in the range (the aircraft left that leg, or the range is
        off the route), the whole route is searched, so that a range never makes the search fail where it succeeds
        without one. A range whose nearest point is far from the aircraft is returned as it is: the caller judges
        (compare distance_m with a search without the range, or with a limit).
    tie_tolerance_m
        Where the route passes the same place twice (two legs on top of each other: the points and the aircraft's
        distances to them within this), which pass is nearer is floating-point noise or rounding. The earliest
        pass along the route is chosen: a route is flown from its start, so with nothing else known (no
        along_track_range_m) the aircraft reaches that pass first. Points of one pass (a line's end and the arc
        it joins) are never such a tie, so the rule moves no position along the pass it is on.

    Returns
    -------
    RoutePosition

    Raises
    ------
    RouteError
        No route point is admissible, along_track_range_m is not an ordered pair of finite arc lengths, or
        tie_tolerance_m is negative or not finite.
    """
    if not (math.isfinite(tie_tolerance_m) and tie_tolerance_m >= 0):
        raise RouteError(f"tie_tolerance_m must be a finite length >= 0, got {tie_tolerance_m}")
    if along_track_range_m is not None:
        first_m, last_m = along_track_range_m
        if not (math.isfinite(first_m) and math.isfinite(last_m) and first_m <= last_m):
            raise RouteError(
                f"along_track_range_m must be two finite arc lengths, first <= last, got {along_track_range_m}"
            )
        in_range = _admissible_candidates(
            route, east_m, north_m, heading_rad, heading_tolerance_rad, along_track_range_m
        )
        if in_range:
            return _chosen(in_range, tie_tolerance_m)
    candidates = _admissible_candidates(route, east_m, north_m, heading_rad, heading_tolerance_rad, None)
    if not candidates:
        raise RouteError(
            "no point of the route heads the way the aircraft flies (it flies against its route, "
            "or the route has no segments)"
        )
    return _chosen(candidates, tie_tolerance_m)


def _admissible_candidates(
    route: Path,
    east_m: float,
    north_m: float,
    heading_rad: float | None,
    heading_tolerance_rad: float,
    along_track_range_m: tuple[float, float] | None,
) -> list[_Candidate]:
    """Every point where the nearest admissible point can be, in route order."""
    found: list[_Candidate] = []
    offset_m = 0.0
    for index, (pose, segment) in enumerate(zip(route.segment_start_poses(), route.segments, strict=False)):
        candidates = _candidates_on_segment(pose, segment, east_m, north_m)
        if heading_rad is not None and not segment.is_line:
            # On an arc the best admissible point may be where the heading band starts or ends.
            for edge_rad in (heading_rad - heading_tolerance_rad, heading_rad + heading_tolerance_rad):
                candidates.extend(_arc_lengths_at_heading(pose, segment, edge_rad))
        if along_track_range_m is not None:
            # Within the range the nearest point is one of those inside it or one of its ends.
            low_m = max(along_track_range_m[0] - offset_m, 0.0)
            high_m = min(along_track_range_m[1] - offset_m, segment.length_m)
            if low_m > high_m:
                offset_m += segment.length_m
                continue
            candidates = [along for along in candidates if low_m <= along <= high_m] + [low_m, high_m]
        for along_m in candidates:
            point = advance_pose(pose, segment, along_m)
            if (
                heading_rad is not None
                and abs(wrap_to_pi(point.heading_rad - heading_rad)) > heading_tolerance_rad + 1e-9
            ):
                continue
            de, dn = east_m - point.east_m, north_m - point.north_m
            left = -de * math.sin(point.heading_rad) + dn * math.cos(point.heading_rad)
            position = RoutePosition(offset_m + along_m, left, math.hypot(de, dn), index)
            found.append(_Candidate(position, point.east_m, point.north_m))
        offset_m += segment.length_m
    return found


def _chosen(candidates: list[_Candidate], tie_tolerance_m: float) -> RoutePosition:
    """The nearest candidate, or, where the route passes the same place again, the nearest on its earliest pass."""
    best = _nearest(candidates)
    same_place = [
        candidate
        for candidate in candidates
        if candidate.position.distance_m <= best.position.distance_m + tie_tolerance_m
        and _apart_m(candidate, best) <= tie_tolerance_m
    ]
    earliest = min(same_place, key=lambda candidate: candidate.position.along_track_m)
    if not _on_other_passes(earliest, best, tie_tolerance_m):
        return best.position
    return _nearest([c for c in same_place if not _on_other_passes(c, earliest, tie_tolerance_m)]).position


def _nearest(candidates: list[_Candidate]) -> _Candidate:
    """The nearest candidate; of those nearer than each other by 1e-9 m at most, the first in route order."""
    nearest = candidates[0]
    for candidate in candidates[1:]:
        if candidate.position.distance_m < nearest.position.distance_m - 1e-9:
            nearest = candidate
    return nearest


def _apart_m(one: _Candidate, other: _Candidate) -> float:
    return math.hypot(one.east_m - other.east_m, one.north_m - other.north_m)


def _on_other_passes(one: _Candidate, other: _Candidate, tie_tolerance_m: float) -> bool:
    """Along one pass the route between two points is about as long as they are apart; between two passes over the
    same place it goes away and comes back (a loop, a lap)."""
    along_gap_m = abs(one.position.along_track_m - other.position.along_track_m)
    return along_gap_m > _apart_m(one, other) + tie_tolerance_m


def _candidates_on_segment(pose: Pose, segment: Segment, east_m: float, north_m: float) -> list[float]:
    """Arc lengths along the segment where the nearest point can be: its ends and the perpendicular foot."""
    dx, dy = east_m - pose.east_m, north_m - pose.north_m
    cos_h, sin_h = math.cos(pose.heading_rad), math.sin(pose.heading_rad)
    candidates = [0.0, segment.length_m]
    if segment.is_line:
        candidates.append(min(max(dx * cos_h + dy * sin_h, 0.0), segment.length_m))
        return candidates
    side = 1.0 if segment.curvature_per_m > 0 else -1.0
    radius = segment.radius_m
    centre_e, centre_n = pose.east_m - side * radius * sin_h, pose.north_m + side * radius * cos_h
    start_angle = math.atan2(pose.north_m - centre_n, pose.east_m - centre_e)
    swept = (side * (math.atan2(north_m - centre_n, east_m - centre_e) - start_angle)) % (2 * math.pi)
    # The foot of the perpendicular, on every lap of an arc longer than a full turn.
    lap_m = 2 * math.pi * radius
    along = swept * radius
    while along <= segment.length_m:
        candidates.append(along)
        along += lap_m
    return candidates


def _arc_lengths_at_heading(pose: Pose, segment: Segment, heading_rad: float) -> list[float]:
    """Every arc length along an arc segment where its heading is heading_rad."""
    side = 1.0 if segment.curvature_per_m > 0 else -1.0
    first_m = (side * (heading_rad - pose.heading_rad)) % (2 * math.pi) * segment.radius_m
    lap_m = 2 * math.pi * segment.radius_m
    return [
        first_m + lap * lap_m
        for lap in range(int((segment.length_m - first_m) // lap_m) + 1)
        if first_m + lap * lap_m <= segment.length_m
    ]


def route_ahead(route: Path, along_track_m: float) -> Path:
    """The route from along_track_m (clipped at 0) to its end, as a Path that starts there."""
    if along_track_m >= route.length_m:
        raise RouteError(
            f"the point {along_track_m:.0f} m along is past the route's end ({route.length_m:.0f} m): "
            "no route is left to recover on"
        )
    along_track_m = max(along_track_m, 0.0)
    offset_m = 0.0
    poses = route.segment_start_poses()
    for index, segment in enumerate(route.segments):
        if along_track_m < offset_m + segment.length_m:
            into_m = along_track_m - offset_m
            start = advance_pose(poses[index], segment, into_m)
            rest = Segment(segment.curvature_per_m, segment.length_m - into_m)
            return Path(start, (rest, *route.segments[index + 1 :])).without_empty_segments()
        offset_m += segment.length_m
    raise RouteError("the route has no segment left")  # unreachable: guarded above
