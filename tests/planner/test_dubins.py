import json
import math
from pathlib import Path as FilePath

import numpy as np
import pytest

from planner.dubins import WORDS, dubins_word_paths, dubins_words, shortest_dubins_path
from planner.path import Pose
from tests.planner.reference_geometry import integrate_segments, reference_dubins_length

VECTORS = json.loads((FilePath(__file__).parents[1] / "reference/dubins_vectors.json").read_text())["vectors"]


@pytest.mark.parametrize("vector", VECTORS, ids=[str(i) for i in range(len(VECTORS))])
def test_reference_vectors(vector):
    path = shortest_dubins_path(Pose(*vector["start"]), Pose(*vector["goal"]), vector["radius"])
    assert path.length_m == pytest.approx(vector["length"], rel=1e-9)
    if "word" in vector:
        assert path.word == vector["word"]


@pytest.mark.parametrize("vector", VECTORS, ids=[str(i) for i in range(len(VECTORS))])
def test_reference_vectors_end_at_goal_by_quadrature(vector):
    path = shortest_dubins_path(Pose(*vector["start"]), Pose(*vector["goal"]), vector["radius"]).to_path()
    x, y, h = integrate_segments(vector["start"], [(s.curvature_per_m, s.length_m) for s in path.segments])
    gx, gy, gh = vector["goal"]
    assert math.hypot(x - gx, y - gy) < 1e-6 * max(1.0, vector["radius"])
    assert abs(math.remainder(h - gh, 2 * math.pi)) < 1e-9


def test_vectorised_equals_one_by_one():
    starts = np.array([v["start"] for v in VECTORS])
    goals = np.array([v["goal"] for v in VECTORS])
    for radius in (1.0, 2.0, 3.0):
        words = dubins_words(starts[:, 0], starts[:, 1], starts[:, 2], goals[:, 0], goals[:, 1], goals[:, 2], radius)
        for index, (start, goal) in enumerate(zip(starts, goals, strict=True)):
            single = shortest_dubins_path(Pose(*start), Pose(*goal), radius)
            assert words.shortest_length_m[index] == pytest.approx(single.length_m, rel=1e-12)


def test_random_poses_against_geometric_reference():
    rng = np.random.default_rng(7)
    for _ in range(400):
        radius = rng.uniform(0.5, 3.0)
        scale = rng.choice([0.5, 2.0, 10.0, 50.0])
        start = (rng.uniform(-scale, scale), rng.uniform(-scale, scale), rng.uniform(-4, 8))
        goal = (rng.uniform(-scale, scale), rng.uniform(-scale, scale), rng.uniform(-4, 8))
        ours = shortest_dubins_path(Pose(*start), Pose(*goal), radius).length_m
        assert ours == pytest.approx(reference_dubins_length(start, goal, radius), rel=1e-9, abs=1e-9)


def test_every_word_reaches_the_goal():
    rng = np.random.default_rng(3)
    for _ in range(100):
        start = Pose(rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(0, 6.28))
        goal = Pose(rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(0, 6.28))
        for word in dubins_word_paths(start, goal, 1.0):
            end = word.to_path().end
            assert end.distance_to_m(goal) < 1e-9
            assert abs(math.remainder(end.heading_rad - goal.heading_rad, 2 * math.pi)) < 1e-9
            assert word.word in WORDS


def test_exactly_tangent_and_almost_full_turns_are_not_inflated():
    # A goal straight ahead: any spurious 2*pi turn from wrapping would add 2*pi*R.
    for heading in (0.0, 1e-17, 2 * math.pi - 1e-17, math.pi / 3):
        start = Pose(0.0, 0.0, heading)
        goal = Pose(100 * math.cos(heading), 100 * math.sin(heading), heading)
        assert shortest_dubins_path(start, goal, 2.0).length_m == pytest.approx(100.0, rel=1e-12)
