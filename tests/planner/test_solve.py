import dataclasses
import math

import numpy as np
import pytest

from planner.path import Path, Pose, Segment
from planner.problem import RecoveryProblem, UavState
from planner.result import SolverStatus
from planner.route import mother_position_at
from planner.solve import plan_recovery
from tests.planner.reference_geometry import integrate_segments
from tests.planner.scenarios import table4_problem


def assert_plan_is_flyable(problem: RecoveryProblem, plan) -> None:
    params = problem.parameters
    recovered = [u for u in plan.uavs if u.recovered]
    assert plan.recovered_count == len(recovered) == len(plan.sequence)
    times = [plan.uav(uav_id).recovery_time_s for uav_id in plan.sequence]
    # The mother serves one UAV at a time, in sequence order, tau apart at least.
    assert all(b - a >= params.service_time_s - 1e-9 for a, b in zip(times, times[1:], strict=False))
    if recovered:
        assert plan.completion_time_s == pytest.approx(times[-1] + params.service_time_s)
    starts = {u.uav_id: u.pose for u in problem.uavs}
    for uav in recovered:
        path, t = uav.path, uav.recovery_time_s
        assert any(w.start_s - 1e-9 <= t <= w.end_s + 1e-9 for w in uav.windows)
        # Length V * t, curvature bound, and the end pose, checked by quadrature, not by the planner.
        assert math.fsum(s.length_m for s in path.segments) == pytest.approx(params.uav_speed_m_s * t, abs=1e-3)
        assert max(abs(s.curvature_per_m) for s in path.segments) <= 1 / params.uav_turn_radius_m * (1 + 1e-9)
        start = starts[uav.uav_id]
        assert path.start == start
        x, y, h = integrate_segments(
            (start.east_m, start.north_m, start.heading_rad), [(s.curvature_per_m, s.length_m) for s in path.segments]
        )
        mother_east, mother_north = mother_position_at(problem.mother_route, params.mother_speed_m_s, [t])
        assert math.hypot(x - mother_east[0], y - mother_north[0]) < 1e-3
        assert math.hypot(x - uav.recovery_pose.east_m, y - uav.recovery_pose.north_m) < 1e-3
        assert abs(math.remainder(h - uav.recovery_pose.heading_rad, 2 * math.pi)) < 1e-6
        # The recovery heading is the mother's heading there.
        mother_heading = problem.mother_route.sample([params.mother_speed_m_s * t]).heading_rad[0]
        assert abs(math.remainder(h - mother_heading, 2 * math.pi)) < 1e-6
    for uav in plan.uavs:
        assert uav.recovered == (uav.reason is None)


@pytest.mark.parametrize("uav_count", [3, 10])
def test_exact_plans_are_flyable_and_optimal(uav_count):
    problem = table4_problem(uav_count)
    plan = plan_recovery(problem)
    assert plan.solver.method == "exact"
    assert plan.solver.status is SolverStatus.OPTIMAL
    assert plan.objective == pytest.approx(plan.solver.upper_bound)
    assert plan.recovered_count > 0
    assert_plan_is_flyable(problem, plan)
    assert plan.min_separation_m >= problem.parameters.safe_separation_m


def test_ga_plans_are_flyable_and_same_seed_same_plan():
    problem = table4_problem(10, method="ga", generations=150, seed=4)
    first, second = plan_recovery(problem), plan_recovery(problem)
    assert_plan_is_flyable(problem, first)
    assert first.sequence == second.sequence
    assert first.objective == second.objective
    assert [u.path for u in first.uavs] == [u.path for u in second.uavs]


def test_nobody_recoverable_gives_a_valid_plan_with_reasons():
    # Both UAVs fly away from a short route, far behind the mother: no window.
    route = Path(Pose(0.0, 0.0, 0.0), (Segment.line(20000.0),))
    uavs = (UavState(7, Pose(-150000.0, 0.0, math.pi)), UavState(8, Pose(-160000.0, 5000.0, math.pi)))
    plan = plan_recovery(RecoveryProblem(uavs, route))
    assert plan.recovered_count == 0 and plan.objective == 0.0 and plan.sequence == ()
    assert plan.solver.status is SolverStatus.INFEASIBLE
    for uav in plan.uavs:
        assert not uav.recovered and uav.windows == ()
        assert "cannot reach any point of the mother's route" in uav.reason


def test_a_uav_whose_windows_close_while_the_mother_is_busy_is_explained():
    # Two UAVs whose only windows overlap within one service time: one of them cannot be served.
    route = Path(Pose(0.0, 0.0, 0.0), (Segment.line(30000.0),))
    # Each sits on the route ahead of the mother, flying her heading: window ends when she overtakes it.
    uavs = (UavState(1, Pose(12000.0, 0.0, 0.0)), UavState(2, Pose(12001.0, 3000.0, 0.0)))
    problem = RecoveryProblem(uavs, route, dataclasses.replace(table4_problem(1).parameters, service_time_s=500.0))
    plan = plan_recovery(problem)
    assert plan.recovered_count == 1
    (missed,) = [u for u in plan.uavs if not u.recovered]
    assert "before the mother is free again" in missed.reason
    assert_plan_is_flyable(problem, plan)


def test_separation_conflicts_are_avoided_or_reported():
    problem = table4_problem(10)
    tight = dataclasses.replace(problem, parameters=dataclasses.replace(problem.parameters, safe_separation_m=1e7))
    plan = plan_recovery(tight)
    # With an impossible separation, no schedule with two or more airborne UAVs is safe: say so.
    assert plan.solver.status is not SolverStatus.OPTIMAL
    assert "safe separation" in plan.solver.note
    assert plan.separation_ok is False
    assert plan_recovery(problem).separation_ok is True
    assert_plan_is_flyable(tight, plan)


def test_recovery_pose_lies_on_the_route_for_a_closed_form_case():
    # Straight route east along y = 0; a UAV 50 km north heading south meets her on the line.
    route = Path(Pose(0.0, 0.0, 0.0), (Segment.line(200000.0),))
    problem = RecoveryProblem((UavState(1, Pose(60000.0, 50000.0, -math.pi / 2)),), route)
    plan = plan_recovery(problem)
    uav = plan.uav(1)
    assert uav.recovered
    assert uav.recovery_pose.north_m == pytest.approx(0.0, abs=1e-6)
    assert uav.recovery_pose.east_m == pytest.approx(150.0 * uav.recovery_time_s, abs=1e-6)
    assert np.isclose(uav.recovery_pose.heading_rad % (2 * math.pi), 0.0, atol=1e-9)
    assert_plan_is_flyable(problem, plan)


def test_exact_refuses_swarms_beyond_its_limit_with_a_reason():
    from planner.exact import ExactSolverLimitError

    with pytest.raises(ExactSolverLimitError, match="limited to 5 UAVs"):
        plan_recovery(table4_problem(6, method="exact", exact_max_uavs=5))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_large_swarms_with_closing_windows_report_an_honest_status(seed):
    # 24 UAVs ahead of the mother on a straight route, flying roughly her way: the mother overtakes them,
    # so windows close and the order matters. Above the exact limit: the order search.
    rng = np.random.default_rng(seed)
    route = Path(Pose(0.0, 0.0, 0.0), (Segment.line(150000.0),))
    uavs = tuple(
        UavState(i + 1, Pose(rng.uniform(10000, 60000), rng.uniform(-8000, 8000), rng.uniform(-0.6, 0.6)))
        for i in range(24)
    )
    problem = RecoveryProblem(uavs, route)
    plan = plan_recovery(problem)
    assert plan.solver.method in ("ls", "ils")
    assert plan.objective <= plan.solver.upper_bound + 1e-12
    assert plan.solver.gap == pytest.approx(plan.solver.upper_bound - plan.objective, abs=1e-15)
    assert (plan.solver.status is SolverStatus.OPTIMAL) == (plan.objective >= plan.solver.upper_bound - 1e-12)
    if plan.min_separation_m < problem.parameters.safe_separation_m:
        assert "safe separation" in plan.solver.note or "are not recovered and" in plan.solver.note
    assert_plan_is_flyable(problem, plan)
