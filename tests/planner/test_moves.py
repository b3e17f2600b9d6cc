"""Moves against explicit neighbours: the incremental walk must give BatchEvaluator's J for every one."""

import itertools

import numpy as np
import pytest

from planner.moves import (
    Moves,
    OrderWalk,
    block_moves,
    insertion_moves,
    reversal_moves,
    swap_moves,
)
from planner.schedule import BatchEvaluator, ScheduleRules
from tests.planner.tables import late_window_table, random_table, realistic_table


def neighbours(moves: Moves, sequence: np.ndarray) -> np.ndarray:
    return np.array([moves.apply(sequence, m) for m in range(len(moves))])


def all_moves(n: int, max_distance=None) -> Moves:
    return Moves.concatenate(
        [
            swap_moves(n, max_distance),
            insertion_moves(n, max_distance),
            block_moves(n, (2, 3), max_distance),
            reversal_moves(n, max_distance),
        ]
    )


@pytest.mark.parametrize("n", [1, 2, 3, 4, 6, 9])
def test_neighbourhoods_are_what_their_names_say(n):
    sequence = np.arange(n)
    swaps = {tuple(row) for row in neighbours(swap_moves(n), sequence)} if n > 1 else set()
    expected_swaps = set()
    for a, b in itertools.combinations(range(n), 2):
        row = list(range(n))
        row[a], row[b] = row[b], row[a]
        expected_swaps.add(tuple(row))
    assert swaps == expected_swaps and len(swap_moves(n)) == len(expected_swaps)
    expected_insertions = set()
    for source, target in itertools.permutations(range(n), 2):
        rest = [u for u in range(n) if u != source]
        expected_insertions.add(tuple(rest[:target] + [source] + rest[target:]))
    insertions = {tuple(row) for row in neighbours(insertion_moves(n), sequence)}
    assert (
        insertions
        | {
            s
            for s in expected_swaps
            if sum(a != b for a, b in zip(s, range(n), strict=True)) == 2
            and max(abs(a - b) for a, b in zip(s, range(n), strict=True)) == 1
        }
        == expected_insertions
    )
    for row in neighbours(all_moves(n), sequence):
        assert sorted(row) == list(range(n)) and tuple(row) != tuple(range(n))
    reversals = {tuple(row) for row in neighbours(reversal_moves(n), sequence)}
    expected_reversals = {
        tuple(list(range(a)) + list(range(b, a - 1, -1)) + list(range(b + 1, n)))
        for a in range(n)
        for b in range(a + 2, n)
    }
    assert reversals == expected_reversals
    blocks = neighbours(block_moves(n, (2,)), sequence)
    for row in blocks:  # a block of two kept together, moved two or more places
        moved = [u for p, u in enumerate(row) if u != p]
        assert len(moved) >= 3


def test_max_distance_limits_the_range_width():
    moves = all_moves(40, max_distance=5)
    assert np.all(moves.last - moves.first <= 5) and len(moves) > 0


@pytest.mark.parametrize("seed", range(24))
def test_incremental_objectives_equal_a_full_evaluation_of_every_neighbour(seed):
    rng = np.random.default_rng(seed)
    kind = seed % 3
    table = (
        random_table(rng, int(rng.integers(2, 14)))
        if kind == 0
        else late_window_table(rng, int(rng.integers(2, 12)))
        if kind == 1
        else realistic_table(rng, int(rng.integers(5, 25)), sample_count=1500)
    )
    tau = float(rng.choice([2.0, 7.3, 60.0]))
    evaluator = BatchEvaluator(ScheduleRules(table, tau))
    sequence = rng.permutation(table.uav_count)
    moves = all_moves(table.uav_count, None if seed % 2 else 4)
    walk = OrderWalk(evaluator, sequence)
    assert walk.objective == evaluator.objectives(sequence[None, :])[0]
    if len(moves):
        assert np.array_equal(walk.evaluate(moves), evaluator.objectives(neighbours(moves, sequence)))
