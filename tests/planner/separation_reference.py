"""Brute-force separation references for the tests: every pair, whole tracks, no screening, no caches.

pair_grid_closest uses, per pair, exactly the node set of the planner's narrow phase (every fine step up
to the first landing, and that instant), so the planner must agree with it to rounding; dense_closest
uses a much finer grid, for the continuous motion.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from planner.path import Path, Pose, Segment
from planner.separation import DEFAULT_GRID, Flight, closest_approach, time_grid, track_along_path


def pair_grid_closest(a: Flight, b: Flight, step_s: float = DEFAULT_GRID.fine_step_s) -> tuple[float, float]:
    """(distance, time) of the closest approach on the grid 0, step, 2 step, ... closed by the first landing."""
    until_s = min(a.airborne_until_s, b.airborne_until_s)
    grid = time_grid(until_s, step_s)
    track_a = track_along_path(0, a.path, a.speed_m_s, a.airborne_until_s, grid)
    track_b = track_along_path(1, b.path, b.speed_m_s, b.airborne_until_s, grid)
    approach = closest_approach(track_a, track_b, grid)
    return approach.distance_m, approach.time_s


def all_pairs(flights, step_s: float = DEFAULT_GRID.fine_step_s, eligible=None) -> dict[tuple[int, int], float]:
    """Closest approach of every pair (with an eligible flight, if given), by flight index."""
    return {
        (i, j): pair_grid_closest(flights[i], flights[j], step_s)[0]
        for i, j in itertools.combinations(range(len(flights)), 2)
        if eligible is None or eligible[i] or eligible[j]
    }


def dense_closest(a: Flight, b: Flight, step_s: float = 0.02) -> float:
    """The closest approach on a grid fine enough to stand for the continuous motion (a 0.02 s chord
    is within a millimetre of a 2 km arc)."""
    return pair_grid_closest(a, b, step_s)[0]


def random_flight(
    rng: np.random.Generator,
    uav_id: int,
    horizon_s: float,
    area_m: float = 15000.0,
    speeds_m_s: tuple[float, float] = (100.0, 100.0),
) -> Flight:
    """A flight of lines, arcs (either way, 2-4 km radius) and whole loops, from a random pose in a square
    of side area_m, recovered at a random instant (not on the fine grid) or, one time in four, holding on
    to the horizon."""
    pose = Pose(*rng.uniform(0.0, area_m, 2), rng.uniform(0.0, 2.0 * math.pi))
    speed = float(rng.uniform(*speeds_m_s))
    segments = []
    while sum(s.length_m for s in segments) < speed * horizon_s + 1.0:
        kind = rng.integers(3)
        radius = rng.uniform(2000.0, 4000.0)
        side = 1.0 if rng.random() < 0.5 else -1.0
        if kind == 0:
            segments.append(Segment.line(rng.uniform(100.0, 8000.0)))
        elif kind == 1:
            segments.append(Segment.arc(radius, side * rng.uniform(0.1, 2.0 * math.pi)))
        else:
            segments.append(Segment(side / radius, 2.0 * math.pi * radius * rng.integers(1, 4)))
    until_s = horizon_s if rng.random() < 0.25 else float(rng.uniform(0.0, horizon_s))
    return Flight(uav_id, Path(pose, tuple(segments)), speed, until_s)


def pair_block_minima(
    a: Flight, b: Flight, block_s: float = DEFAULT_GRID.block_s, step_s: float = DEFAULT_GRID.fine_step_s
) -> dict[int, float]:
    """Closest approach of the pair's linear motion between grid nodes, per time block: each grid
    segment belongs to the block its start lies in (block edges are nodes, so none straddles one)."""
    until_s = min(a.airborne_until_s, b.airborne_until_s)
    grid = time_grid(until_s, step_s)
    east_a, north_a = a.positions(grid)
    east_b, north_b = b.positions(grid)
    rel_e, rel_n = east_a - east_b, north_a - north_b
    if grid.size == 1:
        return {0: float(math.hypot(rel_e[0], rel_n[0]))}
    e0, n0, de, dn = rel_e[:-1], rel_n[:-1], np.diff(rel_e), np.diff(rel_n)
    speed_sq = de * de + dn * dn
    fraction = np.clip(-(e0 * de + n0 * dn) / np.where(speed_sq > 0, speed_sq, 1.0), 0.0, 1.0) * (speed_sq > 0)
    distance = np.hypot(e0 + fraction * de, n0 + fraction * dn)
    block = np.floor(grid[:-1] / block_s + 1e-9).astype(int)
    minima: dict[int, float] = {}
    for j, d in zip(block.tolist(), distance.tolist(), strict=True):
        minima[j] = min(d, minima.get(j, math.inf))
    return minima


def planned_flights(problem, samples, recovery_sample, paths) -> list[Flight]:
    """The flights a plan makes: recovered UAVs along their paths until their recovery, the others
    holding their course until the route's last sample time."""
    speed = problem.parameters.uav_speed_m_s
    horizon_s = float(samples.times_s[-1])
    return [
        Flight(uav.uav_id, paths[i].path, speed, float(samples.times_s[recovery_sample[i]]))
        if recovery_sample[i] >= 0
        else Flight.holding(uav.uav_id, uav.pose, speed, horizon_s)
        for i, uav in enumerate(problem.uavs)
    ]
