"""Order repair of separation conflicts the path variants cannot remove, checked by brute force."""

import dataclasses
import math

import numpy as np
import pytest

from gcs.scenario_io import to_problem
from gcs.synthetic import SyntheticSwarm, synthetic_scenario
from planner import rendezvous
from planner.deconflict import repair
from planner.order_search import search_order
from planner.path import Path, Pose, Segment
from planner.problem import RecoveryProblem, UavState
from planner.rendezvous import RendezvousPlanner
from planner.result import SolverStatus
from planner.schedule import ScheduleRules
from planner.solve import plan_recovery
from planner.windows import compute_windows
from tests.planner.test_rendezvous import brute_force_min_separation
from tests.planner.test_solve import assert_plan_is_flyable

# With all its path variants, the rendezvous planner separates every synthetic swarm scanned (80 of 40-200
# UAVs), so the repair is tested with the default variant alone: these swarms' best orders then have conflicts
# (1 to 6) that only the order can remove.
UNSAFE_WITH_ONE_VARIANT = [(30, 2), (40, 3), (60, 2)]


@pytest.fixture
def one_variant(monkeypatch):
    monkeypatch.setattr(rendezvous, "VARIANTS", rendezvous.VARIANTS[:1])


@pytest.mark.parametrize(("uav_count", "seed"), UNSAFE_WITH_ONE_VARIANT)
def test_repair_separates_the_swarm_by_changing_the_order_near_the_conflict(uav_count, seed, one_variant):
    problem = to_problem(synthetic_scenario(SyntheticSwarm(uav_count, seed)))
    windows = compute_windows(problem)
    best = search_order(ScheduleRules(windows.table, 60.0, 0.5, 0.5), seed=0, time_limit_s=30.0).best
    rendezvous = RendezvousPlanner(problem, windows.samples)
    paths = rendezvous.plan(best.recovery_sample_index)
    assert not paths.separation.is_safe  # the case this test is about
    assert brute_force_min_separation(problem, best, paths.paths) < problem.parameters.safe_separation_m
    repaired = repair(ScheduleRules(windows.table, 60.0, 0.5, 0.5), best, paths, rendezvous, deadline=math.inf)
    assert repaired.paths.separation.is_safe and repaired.moves >= 1
    assert repaired.outcome == ScheduleRules(windows.table, 60.0).evaluate(repaired.outcome.sequence)
    # With the mother busy, exchanging neighbours in the order costs nothing.
    assert repaired.outcome.objective == best.objective
    safe_m = problem.parameters.safe_separation_m
    assert brute_force_min_separation(problem, repaired.outcome, repaired.paths.paths) >= safe_m - 1.0


def test_the_whole_plan_is_safe_and_still_proven_optimal(one_variant):
    problem = to_problem(synthetic_scenario(SyntheticSwarm(*UNSAFE_WITH_ONE_VARIANT[0])))
    plan = plan_recovery(problem)
    assert plan.separation_ok and plan.solver.status is SolverStatus.OPTIMAL and plan.solver.gap == 0.0
    assert "change(s) to the order" in plan.solver.note
    assert_plan_is_flyable(problem, plan)


def test_a_repair_that_cannot_help_returns_the_schedule_it_was_given():
    # Two UAVs that start 300 m apart: nothing later can undo the first moments.
    route = Path(Pose(0.0, 0.0, math.pi / 2), (Segment.line(400_000.0),))
    uavs = (
        UavState(1, Pose(30_000.0, 40_000.0, math.pi)),
        UavState(2, Pose(30_000.0, 40_300.0, math.pi)),
        UavState(3, Pose(-40_000.0, 90_000.0, 0.0)),
    )
    problem = RecoveryProblem(uavs, route)
    windows = compute_windows(problem)
    best = search_order(ScheduleRules(windows.table, 60.0, 0.5, 0.5), seed=0, time_limit_s=30.0).best
    rendezvous = RendezvousPlanner(problem, windows.samples)
    paths = rendezvous.plan(best.recovery_sample_index)
    repaired = repair(ScheduleRules(windows.table, 60.0, 0.5, 0.5), best, paths, rendezvous, deadline=math.inf)
    assert repaired.moves == 0 and repaired.outcome is best and not repaired.paths.separation.is_safe
    plan = plan_recovery(dataclasses.replace(problem))
    assert not plan.separation_ok
    assert "already closer than 500 m at the epoch" in plan.solver.note and "1 and 2 (300 m)" in plan.solver.note


def test_a_spent_deadline_changes_nothing(one_variant):
    problem = to_problem(synthetic_scenario(SyntheticSwarm(*UNSAFE_WITH_ONE_VARIANT[1])))
    windows = compute_windows(problem)
    best = search_order(ScheduleRules(windows.table, 60.0, 0.5, 0.5), seed=0, time_limit_s=30.0).best
    rendezvous = RendezvousPlanner(problem, windows.samples)
    paths = rendezvous.plan(best.recovery_sample_index)
    repaired = repair(ScheduleRules(windows.table, 60.0, 0.5, 0.5), best, paths, rendezvous, deadline=0.0)
    assert repaired.trials == 0 and repaired.outcome is best
    assert np.array_equal(repaired.outcome.recovery_sample_index, best.recovery_sample_index)
