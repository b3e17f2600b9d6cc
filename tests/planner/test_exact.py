"""The subset DP against brute force over every permutation, and its forced-greedy subtlety."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from planner.errors import PlannerError
from planner.exact import ExactSolverLimitError, solve_exact
from planner.feasibility import FeasibilityTable
from planner.result import SolverStatus
from planner.schedule import BatchEvaluator, ScheduleRules
from tests.planner.tables import WORKED_TAU_S, late_window_table, random_table, worked_table


def brute_force_best(table: FeasibilityTable, tau: float, alpha: float, beta: float) -> float:
    permutations = np.array(list(itertools.permutations(range(table.uav_count))))
    return float(BatchEvaluator(ScheduleRules(table, tau, alpha, beta)).objectives(permutations).max())


def assert_matches_brute_force(table: FeasibilityTable, tau: float, alpha: float, beta: float):
    result = solve_exact(ScheduleRules(table, tau, alpha, beta))
    best = brute_force_best(table, tau, alpha, beta)
    assert best <= result.upper_bound  # the bound is a bound
    assert result.objective <= best  # the sequence is a real one
    if result.status == SolverStatus.OPTIMAL:
        assert result.objective == best
    assert result.outcome == ScheduleRules(table, tau, alpha, beta).evaluate(result.sequence)
    return result


def test_worked_example_optimum():
    result = solve_exact(ScheduleRules(worked_table(), WORKED_TAU_S))
    assert result.status == SolverStatus.OPTIMAL
    assert result.sequence == (0, 2, 1)  # worked by hand in test_schedule
    assert result.objective == pytest.approx(0.5 + 0.5 * 15 * 3 / 75)
    assert result.upper_bound == result.objective


def test_a_late_uav_cannot_be_left_out_of_an_early_schedule():
    # A alone finishes at 60 s with J = 0.75, the best DP value of any subset. But B's only sample is at
    # 1000 s >= 60 s, so any sequence that recovers A early also recovers B (Eq. 7 is forced): the subset
    # {A} is not achievable at 60 s. The true optimum recovers both: J = 0.5 + 0.5*60*2/1060.
    times = np.arange(0.0, 1001.0, 10.0)
    feasible = np.zeros((2, times.size), dtype=bool)
    feasible[0, :2] = True  # A: 0-10 s
    feasible[1, -1] = True  # B: 1000 s
    table = FeasibilityTable.from_mask(times, feasible)
    result = assert_matches_brute_force(table, 60.0, 0.5, 0.5)
    assert result.status == SolverStatus.OPTIMAL
    assert result.sequence == (0, 1)
    assert result.objective == pytest.approx(0.5 + 0.5 * 60 * 2 / 1060)
    assert result.upper_bound < 0.75  # the unreachable 0.75 is not claimed


@pytest.mark.parametrize("seed", range(40))
def test_equals_brute_force_on_random_tables(seed):
    rng = np.random.default_rng(seed)
    uav_count = int(rng.integers(1, 8))
    table = random_table(rng, uav_count, sample_count=int(rng.integers(5, 90)), spacing_s=float(rng.choice([0.7, 1.3])))
    alpha = float(rng.choice([0.5, 0.1, 0.0, 1.0]))
    assert_matches_brute_force(table, float(rng.choice([2.0, 7.3, 12.5])), alpha, 1.0 - alpha)


@pytest.mark.parametrize("seed", range(40))
def test_equals_brute_force_on_late_window_tables(seed):
    rng = np.random.default_rng(1000 + seed)
    table = late_window_table(rng, int(rng.integers(2, 8)))
    alpha = float(rng.choice([0.5, 0.1, 0.0]))
    result = assert_matches_brute_force(table, float(rng.choice([3.0, 7.3, 12.5])), alpha, 1.0 - alpha)
    # The bounds of module planner.exact are tight enough to prove every one of these.
    assert result.status in (SolverStatus.OPTIMAL, SolverStatus.INFEASIBLE)


def test_alternatives_are_distinct_achievable_sequences_ranked_best_first():
    rng = np.random.default_rng(7)
    table = random_table(rng, 7, sample_count=100)
    result = solve_exact(ScheduleRules(table, 5.0), alternatives=6)
    assert result.alternatives[0] == result.outcome
    objectives = [alternative.objective for alternative in result.alternatives]
    assert objectives == sorted(objectives, reverse=True)
    recovered_sets = {tuple(alternative.recovered.tolist()) for alternative in result.alternatives}
    assert len(recovered_sets) == len(result.alternatives)  # one per recovered set
    for alternative in result.alternatives:
        assert alternative == ScheduleRules(table, 5.0).evaluate(alternative.sequence)


def test_nobody_feasible_is_infeasible():
    table = FeasibilityTable.from_mask(np.arange(5.0), np.zeros((4, 5), dtype=bool))
    result = solve_exact(ScheduleRules(table, 60.0))
    assert result.status == SolverStatus.INFEASIBLE
    assert result.objective == 0.0 and result.upper_bound == 0.0
    assert sorted(result.sequence) == [0, 1, 2, 3]


def test_too_many_uavs_is_a_typed_error_that_says_why():
    table = FeasibilityTable.from_mask(np.arange(3.0), np.ones((6, 3), dtype=bool))
    with pytest.raises(ExactSolverLimitError) as error:
        solve_exact(ScheduleRules(table, 1.0), max_uavs=5)
    assert isinstance(error.value, PlannerError)
    assert "2^6" in str(error.value) and "GA" in str(error.value)


def test_twenty_uavs_on_a_realistic_table_is_certified():
    from tests.planner.tables import realistic_table

    table = realistic_table(np.random.default_rng(3), 20, sample_count=1500)
    result = solve_exact(ScheduleRules(table, 60.0))
    assert result.status == SolverStatus.OPTIMAL
    assert result.outcome == ScheduleRules(table, 60.0).evaluate(result.sequence)
