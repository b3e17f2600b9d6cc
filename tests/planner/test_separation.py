import math

import numpy as np
import pytest

from planner.path import Path, Pose, Segment
from planner.separation import (
    Flight,
    SweepGrid,
    closest_approach,
    flight_boxes,
    holding_course,
    time_grid,
    track_along_path,
)


def test_head_on_offset_tracks_meet_at_their_offset():
    # Two UAVs 10 km apart flying towards each other on lines 300 m apart: closest 300 m at t = 50 s.
    grid = time_grid(120.0, 1.7)  # a step that does not land on the crossing time
    a = holding_course(1, Pose(0.0, 0.0, 0.0), 100.0, grid)
    b = holding_course(2, Pose(10000.0, 300.0, math.pi), 100.0, grid)
    approach = closest_approach(a, b, grid)
    assert approach.distance_m == pytest.approx(300.0, abs=1e-6)
    assert approach.time_s == pytest.approx(50.0, abs=1e-6)


def test_the_recovery_instant_is_checked_even_between_whole_seconds():
    # A is recovered at t = 40.9 s at (4090, 0); B flies north through (4090, 0) at exactly 40.9 s.
    path_a = Path(Pose(0.0, 0.0, 0.0), (Segment.line(20000.0),))
    path_b = Path(Pose(4090.0, -4090.0, math.pi / 2), (Segment.line(20000.0),))
    grid = time_grid(100.0, 1.0, including_s=[40.9])
    a = track_along_path(1, path_a, 100.0, 40.9, grid)
    b = track_along_path(2, path_b, 100.0, 100.0, grid)
    approach = closest_approach(a, b, grid)
    assert approach.distance_m == pytest.approx(0.0, abs=1e-6)
    assert approach.time_s == pytest.approx(40.9)
    # On a whole-second grid the last 0.9 s would be missed: 127 m instead of 0.
    coarse = time_grid(100.0, 1.0)
    missed = closest_approach(track_along_path(1, path_a, 100.0, 40.9, coarse),
                              track_along_path(2, path_b, 100.0, 100.0, coarse), coarse)
    assert missed.distance_m > 100.0


def test_recovered_uav_leaves_the_air():
    grid = time_grid(200.0)
    path = Path(Pose(0.0, 0.0, 0.0), (Segment.line(20000.0),))
    a = track_along_path(1, path, 100.0, 40.0, grid)          # recovered at t = 40 s, 4 km out
    b = holding_course(2, Pose(10000.0, 0.0, math.pi), 100.0, grid)
    approach = closest_approach(a, b, grid)
    assert approach.distance_m == pytest.approx(10000.0 - 8000.0, abs=1e-6)
    assert approach.time_s == pytest.approx(40.0)


def test_boxes_contain_the_whole_flight_in_their_block():
    rng = np.random.default_rng(21)
    grid = SweepGrid()
    for _ in range(50):
        pose = Pose(*rng.uniform(-20000, 20000, 2), rng.uniform(0, 2 * math.pi))
        path = Path(pose, (Segment.line(rng.uniform(0, 20000)), Segment(rng.choice([-1, 1]) / 2000.0, 30000.0),
                           Segment.line(20000.0)))
        flight = Flight(1, path, 100.0, rng.uniform(0.0, 600.0))
        boxes = flight_boxes(flight, grid)
        dense_s = np.linspace(0.0, flight.airborne_until_s, 20001)
        east, north = flight.positions(dense_s)
        block = np.minimum((dense_s // grid.block_s).astype(int), boxes.block_count - 1)
        assert boxes.block_count == max(1, math.ceil(flight.airborne_until_s / grid.block_s))
        assert np.all((boxes.east_min_m[block] <= east) & (east <= boxes.east_max_m[block]))
        assert np.all((boxes.north_min_m[block] <= north) & (north <= boxes.north_max_m[block]))
        # A block's last instant is the next one's first: both boxes hold it.
        edges = np.flatnonzero(np.isclose(dense_s % grid.block_s, 0.0) & (dense_s > 0) & (block > 0))
        for i in edges:
            j = block[i] - 1
            assert boxes.east_min_m[j] <= east[i] <= boxes.east_max_m[j]


def test_arc_sampling_error_is_below_a_metre():
    # Two UAVs on concentric circles (radii 2000 and 2600 m) at the same angular rate: always 600 m apart.
    grid = time_grid(300.0)
    omega = 100.0 / 2000.0
    inner = Path(Pose(2000.0, 0.0, math.pi / 2), (Segment(1 / 2000.0, 2000.0 * omega * 300),))
    outer = Path(Pose(2600.0, 0.0, math.pi / 2), (Segment(1 / 2600.0, 2600.0 * omega * 300),))
    a = track_along_path(1, inner, 100.0, 300.0, grid)
    b = track_along_path(2, outer, 130.0, 300.0, grid)
    assert closest_approach(a, b, grid).distance_m == pytest.approx(600.0, abs=1.0)
    assert np.all(np.isfinite(a.east_m))
