"""plan_fleet end to end: flyable paths to the right mother, each mother's own speed and service time, J from the
plan, separation against brute force (between UAVs, and from the mothers a UAV does not join), route warnings,
refusals, and one mother planned exactly as plan_recovery plans her."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from planner.errors import FleetExactLimitError, ProblemError
from planner.fleet_problem import FleetProblem, Mother
from planner.fleet_solve import plan_fleet
from planner.path import Path, Pose, Segment
from planner.problem import RecoveryParameters, RecoveryProblem, SolverSettings, UavState
from planner.rendezvous import RendezvousPlanner
from planner.result import SolverStatus
from planner.route import mother_position_at
from planner.separation import Flight
from planner.solve import plan_recovery
from planner.windows import compute_windows
from tests.planner.reference_geometry import integrate_segments
from tests.planner.scenarios import table4_problem
from tests.planner.separation_reference import pair_grid_closest

SOUTH = Mother(21, Path(Pose(0.0, 0.0, 0.0), (Segment.line(120_000.0),)))
NORTH = Mother(22, Path(Pose(0.0, 40_000.0, 0.0), (Segment.line(100_000.0),)), speed_m_s=125.0, service_time_s=80.0)


def two_mother_problem(seed: int = 0, uav_count: int = 8, **solver) -> FleetProblem:
    rng = np.random.default_rng(seed)
    uavs = []
    while len(uavs) < uav_count:
        pose = Pose(rng.uniform(5_000, 60_000), rng.uniform(-15_000, 55_000), rng.uniform(0, 2 * math.pi))
        if all(pose.distance_to_m(u.pose) > 3_000 for u in uavs):
            uavs.append(UavState(100 + len(uavs), pose))
    return FleetProblem(tuple(uavs), (SOUTH, NORTH), RecoveryParameters(), SolverSettings(**solver))


def uav_flights(problem: FleetProblem, plan) -> list[Flight]:
    speed = problem.parameters.uav_speed_m_s
    horizon_s = max(m.route.length_m / problem.mother_speed_m_s(i) for i, m in enumerate(problem.mothers))
    flights = []
    for uav, uav_plan in zip(problem.uavs, plan.uavs, strict=True):
        if uav_plan.recovered:
            flights.append(Flight(uav.uav_id, uav_plan.path, speed, uav_plan.recovery_time_s))
        else:
            flights.append(Flight.holding(uav.uav_id, uav.pose, speed, horizon_s))
    return flights


def mother_flight(problem: FleetProblem, index: int) -> Flight:
    mother, speed = problem.mothers[index], problem.mother_speed_m_s(index)
    return Flight(mother.system_id, mother.route, speed, mother.route.length_m / speed)


def assert_fleet_plan_is_flyable(problem: FleetProblem, plan) -> None:
    params = problem.parameters
    by_id = {u.uav_id: u for u in problem.uavs}
    assert len(plan.mothers) == problem.mother_count
    recovered = [u for u in plan.uavs if u.recovered]
    assert plan.recovered_count == len(recovered) == sum(m.recovered_count for m in plan.mothers)
    for index, mother in enumerate(plan.mothers):
        assert (mother.index, mother.system_id) == (index, problem.mothers[index].system_id)
        tau, speed = problem.service_time_s(index), problem.mother_speed_m_s(index)
        assert (mother.service_time_s, mother.speed_m_s) == (tau, speed)
        times = mother.recovery_times_s
        assert all(b - a >= tau - 1e-9 for a, b in zip(times, times[1:], strict=False))
        assert mother.completion_time_s == (pytest.approx(times[-1] + tau) if times else 0.0)
        for uav_id, time_s in zip(mother.sequence, times, strict=True):
            uav = plan.uav(uav_id)
            assert (uav.mother_index, uav.mother_id, uav.recovery_time_s) == (index, mother.system_id, time_s)
    assert plan.completion_time_s == pytest.approx(max(m.completion_time_s for m in plan.mothers))
    # J from the plan alone: alpha F/N + beta (sum tau_m f_m) / (M t_N).
    weighted = sum(m.service_time_s * m.recovered_count for m in plan.mothers)
    expected = params.alpha * plan.recovered_count / len(problem.uavs) + params.beta * weighted / (
        problem.mother_count * plan.completion_time_s
    )
    assert plan.objective == pytest.approx(expected, rel=1e-12)
    for uav in recovered:
        index, t = uav.mother_index, uav.recovery_time_s
        route, speed = problem.mothers[index].route, problem.mother_speed_m_s(index)
        assert any(w.start_s - 1e-9 <= t <= w.end_s + 1e-9 for w in uav.windows[index])
        path, start = uav.path, by_id[uav.uav_id].pose
        assert path.start == start
        assert math.fsum(s.length_m for s in path.segments) == pytest.approx(params.uav_speed_m_s * t, abs=1e-3)
        assert max(abs(s.curvature_per_m) for s in path.segments) <= 1 / params.uav_turn_radius_m * (1 + 1e-9)
        x, y, h = integrate_segments(
            (start.east_m, start.north_m, start.heading_rad), [(s.curvature_per_m, s.length_m) for s in path.segments]
        )
        mother_east, mother_north = mother_position_at(route, speed, [t])
        assert math.hypot(x - mother_east[0], y - mother_north[0]) < 1e-3
        assert abs(math.remainder(h - route.sample([speed * t]).heading_rad[0], 2 * math.pi)) < 1e-6
    for uav in plan.uavs:
        assert uav.recovered == (uav.reason is None) == (uav.mother_index is not None)
        assert len(uav.windows) == problem.mother_count


def assert_separation_by_brute_force(problem: FleetProblem, plan) -> None:
    safe_m = problem.parameters.safe_separation_m
    flights = uav_flights(problem, plan)
    recovered = [u.recovered for u in plan.uavs]
    closest_uavs = math.inf
    for i in range(len(flights)):
        for j in range(i + 1, len(flights)):
            distance = pair_grid_closest(flights[i], flights[j])[0]
            closest_uavs = min(closest_uavs, distance)
            if plan.separation_ok and (recovered[i] or recovered[j]):
                assert distance >= safe_m - 1e-6, (flights[i].uav_id, flights[j].uav_id)
    if math.isfinite(closest_uavs) and closest_uavs < 1e5:
        assert plan.min_separation_m == pytest.approx(closest_uavs, abs=1.0)
    closest_mother = math.inf
    for m in range(problem.mother_count):
        mother = mother_flight(problem, m)
        for uav_plan, flight in zip(plan.uavs, flights, strict=True):
            if uav_plan.mother_index == m:
                continue  # it joins her
            distance = pair_grid_closest(mother, flight)[0]
            closest_mother = min(closest_mother, distance)
            if plan.separation_ok and uav_plan.recovered:
                assert distance >= safe_m - 1e-6, (uav_plan.uav_id, m)
    if closest_mother < 1e5:
        assert plan.min_mother_separation_m == pytest.approx(closest_mother, abs=1.0)


@pytest.mark.timeout(120)
@pytest.mark.parametrize("seed", range(3))
def test_small_fleets_are_planned_exactly_flyable_and_apart(seed):
    problem = two_mother_problem(seed)
    plan = plan_fleet(problem)
    assert plan.solver.method == "exact"
    assert plan.recovered_count > 0 and all(m.recovered_count for m in plan.mothers)
    assert plan.solver.upper_bound >= plan.objective
    if plan.separation_ok:
        assert plan.solver.status is SolverStatus.OPTIMAL and plan.solver.gap == 0.0
    assert_fleet_plan_is_flyable(problem, plan)
    assert_separation_by_brute_force(problem, plan)
    assert plan.route_warnings == ()


@pytest.mark.timeout(120)
def test_above_the_exact_limit_the_search_plans_with_its_gap():
    problem = two_mother_problem(5, uav_count=12, exact_max_uavs=4)
    plan = plan_fleet(problem)
    assert plan.solver.method in ("ls", "ils")
    assert plan.solver.upper_bound >= plan.objective and plan.solver.gap is not None
    assert_fleet_plan_is_flyable(problem, plan)
    assert_separation_by_brute_force(problem, plan)
    again = plan_fleet(problem)
    assert [m.sequence for m in again.mothers] == [m.sequence for m in plan.mothers]  # same seed, same plan


def test_one_mother_is_plan_recovery_exactly():
    single = table4_problem(10)
    plan = plan_recovery(single)
    fleet = plan_fleet(FleetProblem.of_single(single, system_id=5))
    assert (fleet.objective, fleet.recovered_count, fleet.completion_time_s) == (
        plan.objective,
        plan.recovered_count,
        plan.completion_time_s,
    )
    assert fleet.mothers[0].sequence == plan.sequence and fleet.mothers[0].system_id == 5
    assert dataclasses.replace(fleet.solver, runtime_s=0.0) == dataclasses.replace(plan.solver, runtime_s=0.0)
    assert (fleet.min_separation_m, fleet.min_separation_pair, fleet.separation_ok) == (
        plan.min_separation_m,
        plan.min_separation_pair,
        plan.separation_ok,
    )
    for fleet_uav, uav in zip(fleet.uavs, plan.uavs, strict=True):
        assert (fleet_uav.uav_id, fleet_uav.path, fleet_uav.recovery_time_s, fleet_uav.windows) == (
            uav.uav_id,
            uav.path,
            uav.recovery_time_s,
            (uav.windows,),
        )
        assert fleet_uav.mother_id == (5 if uav.recovered else None)


def test_crossing_routes_are_warned_about():
    # Two mothers cross at (50 km, 0) at t = 333 s (150 m/s west to east, and south to north).
    east = Mother(1, Path(Pose(0.0, 0.0, 0.0), (Segment.line(100_000.0),)))
    north = Mother(2, Path(Pose(50_000.0, -50_000.0, math.pi / 2), (Segment.line(100_000.0),)))
    uavs = (UavState(1, Pose(30_000.0, 20_000.0, 0.0)),)
    problem = FleetProblem(uavs, (east, north))
    plan = plan_fleet(problem)
    (warning,) = plan.route_warnings
    assert (warning.mother_a, warning.mother_b, warning.mother_a_id, warning.mother_b_id) == (0, 1, 1, 2)
    reference_m, reference_s = pair_grid_closest(mother_flight(problem, 0), mother_flight(problem, 1))
    assert warning.distance_m == pytest.approx(reference_m, abs=1.0) and warning.distance_m < 1.0
    assert warning.time_s == pytest.approx(50_000.0 / 150.0, abs=1.0) and reference_s == pytest.approx(333.3, abs=1.0)
    assert "routes of mothers 1 and 2 come within" in plan.solver.note


def test_a_uav_is_kept_off_another_mothers_approach():
    # One UAV recovered by mother A; mother B flies through the middle of its default path at that moment. The
    # rendezvous planner must see the conflict (B is not the mother it joins) and pick another variant.
    params = RecoveryParameters()
    uav = UavState(7, Pose(0.0, 0.0, 0.0))
    route_a = Path(Pose(-60_000.0, 30_000.0, 0.0), (Segment.line(250_000.0),))
    problem = RecoveryProblem((uav,), route_a, params)
    windows = compute_windows(problem)
    samples = windows.samples
    first, last = windows.table.runs(0)
    recovery = np.array([(int(first[0]) + int(last[0])) // 2])
    alone = RendezvousPlanner(problem, samples).plan(recovery)
    path, t_s = alone.paths[0].path, float(samples.times_s[recovery[0]])
    half_s = t_s / 2
    crossing = path.sample([params.uav_speed_m_s * half_s])
    # Mother B heads north through that point, there at half the flight.
    speed_b = 150.0
    start_b = Pose(float(crossing.east_m[0]), float(crossing.north_m[0]) - speed_b * half_s, math.pi / 2)
    route_b = Path(start_b, (Segment.line(speed_b * t_s * 2),))
    flights = [
        Flight(1, route_a, params.mother_speed_m_s, route_a.length_m / params.mother_speed_m_s),
        Flight(2, route_b, speed_b, route_b.length_m / speed_b),
    ]
    owner = np.zeros(len(samples), dtype=np.int64)  # every sample is mother A's
    planner = RendezvousPlanner(problem, samples, flights, owner)
    first = planner.plan(recovery, report=False)
    planned = planner.plan(recovery)
    assert planned.separation.is_safe and not planned.fixed_conflicts
    chosen = planned.paths[0].path
    assert chosen != path  # another variant
    flight = Flight(7, chosen, params.uav_speed_m_s, t_s)
    assert pair_grid_closest(flight, flights[1])[0] >= params.safe_separation_m
    assert pair_grid_closest(flight, flights[0])[0] < 1.0  # it joins mother A: exempt
    # The default path, checked against B alone, is the conflict the planner avoided.
    default = Flight(7, path, params.uav_speed_m_s, t_s)
    assert pair_grid_closest(default, flights[1])[0] < params.safe_separation_m
    assert first.separation.is_safe


def test_a_uav_out_of_reach_of_every_mother_says_so():
    problem = FleetProblem(
        (UavState(1, Pose(20_000.0, 10_000.0, 0.0)), UavState(2, Pose(-900_000.0, 0.0, math.pi))),
        (SOUTH, NORTH),
    )
    plan = plan_fleet(problem)
    far = plan.uav(2)
    assert not far.recovered and far.mother_index is None
    assert "cannot reach any mother's route" in far.reason and "mother 22" in far.reason


def test_refusals_name_what_to_do():
    with pytest.raises(ProblemError, match="for one mother") as raised:
        plan_fleet(two_mother_problem(0, uav_count=3, method="ga"))
    assert raised.value.field == "solver.method"
    with pytest.raises(FleetExactLimitError, match="2 mothers is limited to 15 UAVs"):
        plan_fleet(two_mother_problem(0, uav_count=16, method="exact"))


@pytest.mark.timeout(120)
def test_two_mothers_pay_off_on_a_synthetic_swarm():
    from gcs.scenario_io import to_problem
    from gcs.synthetic import SyntheticSwarm, synthetic_scenario
    from planner.route import route_ahead

    single = to_problem(synthetic_scenario(SyntheticSwarm(60, seed=0)))
    route = single.mother_route
    mothers = (Mother(1, route), Mother(2, route_ahead(route, 0.35 * route.length_m)))
    fleet = FleetProblem(single.uavs, mothers, single.parameters, single.solver, single.limits)
    together = plan_fleet(fleet)
    alone = [plan_recovery(fleet.mother_problem(m)) for m in range(2)]
    best_alone = max(alone, key=lambda p: (p.recovered_count, -p.completion_time_s))
    assert together.separation_ok
    assert together.recovered_count > best_alone.recovered_count or (
        together.recovered_count == best_alone.recovered_count
        and together.completion_time_s < best_alone.completion_time_s
    )


@pytest.mark.timeout(120)
def test_a_plan_that_cannot_keep_the_separation_says_so():
    # Two UAVs 100 m apart at the epoch: whatever the plan, they start inside the safe separation.
    uavs = (UavState(1, Pose(20_000.0, 10_000.0, 0.0)), UavState(2, Pose(20_100.0, 10_000.0, 0.0)))
    plan = plan_fleet(FleetProblem(uavs, (SOUTH, NORTH), solver=SolverSettings(time_limit_s=1.0)))
    assert not plan.separation_ok and plan.solver.status is SolverStatus.FEASIBLE
    assert "no candidate schedule keeps the safe separation" in plan.solver.note
    assert "UAVs 1 and 2 within 100 m at t = 0 s" in plan.solver.note
    assert plan.min_separation_m == pytest.approx(100.0, abs=1e-6)
