"""Starts, descents, the swap climb and iterated local search, checked against plain reimplementations."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from planner.feasibility import FeasibilityTable
from planner.local_search import (
    SearchContext,
    descend,
    earliest_closing_order,
    earliest_window_order,
    iterated_local_search,
    swap_hill_climb,
)
from planner.schedule import ScheduleRules, SequenceError
from tests.planner.tables import late_window_table, random_table, realistic_table


def every_neighbour(sequence: tuple[int, ...]) -> set[tuple[int, ...]]:
    """Every sequence one swap, insertion, block move (2 or 3) or reversal away, written plainly."""
    found = set()
    n = len(sequence)
    for i, j in itertools.product(range(n), repeat=2):
        moved = list(sequence)
        moved.insert(j, moved.pop(i))
        found.add(tuple(moved))
        swapped = list(sequence)
        swapped[i], swapped[j] = swapped[j], swapped[i]
        found.add(tuple(swapped))
        if i < j:
            found.add(tuple(sequence[:i]) + tuple(reversed(sequence[i : j + 1])) + tuple(sequence[j + 1 :]))
    for length in (2, 3):
        for i in range(n - length + 1):
            block, rest = list(sequence[i : i + length]), list(sequence[:i]) + list(sequence[i + length :])
            for j in range(len(rest) + 1):
                found.add(tuple(rest[:j] + block + rest[j:]))
    found.discard(tuple(sequence))
    return found


def literal_swap_climb(table, start, tau) -> tuple[int, ...]:
    """First-improvement pairwise swaps in lexicographic order, one scalar evaluation at a time."""
    current = list(start)
    best = ScheduleRules(table, tau).evaluate(current).objective
    improved = True
    while improved:
        improved = False
        for i in range(len(current)):
            for j in range(i + 1, len(current)):
                trial = current.copy()
                trial[i], trial[j] = trial[j], trial[i]
                value = ScheduleRules(table, tau).evaluate(trial).objective
                if value > best + 1e-12:
                    current, best, improved = trial, value, True
    return tuple(current)


def test_earliest_window_order_sorts_by_first_feasible_time_empty_last():
    feasible = np.zeros((4, 6), dtype=bool)
    feasible[0, 4] = True
    feasible[1, [0, 5]] = True  # sample 0 is before the epoch: first usable is sample 5
    feasible[3, 2:4] = True  # UAV 2 has no window at all
    table = FeasibilityTable.from_mask(np.arange(6.0) - 1.0, feasible)
    assert earliest_window_order(table) == (3, 0, 1, 2)


def test_earliest_closing_order_serves_a_uav_before_its_gap():
    # UAV 0 opens first but is feasible for a long time; UAV 1 opens a sample later and closes soon, then
    # reopens much later. Earliest-window order recovers 0 first and loses 1's first run (it then waits
    # for 1's second run); the list schedule takes 1 while it can.
    feasible = np.zeros((2, 60), dtype=bool)
    feasible[0, 0:60] = True
    feasible[1, 0:5] = True
    feasible[1, 50:60] = True
    table = FeasibilityTable.from_mask(np.arange(60.0), feasible)
    assert earliest_window_order(table) == (0, 1)
    assert earliest_closing_order(ScheduleRules(table, 10.0)) == (1, 0)
    assert ScheduleRules(table, 10.0).evaluate((1, 0)).completion_time_s == 20.0
    assert ScheduleRules(table, 10.0).evaluate((0, 1)).completion_time_s == 60.0


@pytest.mark.parametrize("seed", range(20))
def test_earliest_closing_order_recovers_exactly_the_uavs_it_schedules_in_order(seed):
    rng = np.random.default_rng(seed)
    table = random_table(rng, int(rng.integers(1, 15))) if seed % 2 else late_window_table(rng, 10)
    order = earliest_closing_order(ScheduleRules(table, 2.5))
    assert sorted(order) == list(range(table.uav_count))
    outcome = ScheduleRules(table, 2.5).evaluate(order)
    # The recovered ones form a prefix: the rest were appended after every window had closed.
    assert list(outcome.recovered[list(order)]) == sorted(outcome.recovered[list(order)], reverse=True)


@pytest.mark.parametrize("seed", range(12))
def test_descend_is_never_worse_than_its_start_and_ends_in_a_local_optimum(seed):
    rng = np.random.default_rng(seed)
    table = (
        random_table(rng, int(rng.integers(2, 9)), sample_count=100)
        if seed % 2
        else late_window_table(rng, int(rng.integers(2, 9)))
    )
    start = tuple(int(u) for u in rng.permutation(table.uav_count))
    result = descend(ScheduleRules(table, 4.0), start)
    assert result.objective >= ScheduleRules(table, 4.0).evaluate(start).objective == result.start_objective
    assert result.outcome == ScheduleRules(table, 4.0).evaluate(result.sequence)
    for neighbour in every_neighbour(result.sequence):  # checked with the scalar reference
        assert ScheduleRules(table, 4.0).evaluate(neighbour).objective <= result.objective + 1e-12


def test_descend_rejects_a_start_that_is_not_a_permutation():
    table = random_table(np.random.default_rng(0), 4)
    with pytest.raises(SequenceError):
        descend(ScheduleRules(table, 4.0), (0, 1, 1, 2))


def test_descend_only_moves_to_safe_neighbours():
    rng = np.random.default_rng(3)
    table = random_table(rng, 7, sample_count=100)
    banned = descend(ScheduleRules(table, 4.0), earliest_window_order(table)).outcome.recovered_order[0]
    checked = []

    def is_safe(sequence):  # stand-in separation check: the unconstrained best's first UAV never first
        order = ScheduleRules(table, 4.0).evaluate(sequence).recovered_order
        checked.append(order)
        return not order or order[0] != banned

    for _ in range(10):
        start = tuple(int(u) for u in rng.permutation(7))
        result = descend(ScheduleRules(table, 4.0), start, is_sequence_safe=is_safe)
        if result.moves:
            assert result.is_safe is True
        assert result.is_safe == is_safe(np.array(result.sequence))
    assert any(order and order[0] == banned for order in checked)  # the check did refuse some neighbours


@pytest.mark.parametrize("seed", range(10))
def test_swap_hill_climb_is_the_literal_first_improvement_climb(seed):
    rng = np.random.default_rng(40 + seed)
    table = random_table(rng, int(rng.integers(3, 11))) if seed % 2 else late_window_table(rng, 9)
    start = tuple(int(u) for u in rng.permutation(table.uav_count))
    assert swap_hill_climb(ScheduleRules(table, 3.0), start).sequence == literal_swap_climb(table, start, 3.0)


@pytest.mark.parametrize("seed", range(4))
def test_iterated_local_search_never_loses_and_is_reproducible(seed):
    rng = np.random.default_rng(90 + seed)
    table = late_window_table(rng, 24, sample_count=160) if seed % 2 else realistic_table(rng, 30, 2500)
    tau = 4.0 if seed % 2 else 60.0
    start = descend(ScheduleRules(table, tau), earliest_window_order(table))
    first = iterated_local_search(ScheduleRules(table, tau), start, np.random.default_rng(5), max_stale_rounds=15)
    again = iterated_local_search(ScheduleRules(table, tau), start, np.random.default_rng(5), max_stale_rounds=15)
    assert first.objective >= start.objective
    assert first.sequence == again.sequence
    assert first.outcome == ScheduleRules(table, tau).evaluate(first.sequence)


def test_a_search_context_stops_at_its_bound_and_its_deadline():
    rng = np.random.default_rng(7)
    table = late_window_table(rng, 20, sample_count=150)
    start = tuple(int(u) for u in rng.permutation(20))
    rules = ScheduleRules(table, 4.0)
    at_bound = descend(rules, start, context=SearchContext.build(rules, upper_bound=0.0))
    assert at_bound.moves == 0  # already "proven": nothing to do
    expired = descend(rules, start, context=SearchContext.build(rules, deadline=0.0))
    assert expired.moves == 0 and expired.sequence == start
