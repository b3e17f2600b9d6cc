import json
import math
from pathlib import Path as FilePath

import numpy as np
import pytest

from planner.dubins import dubins_word_paths, shortest_dubins_path
from planner.errors import UncoveredLengthError
from planner.homotopy import PathVariant, construction_options, length_coverage, path_of_length
from planner.path import Pose
from tests.planner.reference_geometry import integrate_segments

TABLES = json.loads((FilePath(__file__).parents[1] / "reference/paper_tables.json").read_text())
R_M = 2000.0


def _paper_pose(entry) -> Pose:
    return Pose(entry["x_km"] * 1000.0, entry["y_km"] * 1000.0, math.radians(entry["heading_deg_ccw_from_east"]))


CASES = TABLES["table1_table2_path_length_coverage"]["cases"]
START = _paper_pose(TABLES["table1_table2_path_length_coverage"]["uav_start"])


@pytest.mark.parametrize("case", CASES, ids=[c["index"] for c in CASES])
def test_table2_coverage(case):
    coverage = length_coverage(START, _paper_pose(case["recovery"]), R_M)
    ((h1_lo, h1_hi),) = coverage.by_construction["1"]
    assert h1_lo == 0.0
    assert h1_hi == pytest.approx(case["homotopy1_extra_length_km"][1] * 1000.0, abs=100.0)
    ((h2_lo, h2_hi),) = coverage.by_construction["2"]
    assert h2_lo == pytest.approx(case["homotopy2_extra_length_km_min"] * 1000.0, abs=10.0)
    assert h2_hi == math.inf
    assert coverage.intervals_m == ((0.0, math.inf),)


def assert_flyable(shaped, start: Pose, goal: Pose, length_m: float, radius_m: float):
    """Checks a path independently of the planner's own integration."""
    segments = shaped.path.segments
    assert math.fsum(s.length_m for s in segments) == pytest.approx(length_m, abs=1e-3)
    assert all(abs(s.curvature_per_m) <= 1.0 / radius_m * (1 + 1e-9) for s in segments)
    assert all(s.length_m >= 0 for s in segments)
    x, y, h = integrate_segments(
        (start.east_m, start.north_m, start.heading_rad), [(s.curvature_per_m, s.length_m) for s in segments]
    )
    assert math.hypot(x - goal.east_m, y - goal.north_m) < 1e-3
    assert abs(math.remainder(h - goal.heading_rad, 2 * math.pi)) < 1e-6


@pytest.mark.parametrize("case", CASES, ids=[c["index"] for c in CASES])
@pytest.mark.parametrize("extra_km", [0.0, 0.001, 3.0, 12.0, 12.57, 19.0, 40.0, 123.4])
def test_table1_paths_have_the_exact_length(case, extra_km):
    goal = _paper_pose(case["recovery"])
    dubins = shortest_dubins_path(START, goal, R_M).length_m
    length = dubins + extra_km * 1000.0
    for variant in (PathVariant(1, 0.5), PathVariant(-1, 0.1)):
        shaped = path_of_length(START, goal, R_M, length, variant)
        assert_flyable(shaped, START, goal, length, R_M)


def test_homotopy_choice_follows_the_paper():
    goal = _paper_pose(CASES[0]["recovery"])
    dubins = shortest_dubins_path(START, goal, R_M).length_m
    assert path_of_length(START, goal, R_M, dubins).homotopy == "dubins"
    assert path_of_length(START, goal, R_M, dubins + 5000).homotopy == "1"
    assert path_of_length(START, goal, R_M, dubins + 25000).homotopy == "2"


def test_legged_bump_closes_the_gap_for_medium_segments():
    # A 10 km straight segment (between 4R = 8 km and the paper's ~22 km threshold): homotopy 1 reaches
    # (pi/2 - 1) * 10 km = 5.71 km, homotopy 2 starts at 12.57 km; the legged bump fills the band.
    start, goal = Pose(0, 0, 0), Pose(10000, 0, 0)
    coverage = length_coverage(start, goal, R_M)
    assert coverage.by_construction["1"] == ((0.0, pytest.approx((math.pi / 2 - 1) * 10000)),)
    assert coverage.by_construction["3"][0][0] == pytest.approx((2 * math.pi - 4) * R_M)
    assert coverage.intervals_m == ((0.0, math.inf),)
    shaped = path_of_length(start, goal, R_M, 10000 + 9000)
    assert shaped.homotopy == "3"
    assert_flyable(shaped, start, goal, 19000, R_M)


def test_short_segment_gap_is_reported_not_approximated():
    # A 1 km straight segment: homotopy 1 reaches 4R asin(l/4R) - l = 10.5 m; the band up to what other
    # words or loops cover is a real gap.
    start, goal = Pose(0, 0, 0), Pose(1000, 0, 0)
    coverage = length_coverage(start, goal, R_M)
    hom1_max = 4 * R_M * math.asin(1000 / (4 * R_M)) - 1000
    assert coverage.by_construction["1"][0][1] == pytest.approx(hom1_max)
    assert not coverage.covers(2000.0)
    with pytest.raises(UncoveredLengthError) as raised:
        path_of_length(start, goal, R_M, 1000 + 2000.0)
    lo, hi = raised.value.uncovered_band_m
    assert lo <= 2000.0 <= hi
    assert lo == pytest.approx(hom1_max)
    assert "uncovered band" in str(raised.value)
    with pytest.raises(UncoveredLengthError):
        path_of_length(start, goal, R_M, 999.0)


def test_random_requests_are_exact_or_refused_consistently_with_coverage():
    rng = np.random.default_rng(11)
    built = refused = 0
    for _ in range(300):
        start = Pose(*rng.uniform(-20000, 20000, 2), rng.uniform(0, 2 * math.pi))
        goal = Pose(*rng.uniform(-20000, 20000, 2), rng.uniform(0, 2 * math.pi))
        coverage = length_coverage(start, goal, R_M)
        extra = rng.choice([rng.uniform(0, 2000), rng.uniform(0, 20000), rng.uniform(0, 200000)])
        length = coverage.dubins_length_m + extra
        if coverage.covers(extra):
            assert_flyable(
                path_of_length(start, goal, R_M, length, PathVariant(int(rng.choice([-1, 1])))),
                start,
                goal,
                length,
                R_M,
            )
            built += 1
        else:
            with pytest.raises(UncoveredLengthError):
                path_of_length(start, goal, R_M, length)
            refused += 1
    assert built > 200 and refused > 0


def test_variants_keep_length_and_ends_but_change_the_shape():
    start, goal = Pose(0, 0, 0), Pose(40000, 0, 0)
    a = path_of_length(start, goal, R_M, 60000, PathVariant(1, 0.5))
    b = path_of_length(start, goal, R_M, 60000, PathVariant(-1, 0.5))
    assert a.path.length_m == pytest.approx(b.path.length_m, abs=1e-6)
    mid_a, mid_b = a.path.sample([30000.0]), b.path.sample([30000.0])
    assert mid_a.north_m[0] == pytest.approx(-mid_b.north_m[0], abs=1e-6)
    assert abs(mid_a.north_m[0]) > 1000


def test_every_construction_option_is_flyable_and_options_differ():
    rng = np.random.default_rng(12)
    multi = 0
    for _ in range(150):
        start = Pose(*rng.uniform(-30000, 30000, 2), rng.uniform(0, 2 * math.pi))
        goal = Pose(*rng.uniform(-30000, 30000, 2), rng.uniform(0, 2 * math.pi))
        words = dubins_word_paths(start, goal, R_M)
        length = words[0].length_m + rng.choice([rng.uniform(0, 3000), rng.uniform(8000, 60000)])
        options = construction_options(words, length, R_M)
        midpoints = set()
        for option in range(len(options)):
            shaped = path_of_length(start, goal, R_M, length, PathVariant(1, 0.5, option))
            assert_flyable(shaped, start, goal, length, R_M)
            word, code = options[option]
            assert shaped.base_word == word.word and shaped.homotopy in (str(code), "dubins")
            mid = shaped.path.sample([length / 2])
            midpoints.add((round(float(mid.east_m[0])), round(float(mid.north_m[0]))))
        multi += len(options) > 1
        assert len(midpoints) == len(options)  # each option is a different path
        with pytest.raises(UncoveredLengthError):
            path_of_length(start, goal, R_M, length, PathVariant(1, 0.5, len(options)))
    assert multi > 60  # most lengths can be made more than one way
