"""FleetProblem: each mother's own problem, validation that names the mother and the field, the work of the fleet."""

from __future__ import annotations

import dataclasses

import pytest

from planner.errors import ProblemError
from planner.fleet_problem import MAX_MOTHERS, FleetProblem, Mother
from planner.limits import PlannerLimits, WorkLimitError, combine_work
from planner.path import Path, Pose, Segment
from planner.problem import RecoveryParameters, RecoveryProblem, UavState

ROUTE = Path(Pose(0.0, 0.0, 0.0), (Segment.line(100_000.0),))
OTHER = Path(Pose(0.0, 50_000.0, 0.0), (Segment.line(80_000.0),))
UAVS = (UavState(1, Pose(20_000.0, 10_000.0, 0.0)), UavState(2, Pose(30_000.0, 40_000.0, 1.0)))


def test_each_mother_has_her_own_route_speed_and_service_time_and_the_problems_by_default():
    params = RecoveryParameters(mother_speed_m_s=150.0, service_time_s=60.0)
    problem = FleetProblem(
        UAVS,
        (Mother(7, ROUTE), Mother(9, OTHER, speed_m_s=120.0, service_time_s=90.0, committed_recovery_times_s=[5])),
        params,
    )
    first, second = problem.mother_problem(0), problem.mother_problem(1)
    assert first.mother_route == ROUTE and first.parameters == params and first.committed_recovery_times_s == ()
    assert second.mother_route == OTHER and second.committed_recovery_times_s == (5.0,)
    assert (second.parameters.mother_speed_m_s, second.parameters.service_time_s) == (120.0, 90.0)
    assert dataclasses.replace(second.parameters, mother_speed_m_s=150.0, service_time_s=60.0) == params
    assert problem.mother_ids == (7, 9) and problem.uav_ids == (1, 2) and problem.mother_count == 2
    assert (problem.service_time_s(1), problem.mother_speed_m_s(1)) == (90.0, 120.0)


def test_a_single_problem_is_a_fleet_of_one():
    single = RecoveryProblem(UAVS, ROUTE, committed_recovery_times_s=(12.0,))
    fleet = FleetProblem.of_single(single, system_id=3)
    assert fleet.mother_problem(0) == single
    assert fleet.work == single.work


@pytest.mark.parametrize(
    ("mothers", "field", "message"),
    [
        ((), "mothers", "at least one"),
        ((Mother(1, ROUTE), Mother(1, OTHER)), "mothers[1].system_id", "duplicate mother system id 1"),
        ((Mother(-1, ROUTE),), "mothers[0].system_id", "non-negative integer"),
        ((Mother(1, ROUTE), Mother(2, "north")), "mothers[1].route", "must be a Path"),
        ((Mother(1, ROUTE), Mother(2, OTHER, speed_m_s=5000.0)), "mothers[1].speed_m_s", "between 1 and 1000 m/s"),
        ((Mother(1, ROUTE), Mother(2, OTHER, service_time_s=-1.0)), "mothers[1].service_time_s", "positive"),
        (
            (Mother(1, ROUTE), Mother(2, OTHER, service_time_s=0.1)),
            "parameters.sample_spacing_m",
            r"with mothers\[1\] \(system id 2\)",
        ),
        (
            (Mother(1, ROUTE), Mother(2, OTHER, committed_recovery_times_s=(float("nan"),))),
            "mothers[1].committed_recovery_times_s[0]",
            "finite",
        ),
        (
            (Mother(1, ROUTE), Mother(2, Path(Pose(0.0, 0.0, 0.0), ()))),
            "mothers[1].route",
            "zero length",
        ),
        (tuple(Mother(i, ROUTE) for i in range(MAX_MOTHERS + 1)), "mothers", f"the {MAX_MOTHERS} one plan may hold"),
    ],
)
def test_bad_mothers_are_refused_naming_the_field(mothers, field, message):
    with pytest.raises(ProblemError, match=message) as raised:
        FleetProblem(UAVS, mothers)
    assert raised.value.field == field


def test_the_work_of_all_mothers_counts_against_the_caps():
    # Each mother alone is within the window-cell cap; both together are not.
    one = RecoveryProblem(UAVS, ROUTE).work
    limits = PlannerLimits(max_window_cells=int(one.window_cells * 1.5))
    RecoveryProblem(UAVS, ROUTE, limits=limits)
    with pytest.raises(WorkLimitError, match="max_window_cells") as raised:
        FleetProblem(UAVS, (Mother(1, ROUTE), Mother(2, ROUTE)), limits=limits)
    assert raised.value.limit == "max_window_cells"
    both = combine_work([one, one])
    assert both.window_cells == 2 * one.window_cells and both.route_samples == 2 * one.route_samples
    assert both.uav_seconds == one.uav_seconds  # the UAVs fly until the longest route ends, not twice


def test_a_mothers_own_work_limit_names_her():
    limits = PlannerLimits(max_route_samples=900)
    with pytest.raises(WorkLimitError, match=r"with mothers\[0\] \(system id 4\)") as raised:
        FleetProblem(UAVS, (Mother(4, ROUTE), Mother(5, OTHER)), limits=limits)
    assert raised.value.limit == "max_route_samples"


def test_the_swarms_own_faults_are_named_as_the_swarms():
    with pytest.raises(ProblemError) as raised:
        FleetProblem((UAVS[0], UAVS[0]), (Mother(1, ROUTE), Mother(2, OTHER)))
    assert raised.value.field == "uavs[1].uav_id" and raised.value.message == "duplicate UAV id 1"
    with pytest.raises(ProblemError, match="the swarm is empty"):
        FleetProblem((), (Mother(1, ROUTE),))
