"""The mother's route predicted by constant-turn extrapolation, against closed-form straight and circular tracks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gcs.services.route_prediction import RoutePredictionError, predict_route

SPEED_M_S = 150.0


def test_a_straight_track_predicts_its_line():
    times = np.arange(0.0, 31.0, 1.0)
    heading = math.radians(30.0)  # planner convention, counter-clockwise from east
    east, north = 1000.0 + SPEED_M_S * times * math.cos(heading), -500.0 + SPEED_M_S * times * math.sin(heading)
    predicted = predict_route(times, east, north, horizon_s=600.0)
    assert predicted.turn_rate_rad_s == 0.0 and predicted.speed_m_s == pytest.approx(SPEED_M_S)
    assert predicted.path.length_m == pytest.approx(SPEED_M_S * 600.0)
    end = predicted.path.end
    assert (end.east_m, end.north_m) == pytest.approx(
        (east[-1] + SPEED_M_S * 600.0 * math.cos(heading), north[-1] + SPEED_M_S * 600.0 * math.sin(heading)), abs=0.01
    )


@pytest.mark.parametrize("turn_sign", [1.0, -1.0])
def test_a_steady_turn_predicts_its_circle(turn_sign):
    radius_m = 8000.0
    rate = turn_sign * SPEED_M_S / radius_m
    times = np.arange(0.0, 31.0, 1.0)
    # On the circle around the origin, starting at angle 0 (east), moving counter-clockwise for a left turn.
    angle = rate * times
    east, north = radius_m * np.cos(angle), turn_sign * radius_m * np.sin(np.abs(angle))
    predicted = predict_route(times, east, north, horizon_s=300.0)
    assert predicted.turn_rate_rad_s == pytest.approx(rate, rel=1e-3)
    future = rate * (times[-1] + 300.0)
    end = predicted.path.end
    expected = (radius_m * math.cos(future), turn_sign * radius_m * math.sin(abs(future)))
    assert math.dist((end.east_m, end.north_m), expected) < 1.0


def test_too_little_track_or_a_parked_mother_is_refused_with_the_reason():
    with pytest.raises(RoutePredictionError, match="at least 3"):
        predict_route(np.array([0.0, 1.0]), np.array([0.0, 150.0]), np.array([0.0, 0.0]))
    with pytest.raises(RoutePredictionError, match="not moving"):
        predict_route(np.arange(5.0), np.zeros(5), np.zeros(5))
