"""The execution monitor's rules on closed-form geometry: the along-track error as a time and the cross-track
error against a planned path of lines and arcs, and the states in their order of precedence."""

from __future__ import annotations

import math

import pytest

from gcs.services.monitor import MonitorThresholds, PathDeviation, monitor_state, path_deviation
from planner.path import Path, Pose, Segment

SPEED_M_S = 100.0
# East 20 km (planner heading 0 is east), then a left quarter turn of radius 2 km.
PATH = Path(Pose(0.0, 0.0, 0.0), (Segment.line(20_000.0), Segment.arc(2000.0, math.pi / 2)))


def test_on_the_line_ahead_behind_and_beside():
    # 50 s after the epoch the plan puts the UAV at 5000 m east.
    on = path_deviation(PATH, SPEED_M_S, 50.0, 5000.0, 0.0)
    assert (on.along_track_time_s, on.cross_track_m) == pytest.approx((0.0, 0.0), abs=1e-6)
    ahead = path_deviation(PATH, SPEED_M_S, 50.0, 5700.0, 0.0)
    assert ahead.along_track_time_s == pytest.approx(7.0, abs=1e-6)
    behind_left = path_deviation(PATH, SPEED_M_S, 50.0, 4800.0, 40.0)  # north of an eastward path: its left
    assert (behind_left.along_track_time_s, behind_left.cross_track_m) == pytest.approx((-2.0, -40.0), abs=1e-6)


def test_on_the_arc():
    # 30 deg into the turn, centre (20000, 2000): the point on the circle, and 25 m outside it (to the right).
    angle = math.radians(30.0)
    elapsed_s = (20_000.0 + 2000.0 * angle) / SPEED_M_S
    on_circle = (20_000.0 + 2000.0 * math.sin(angle), 2000.0 - 2000.0 * math.cos(angle))
    on = path_deviation(PATH, SPEED_M_S, elapsed_s, *on_circle)
    assert (on.along_track_time_s, on.cross_track_m) == pytest.approx((0.0, 0.0), abs=0.01)
    outside = (20_000.0 + 2025.0 * math.sin(angle), 2000.0 - 2025.0 * math.cos(angle))
    right = path_deviation(PATH, SPEED_M_S, elapsed_s, *outside)
    assert right.cross_track_m == pytest.approx(25.0, abs=0.01)
    assert right.along_track_time_s == pytest.approx(0.0, abs=0.01)


def test_before_the_epoch_the_plan_holds_the_start():
    early = path_deviation(PATH, SPEED_M_S, -10.0, -1000.0, 0.0)
    assert early.along_track_time_s == pytest.approx(0.0, abs=1e-6)  # projected on the start: on schedule
    assert path_deviation(PATH, SPEED_M_S, -10.0, 500.0, 0.0).along_track_time_s == pytest.approx(5.0, abs=1e-6)


THRESHOLDS = MonitorThresholds(
    deviating_time_s=5.0, deviating_cross_track_m=100.0, off_plan_time_s=30.0, off_plan_cross_track_m=500.0
)


def _state(**overrides):
    values = dict(captured=False, missed=False, stale=False, mode="AUTO", deviation=PathDeviation(0.0, 0.0))
    values.update(overrides)
    return monitor_state(thresholds=THRESHOLDS, **values)


@pytest.mark.parametrize(
    ("overrides", "state"),
    [
        ({}, "on_track"),
        ({"deviation": PathDeviation(4.9, 99.0)}, "on_track"),
        ({"deviation": PathDeviation(-5.1, 0.0)}, "deviating"),
        ({"deviation": PathDeviation(0.0, -120.0)}, "deviating"),
        ({"deviation": PathDeviation(31.0, 0.0)}, "off_plan"),
        ({"deviation": PathDeviation(0.0, 501.0)}, "off_plan"),
        ({"mode": "LOITER"}, "off_plan"),
        ({"mode": "LOITER", "stale": True}, "lost"),
        ({"stale": True, "missed": True}, "missed"),
        ({"captured": True, "stale": True, "mode": "MANUAL"}, "captured"),
        ({"deviation": None}, "on_track"),
    ],
)
def test_states_in_their_order_of_precedence(overrides, state):
    assert _state(**overrides) == state
