"""The search for several mothers: its answers are real schedules, never better than the exact optimum nor the
bound, never worse than its start, the same for the same seed, and usually the optimum on small swarms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.feasibility import FeasibilityTable
from planner.fleet_bounds import fleet_upper_bound
from planner.fleet_exact import solve_fleet_exact
from planner.fleet_schedule import FleetRules
from planner.fleet_search import _FleetSearch, search_fleet
from planner.result import SolverStatus
from planner.schedule import ScheduleRules
from tests.planner.tables import realistic_table
from tests.planner.test_fleet_exact import random_case


def assert_is_a_real_schedule(rules: FleetRules, outcome) -> None:
    again = rules.evaluate([m.sequence for m in outcome.mothers])
    assert again == outcome and outcome.admissible


@pytest.mark.timeout(120)
def test_on_small_swarms_it_is_never_above_the_optimum_and_usually_reaches_it():
    reached = total = 0
    for seed in range(60):
        for mother_count in (2, 3):
            rules, _, _ = random_case(seed, mother_count)
            optimum = solve_fleet_exact(rules).objective
            result = search_fleet(rules, seed=0, time_limit_s=5.0)
            assert_is_a_real_schedule(rules, result.best)
            assert result.best.objective <= optimum + 1e-12
            assert result.upper_bound >= optimum - 1e-12
            if result.status is SolverStatus.OPTIMAL:
                assert result.best.objective == pytest.approx(optimum, abs=1e-12)
            reached += result.best.objective >= optimum - 1e-12
            total += 1
    assert reached >= 0.95 * total  # 118 of 120 when written


def realistic_fleet(seed: int, uav_count: int, mother_count: int) -> FleetRules:
    rng = np.random.default_rng(seed)
    return FleetRules(
        tuple(ScheduleRules(realistic_table(rng, uav_count), 60.0 + 10.0 * m) for m in range(mother_count))
    )


@pytest.mark.timeout(120)
@pytest.mark.parametrize(("seed", "uav_count", "mother_count"), [(0, 40, 2), (1, 60, 3), (2, 80, 2)])
def test_on_realistic_tables_it_improves_on_its_start_within_the_bound(seed, uav_count, mother_count):
    rules = realistic_fleet(seed, uav_count, mother_count)
    search = _FleetSearch(rules, math.inf, math.inf)
    start = search.list_schedule()
    assert search.is_clean(start)
    result = search_fleet(rules, seed=0, time_limit_s=5.0)
    assert_is_a_real_schedule(rules, result.best)
    assert result.best.objective >= start.objective - 1e-12
    bound = fleet_upper_bound(rules)
    assert result.best.objective <= bound + 1e-12 and result.upper_bound == max(bound, result.best.objective)
    # Candidates are distinct real schedules, best first.
    keys = [c.key for c in result.candidates]
    assert len(set(keys)) == len(keys)
    assert all(a.objective >= b.objective for a, b in zip(result.candidates, result.candidates[1:], strict=False))
    for candidate in result.candidates[:5]:
        assert_is_a_real_schedule(rules, candidate)


def test_same_seed_same_answer():
    rules = realistic_fleet(3, 50, 3)
    first = search_fleet(rules, seed=4, time_limit_s=30.0)
    again = search_fleet(rules, seed=4, time_limit_s=30.0)
    assert not first.time_limited and first.best == again.best


@pytest.mark.timeout(60)
def test_the_time_limit_stops_it_with_a_real_schedule():
    rules = realistic_fleet(5, 300, 3)
    result = search_fleet(rules, seed=0, time_limit_s=0.05)
    assert_is_a_real_schedule(rules, result.best)
    assert result.runtime_s < 10.0
    if result.status is not SolverStatus.OPTIMAL:
        assert result.time_limited


def test_balances_the_work_between_mothers():
    # Six UAVs, open windows on both routes: three each, back to back, is the optimum (t_N = 3 tau).
    table = FeasibilityTable.from_mask(np.arange(400.0), np.ones((6, 400), dtype=bool))
    result = search_fleet(FleetRules((ScheduleRules(table, 20.0), ScheduleRules(table, 20.0))), 0, 5.0)
    assert result.status is SolverStatus.OPTIMAL
    assert [m.recovered_count for m in result.best.mothers] == [3, 3] and result.best.completion_time_s == 60.0
