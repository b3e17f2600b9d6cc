"""Safe separation between airborne UAVs over time.

Every UAV is airborne from the epoch until its recovery; an unrecovered UAV holds its course. All UAVs
are assumed at one altitude, so separation is horizontal distance. Positions are sampled on a common
time grid and the closest approach is computed exactly for the linear motion between samples (a 1 s
step on a 2 km turn radius deviates from the true arc by under a metre).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planner.path import Path, Pose, Segment

DEFAULT_TIME_STEP_S = 1.0


@dataclass(frozen=True, slots=True)
class FlightTrack:
    """Where one UAV is on the common time grid: positions while airborne, NaN after it leaves the air.

    A UAV is airborne on a prefix of the grid (from the epoch until its recovery), up to last_index.
    """

    uav_id: int
    east_m: np.ndarray
    north_m: np.ndarray
    last_index: int          # last grid index at which it is airborne (-1: never)

    @staticmethod
    def of(uav_id: int, east_m: np.ndarray, north_m: np.ndarray) -> FlightTrack:
        finite = np.isfinite(east_m)
        last = int(finite.size - 1 - np.argmax(finite[::-1])) if finite.any() else -1
        return FlightTrack(uav_id, east_m, north_m, last)


@dataclass(frozen=True, slots=True)
class ClosestApproach:
    uav_a: int
    uav_b: int
    distance_m: float
    time_s: float


def time_grid(horizon_s: float, step_s: float = DEFAULT_TIME_STEP_S, including_s=None) -> np.ndarray:
    """Instants from 0 to horizon_s at most step_s apart, plus every instant in including_s (within the
    horizon). Recovery times must be on the grid: a UAV leaves the air at its recovery instant, and
    the moments just before it, next to the mother, are the ones that matter most."""
    count = int(math.ceil(horizon_s / step_s - 1e-9))
    grid = np.arange(count + 1) * step_s
    grid[-1] = horizon_s
    if including_s is not None:
        extra = np.asarray(including_s, dtype=float)
        grid = np.union1d(grid, extra[(extra >= 0.0) & (extra <= horizon_s)])
    return grid


def track_along_path(uav_id: int, path: Path, speed_m_s: float, airborne_until_s: float,
                     grid_s: np.ndarray) -> FlightTrack:
    """The UAV flies path at speed_m_s and is airborne until airborne_until_s (inclusive)."""
    # The grid is sorted and a UAV is airborne on a prefix of it: sample only that prefix.
    last = int(np.searchsorted(grid_s, airborne_until_s + 1e-9, side="right"))
    east = np.full(grid_s.shape, np.nan)
    north = np.full(grid_s.shape, np.nan)
    samples = path.sample(grid_s[:last] * speed_m_s)
    east[:last], north[:last] = samples.east_m, samples.north_m
    return FlightTrack(uav_id, east, north, last - 1)


def holding_course(uav_id: int, pose: Pose, speed_m_s: float, grid_s: np.ndarray) -> FlightTrack:
    path = Path(pose, (Segment.line(speed_m_s * float(grid_s[-1]) + 1.0),))
    return track_along_path(uav_id, path, speed_m_s, float(grid_s[-1]), grid_s)


def closest_approach(a: FlightTrack, b: FlightTrack, grid_s: np.ndarray) -> ClosestApproach:
    """Closest approach while both are airborne; distance inf if they never share the air."""
    rel_east = a.east_m - b.east_m
    rel_north = a.north_m - b.north_m
    e0, e1 = rel_east[:-1], rel_east[1:]
    n0, n1 = rel_north[:-1], rel_north[1:]
    both = np.isfinite(e0) & np.isfinite(e1)
    if not np.any(both):
        single = np.isfinite(rel_east)
        if not np.any(single):
            return ClosestApproach(a.uav_id, b.uav_id, math.inf, math.nan)
        distances = np.hypot(rel_east[single], rel_north[single])
        index = int(np.argmin(distances))
        return ClosestApproach(a.uav_id, b.uav_id, float(distances[index]), float(grid_s[single][index]))
    e0, e1, n0, n1 = e0[both], e1[both], n0[both], n1[both]
    de, dn = e1 - e0, n1 - n0
    speed_sq = de * de + dn * dn
    with np.errstate(invalid="ignore", divide="ignore"):
        fraction = np.where(speed_sq > 0, np.clip(-(e0 * de + n0 * dn) / speed_sq, 0.0, 1.0), 0.0)
    distances = np.hypot(e0 + fraction * de, n0 + fraction * dn)
    index = int(np.argmin(distances))
    t0 = grid_s[:-1][both][index]
    t1 = grid_s[1:][both][index]
    return ClosestApproach(a.uav_id, b.uav_id, float(distances[index]), float(t0 + fraction[index] * (t1 - t0)))


@dataclass(frozen=True)
class SeparationReport:
    min_distance_m: float                   # inf when fewer than two UAVs share the air
    closest: ClosestApproach | None
    conflicts: tuple[ClosestApproach, ...]  # pairs closer than the safe separation

    @property
    def is_safe(self) -> bool:
        return not self.conflicts


def pair_lower_bounds(a_east_m: np.ndarray, a_north_m: np.ndarray, a_last: np.ndarray, b_east_m: np.ndarray,
                      b_north_m: np.ndarray, b_last: np.ndarray, grid_s: np.ndarray,
                      closing_speed_m_s: float) -> np.ndarray:
    """Cheap lower bounds on the closest approach of P pairs of tracks, row p of a against row p of b.

    Rows are positions on a coarse grid (NaN once not airborne; each track is airborne up to its last
    index). Two aircraft closing at most at closing_speed_m_s cannot get closer between two grid
    instants t0, t1 than (d0 + d1 - v (t1 - t0)) / 2, nor, after their last common grid instant t0 and
    before the next one, closer than d0 - v (t1 - t0). inf: never airborne together.
    """
    distance = np.hypot(a_east_m - b_east_m, a_north_m - b_north_m)
    step_s = np.diff(grid_s)
    with np.errstate(invalid="ignore"):
        bound = (distance[:, :-1] + distance[:, 1:] - closing_speed_m_s * step_s) / 2.0
        lower = np.fmin.reduce(bound, axis=1, initial=np.inf)  # fmin skips NaN: not both airborne there
    last_common = np.minimum(a_last, b_last)
    rows = np.flatnonzero(last_common >= 0)
    tail_step_s = np.append(step_s, step_s[-1] if step_s.size else 0.0)[last_common[rows]]
    tail = distance[rows, last_common[rows]] - closing_speed_m_s * tail_step_s
    lower[rows] = np.minimum(lower[rows], tail)
    lower[last_common < 0] = np.inf
    return lower
