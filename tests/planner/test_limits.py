"""Inputs that would take absurd work are refused up front, naming the input and the limit."""

import dataclasses
import math

import pytest

from planner.errors import ProblemError
from planner.limits import PlannerLimits, WorkLimitError, estimate_work
from planner.path import Path, Pose, Segment
from planner.problem import RecoveryParameters, RecoveryProblem, UavState


def problem(uav_count=3, route_m=300_000.0, limits: PlannerLimits | None = None, **parameters) -> RecoveryProblem:
    uavs = tuple(UavState(i + 1, Pose(1000.0 * i, 20_000.0, 0.0)) for i in range(uav_count))
    route = Path(Pose(0.0, 0.0, math.pi / 2), (Segment.line(route_m),))
    return RecoveryProblem(uavs, route, RecoveryParameters(**parameters), limits=limits or PlannerLimits())


@pytest.mark.parametrize("speed", [0.003, 0.001, 1e-300, 0.5, 1001.0, 3e38])
def test_mother_speeds_that_are_not_airspeeds_are_refused(speed):
    with pytest.raises(ProblemError, match="airspeed between 1 and 1000 m/s") as error:
        problem(mother_speed_m_s=speed)
    assert error.value.field == "parameters.mother_speed_m_s"


def test_a_slow_mother_over_a_long_route_is_refused_for_its_flight_time():
    # 1 m/s is an airspeed, but 1000 UAVs over 300 km at 1 m/s are 3e8 UAV-seconds of flight.
    with pytest.raises(WorkLimitError, match="UAV-seconds") as error:
        problem(uav_count=1001, mother_speed_m_s=1.0, sample_spacing_m=50.0)
    assert error.value.limit == "max_uav_seconds" and error.value.field == "parameters.mother_speed_m_s"


@pytest.mark.parametrize(
    ("spacing_m", "message", "field"),
    [
        (1e-6, "samples", "parameters.sample_spacing_m"),
        (0.5, "samples", "parameters.sample_spacing_m"),
        (1e7, "longer than the service time", "parameters.sample_spacing_m"),
        (9001.0, "longer than the service time", "parameters.sample_spacing_m"),  # 60.007 s apart at 150 m/s
    ],
)
def test_absurd_sample_spacings_are_refused(spacing_m, message, field):
    with pytest.raises(ProblemError, match=message) as error:
        problem(sample_spacing_m=spacing_m)
    assert error.value.field == field


def test_a_spacing_of_exactly_one_service_time_is_allowed():
    assert problem(sample_spacing_m=9000.0).parameters.sample_spacing_m == 9000.0


def test_each_cap_names_itself():
    cases = [
        (PlannerLimits(max_uavs=2), "max_uavs"),
        (PlannerLimits(max_route_samples=1000), "max_route_samples"),
        (PlannerLimits(max_window_cells=5000), "max_window_cells"),
        (PlannerLimits(max_uav_seconds=1000.0), "max_uav_seconds"),
        (PlannerLimits(max_memory_bytes=1000), "max_memory_bytes"),
    ]
    for limits, name in cases:
        with pytest.raises(WorkLimitError) as error:
            problem(limits=limits)
        assert error.value.limit == name and name in str(error.value)


def test_the_defaults_admit_a_thousand_uavs_on_a_fourteen_thousand_km_route():
    estimate = estimate_work(1000, 14_460_000.0, 100.0, 150.0)
    assert estimate.route_samples == 144_602
    assert estimate.uav_seconds == pytest.approx(1000 * 14_460_000.0 / 150.0)
    limits = PlannerLimits()
    assert estimate.window_cells <= limits.max_window_cells and estimate.uav_seconds <= limits.max_uav_seconds
    assert estimate.memory_bytes <= 2 * 2**30


def test_limits_must_be_positive():
    with pytest.raises(ValueError, match="max_uavs"):
        dataclasses.replace(PlannerLimits(), max_uavs=0)
