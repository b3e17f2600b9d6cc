"""The default order search above the exact limit: never worse than the plain swap climb, honest about proofs."""

from __future__ import annotations

import numpy as np
import pytest

from planner.bounds import closing_upper_bound
from planner.exact import solve_exact
from planner.local_search import earliest_window_order, swap_hill_climb
from planner.order_search import search_order
from planner.result import SolverStatus
from planner.schedule import ScheduleRules
from tests.planner.tables import late_window_table, random_table, realistic_table
from tests.planner.test_sample_arithmetic import brute_force_best, random_clock_table


def test_never_worse_than_the_swap_climb_and_optimal_when_it_says_so_on_real_clocks():
    rng = np.random.default_rng(808)
    below_optimum = 0
    for _ in range(210):
        table, mask, exact_times_s, tau, tau_s = random_clock_table(rng)
        found = search_order(ScheduleRules(table, tau_s, 0.5, 0.5), seed=0, time_limit_s=30.0)
        climb = swap_hill_climb(ScheduleRules(table, tau_s), earliest_window_order(table))
        best = float(brute_force_best(mask, exact_times_s, tau))
        assert found.best.objective >= climb.objective
        assert found.best.objective <= best + 1e-12
        assert found.upper_bound >= best - 1e-12
        if found.status is SolverStatus.OPTIMAL:
            assert found.best.objective == pytest.approx(best, rel=1e-12)
        below_optimum += found.best.objective < best - 1e-12
    assert below_optimum == 0


@pytest.mark.parametrize("seed", range(9))
def test_larger_swarms_never_worse_than_the_swap_climb_and_reproducible(seed):
    rng = np.random.default_rng(500 + seed)
    kind = seed % 3
    n = int(rng.integers(22, 45))
    table = (
        random_table(rng, n, sample_count=300)
        if kind == 0
        else late_window_table(rng, n, 200)
        if kind == 1
        else realistic_table(rng, n, 4000)
    )
    tau = 60.0 if kind == 2 else 4.0
    found = search_order(ScheduleRules(table, tau, 0.5, 0.5), seed=3, time_limit_s=60.0)
    again = search_order(ScheduleRules(table, tau, 0.5, 0.5), seed=3, time_limit_s=60.0)
    climb = swap_hill_climb(ScheduleRules(table, tau), earliest_window_order(table))
    assert found.best.objective >= climb.objective
    assert [c.recovered_order for c in found.candidates] == [c.recovered_order for c in again.candidates]
    assert not found.time_limited
    bound = closing_upper_bound(ScheduleRules(table, tau))
    assert found.upper_bound == max(bound, found.best.objective)
    assert (found.status is SolverStatus.OPTIMAL) == (found.best.objective >= bound - 1e-12)
    objectives = [c.objective for c in found.candidates]
    assert objectives == sorted(objectives, reverse=True)
    assert len({c.recovered_order for c in found.candidates}) == len(found.candidates)
    for candidate in found.candidates[:5]:
        assert candidate == ScheduleRules(table, tau).evaluate(candidate.sequence)


def test_it_matches_the_exact_optimum_on_twenty_uav_realistic_tables():
    for seed in range(6):
        table = realistic_table(np.random.default_rng(70 + seed), 20, sample_count=2500)
        found = search_order(ScheduleRules(table, 60.0, 0.5, 0.5), seed=0, time_limit_s=60.0)
        assert found.best.objective == solve_exact(ScheduleRules(table, 60.0)).objective


def test_a_time_limit_returns_the_best_so_far_and_says_so():
    table = late_window_table(np.random.default_rng(11), 60, sample_count=300)
    found = search_order(ScheduleRules(table, 4.0, 0.5, 0.5), seed=0, time_limit_s=1e-6)
    assert found.time_limited and found.status is SolverStatus.FEASIBLE
    assert found.candidates and found.best == ScheduleRules(table, 4.0).evaluate(found.best.sequence)


def test_a_safety_check_keeps_every_candidate_safe():
    table = realistic_table(np.random.default_rng(5), 25, sample_count=3000)
    plain = search_order(ScheduleRules(table, 60.0, 0.5, 0.5), seed=0, time_limit_s=60.0)
    banned = plain.best.recovered_order[0]

    def is_safe(sequence) -> bool:
        return ScheduleRules(table, 60.0).evaluate(sequence).recovered_order[0] != banned

    constrained = search_order(ScheduleRules(table, 60.0), seed=0, time_limit_s=60.0, is_sequence_safe=is_safe)
    assert all(is_safe(np.array(c.sequence)) for c in constrained.candidates)
    assert constrained.best.objective <= plain.best.objective
