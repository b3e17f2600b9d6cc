"""Insertion-and-swap local search, the earliest-window start, and the memetic combination."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from planner.bounds import release_date_upper_bound
from planner.exact import solve_exact
from planner.feasibility import FeasibilityTable
from planner.ga import GaSettings
from planner.local_search import (
    earliest_window_order,
    improve,
    local_search,
    memetic_search,
    neighbourhood_index,
)
from planner.result import SolverStatus
from planner.schedule import SequenceError, evaluate_sequence
from tests.planner.tables import random_table, realistic_table


def one_move_neighbours(sequence: tuple[int, ...]) -> set[tuple[int, ...]]:
    """Every sequence one insertion or one swap away, by the definitions, written plainly."""
    found = set()
    n = len(sequence)
    for i, j in itertools.product(range(n), repeat=2):
        moved = list(sequence)
        moved.insert(j, moved.pop(i))
        found.add(tuple(moved))
        swapped = list(sequence)
        swapped[i], swapped[j] = swapped[j], swapped[i]
        found.add(tuple(swapped))
    found.discard(tuple(sequence))
    return found


@pytest.mark.parametrize("uav_count", [1, 2, 3, 5, 8])
def test_neighbourhood_is_every_insertion_and_swap_once(uav_count):
    index = neighbourhood_index(uav_count)
    start = tuple(int(u) for u in np.random.default_rng(uav_count).permutation(uav_count))
    rows = [tuple(np.array(start)[row].tolist()) for row in index]
    assert len(rows) == len(set(rows))
    assert set(rows) == one_move_neighbours(start)
    # Distinct insertions (n-1)^2, plus swaps n(n-1)/2 less the n-1 adjacent ones counted already.
    assert len(rows) == (uav_count - 1) ** 2 + uav_count * (uav_count - 1) // 2 - max(uav_count - 1, 0)


def test_earliest_window_order_sorts_by_first_feasible_time_empty_last():
    feasible = np.zeros((4, 6), dtype=bool)
    feasible[0, 4] = True
    feasible[1, [0, 5]] = True      # sample 0 is before the epoch: first usable is sample 5
    feasible[3, 2:4] = True         # UAV 2 has no window at all
    table = FeasibilityTable.from_mask(np.arange(6.0) - 1.0, feasible)
    assert earliest_window_order(table) == (3, 0, 1, 2)


@pytest.mark.parametrize("seed", range(10))
def test_local_search_never_worse_than_its_start_and_ends_in_a_local_optimum(seed):
    rng = np.random.default_rng(seed)
    table = random_table(rng, int(rng.integers(2, 9)), sample_count=100)
    start = tuple(int(u) for u in rng.permutation(table.uav_count))
    result = local_search(table, start, 4.0)
    assert result.objective >= evaluate_sequence(table, start, 4.0).objective == result.start_objective
    assert result.outcome == evaluate_sequence(table, result.sequence, 4.0)
    for neighbour in one_move_neighbours(result.sequence):      # checked with the scalar reference
        assert evaluate_sequence(table, neighbour, 4.0).objective <= result.objective


def test_local_search_rejects_a_start_that_is_not_a_permutation():
    table = random_table(np.random.default_rng(0), 4)
    with pytest.raises(SequenceError):
        local_search(table, (0, 1, 1, 2), 4.0)


def test_local_search_only_moves_to_safe_neighbours():
    rng = np.random.default_rng(3)
    table = random_table(rng, 6, sample_count=100)

    def is_safe(sequence):                      # stand-in separation check: UAV 5 never recovered first
        order = evaluate_sequence(table, sequence, 4.0).recovered_order
        return not order or order[0] != 5

    start = tuple(int(u) for u in rng.permutation(6))
    result = local_search(table, start, 4.0, is_sequence_safe=is_safe)
    if result.moves:
        assert result.is_safe is True
    assert result.is_safe == is_safe(np.array(result.sequence))


@pytest.mark.parametrize("seed", range(8))
def test_improve_is_never_worse_than_local_search_from_earliest_window_order(seed):
    rng = np.random.default_rng(50 + seed)
    table = realistic_table(rng, 12, sample_count=800)
    baseline = local_search(table, earliest_window_order(table), 60.0)
    candidates = [tuple(int(u) for u in rng.permutation(12)) for _ in range(3)]
    combined = improve(table, candidates, 60.0)
    assert combined.best.objective >= baseline.objective
    assert combined.runs[0].sequence == baseline.sequence
    assert combined.best.objective == max(run.objective for run in combined.runs)


def test_memetic_search_is_at_least_as_good_as_its_parts_and_bounded_by_the_optimum():
    rng = np.random.default_rng(77)
    table = realistic_table(rng, 14, sample_count=900)
    exact = solve_exact(table, 60.0)
    result = memetic_search(table, 60.0, settings=GaSettings(generations=30, population=30), rng=0)
    baseline = local_search(table, earliest_window_order(table), 60.0)
    assert result.best.objective >= result.ga.best_outcome.objective
    assert result.best.objective >= baseline.objective
    assert result.best.objective <= exact.upper_bound
    assert result.best.outcome == evaluate_sequence(table, result.best.sequence, 60.0)


def test_improve_prefers_a_safe_result_to_a_better_unsafe_one():
    rng = np.random.default_rng(21)
    table = realistic_table(rng, 8, sample_count=600)
    plain = improve(table, [], 60.0)
    unsafe_order = plain.best.outcome.recovered_order

    def is_safe(sequence):                      # the unconstrained best schedule is declared unsafe
        return evaluate_sequence(table, sequence, 60.0).recovered_order != unsafe_order

    constrained = improve(table, [tuple(int(u) for u in rng.permutation(8)) for _ in range(3)], 60.0,
                          is_sequence_safe=is_safe)
    assert any(run.is_safe for run in constrained.runs) and not all(run.is_safe for run in constrained.runs)
    assert constrained.best.is_safe is True
    assert constrained.best.outcome.recovered_order != unsafe_order


def test_memetic_search_proves_optimality_when_it_reaches_the_release_date_bound():
    rng = np.random.default_rng(13)
    times = np.arange(900) * 100.0 / 150.0
    feasible = np.arange(900)[None, :] >= rng.integers(0, 700, size=25)[:, None]    # windows stay open
    table = FeasibilityTable.from_mask(times, feasible)
    result = memetic_search(table, 60.0, settings=GaSettings(generations=50), rng=0)
    assert result.upper_bound == release_date_upper_bound(table, 60.0)
    assert result.status == SolverStatus.OPTIMAL and result.best.objective == result.upper_bound
    assert result.ga is not None and result.ga.generations_run <= 50
    skipped = memetic_search(table, 60.0, rng=0, skip_ga_when_proven=True)
    assert skipped.ga is None and skipped.generations_run == 0
    assert skipped.status == SolverStatus.OPTIMAL and skipped.best.objective == result.best.objective


def test_memetic_search_without_a_proof_reports_feasible():
    rng = np.random.default_rng(77)
    table = realistic_table(rng, 14, sample_count=900)
    result = memetic_search(table, 60.0, settings=GaSettings(generations=5, population=10), rng=0,
                            upper_bound=2.0)                                        # J <= 1: unreachable
    assert result.status == SolverStatus.FEASIBLE and not result.proven_optimal
