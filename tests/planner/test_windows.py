import math

import numpy as np
import pytest

from planner.dubins import dubins_words
from planner.errors import UncoveredLengthError
from planner.homotopy import feasible_lengths, path_of_length
from planner.path import Path, Pose, Segment
from planner.problem import RecoveryParameters, RecoveryProblem, UavState
from planner.windows import compute_windows, intervals_of


def _random_problem(rng, uav_count=12) -> RecoveryProblem:
    uavs = tuple(
        UavState(i + 1, Pose(*rng.uniform(0, 120000, 2), rng.uniform(0, 2 * math.pi))) for i in range(uav_count)
    )
    route = Path(
        Pose(0.0, 60000.0, rng.uniform(-0.3, 0.3)),
        (
            Segment.line(60000),
            Segment.arc(8000, 1.2),
            Segment.line(40000),
            Segment.arc(6000, -2.0),
            Segment.line(80000),
        ),
    )
    return RecoveryProblem(uavs, route, RecoveryParameters())


def test_prefiltered_windows_equal_the_full_computation():
    rng = np.random.default_rng(5)
    problem = _random_problem(rng, 20)
    windows = compute_windows(problem)
    samples = windows.samples
    pose = np.array([[u.pose.east_m, u.pose.north_m, u.pose.heading_rad] for u in problem.uavs])
    words = dubins_words(
        pose[:, :1],
        pose[:, 1:2],
        pose[:, 2:],
        samples.east_m[None],
        samples.north_m[None],
        samples.heading_rad[None],
        problem.parameters.uav_turn_radius_m,
    )
    available = problem.parameters.uav_speed_m_s * samples.times_s[None, :]
    full = feasible_lengths(words, np.broadcast_to(available, words.shortest_length_m.shape))
    assert np.array_equal(windows.table.dense_mask(), full)
    assert full.any() and not full.all()


def test_window_times_are_flyable_and_others_are_not():
    rng = np.random.default_rng(9)
    problem = _random_problem(rng, 8)
    windows = compute_windows(problem)
    params = problem.parameters
    feasible = windows.table.dense_mask()
    checked_in = checked_out = 0
    for _ in range(300):
        i = int(rng.integers(feasible.shape[0]))
        k = int(rng.integers(feasible.shape[1]))
        start, goal = problem.uavs[i].pose, windows.samples.pose(k)
        length = params.uav_speed_m_s * windows.samples.times_s[k]
        if feasible[i, k]:
            shaped = path_of_length(start, goal, params.uav_turn_radius_m, length)
            assert shaped.path.length_m == pytest.approx(length, abs=1e-3)
            checked_in += 1
        else:
            with pytest.raises(UncoveredLengthError):
                path_of_length(start, goal, params.uav_turn_radius_m, length)
            checked_out += 1
    assert checked_in > 30 and checked_out > 30


def test_window_closes_when_the_mother_overtakes_the_uav():
    # A UAV 30 km ahead on the mother's line, flying her heading, slower than her. A meeting point 150 t
    # ahead of her start is reachable by flying straight while 150 t - 30000 <= 100 t, i.e. until t = 600 s,
    # when she overtakes it. From t = 200 s (the point is ahead of the UAV) the straight segment plus
    # loops covers every extra length, so the last window is exactly [200, 600] s.
    uav = UavState(1, Pose(30000.0, 0.0, 0.0))
    route = Path(Pose(0.0, 0.0, 0.0), (Segment.line(200000),))
    windows = compute_windows(RecoveryProblem((uav,), route)).windows(0)
    assert windows[-1].start_s == pytest.approx(200.0, abs=1e-6)
    assert windows[-1].end_s == pytest.approx(600.0, abs=1e-6)


def test_intervals_of_multi_region_masks():
    times = np.arange(10) * 2.0
    mask = np.array([0, 1, 1, 0, 0, 1, 0, 1, 1, 1], dtype=bool)
    assert [(w.start_s, w.end_s) for w in intervals_of(mask, times)] == [(2.0, 4.0), (10.0, 10.0), (14.0, 18.0)]
    assert intervals_of(np.zeros(4, bool), times[:4]) == ()
