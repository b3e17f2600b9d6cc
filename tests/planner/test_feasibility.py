"""The run-length feasibility table against the dense boolean table it replaces."""

import numpy as np
import pytest

from planner import schedule
from planner.feasibility import FeasibilityTable, runs_of_mask
from planner.schedule import BatchEvaluator, ScheduleRules
from tests.planner.tables import random_table, realistic_table


def dense_next_feasible(mask: np.ndarray) -> np.ndarray:
    """(N, K+1) first feasible sample at or after each k, by a plain right-to-left scan."""
    uav_count, sample_count = mask.shape
    table = np.full((uav_count, sample_count + 1), sample_count)
    for k in range(sample_count - 1, -1, -1):
        table[:, k] = np.where(mask[:, k], k, table[:, k + 1])
    return table


@pytest.mark.parametrize("seed", range(30))
def test_runs_round_trip_and_lookups_equal_a_dense_scan(seed):
    rng = np.random.default_rng(seed)
    mask = rng.random((int(rng.integers(1, 12)), int(rng.integers(1, 90)))) < rng.uniform(0.05, 0.9)
    mask[rng.integers(mask.shape[0])] = False  # a UAV with no window at all
    table = FeasibilityTable.from_mask(np.arange(mask.shape[1]) * 0.7, mask)
    assert np.array_equal(table.dense_mask(), mask)
    expected = dense_next_feasible(mask)
    uavs, samples = np.meshgrid(np.arange(mask.shape[0]), np.arange(mask.shape[1] + 1), indexing="ij")
    assert np.array_equal(table.next_feasible(uavs, samples), expected)
    assert np.array_equal(table.has_window, mask.any(axis=1))
    last = np.where(mask.any(axis=1), mask.shape[1] - 1 - np.argmax(mask[:, ::-1], axis=1), -1)
    assert np.array_equal(table.last_feasible_index, last)
    picked = rng.permutation(mask.shape[0])[: max(1, mask.shape[0] // 2)]
    assert np.array_equal(table.rows(picked).dense_mask(), mask[picked])


def test_runs_of_mask_finds_runs_touching_both_ends():
    counts, first, last = runs_of_mask(np.array([[1, 1, 0, 1], [0, 0, 0, 0], [0, 1, 1, 1]], dtype=bool))
    assert counts.tolist() == [2, 0, 1]
    assert first.tolist() == [0, 3, 1]
    assert last.tolist() == [1, 3, 3]


@pytest.mark.parametrize(
    ("first", "last", "offsets", "message"),
    [
        ([0, 2], [1, 3], [0, 2], "not touching"),  # runs 0-1 and 2-3 touch: they are one run
        ([4, 0], [5, 1], [0, 2], "time order"),
        ([0], [9], [0, 1], "within"),  # past the 8 samples
        ([0], [1], [0, 2], "rise from 0"),
    ],
)
def test_malformed_runs_are_refused(first, last, offsets, message):
    with pytest.raises(ValueError, match=message):
        FeasibilityTable(np.arange(8.0), np.array(first), np.array(last), np.array(offsets))


@pytest.mark.parametrize("seed", range(6))
def test_the_batch_evaluator_searching_runs_equals_its_flat_table(seed, monkeypatch):
    rng = np.random.default_rng(seed)
    table = realistic_table(rng, 25, 2500) if seed % 2 else random_table(rng, 12)
    population = rng.permuted(np.tile(np.arange(table.uav_count), (64, 1)), axis=1)
    tau = 60.0 if seed % 2 else 2.1
    flat = BatchEvaluator(ScheduleRules(table, tau)).evaluate(population)
    monkeypatch.setattr(schedule, "DENSE_TRANSITION_CELLS", 0)
    searched_evaluator = BatchEvaluator(ScheduleRules(table, tau))
    searched = searched_evaluator.evaluate(population)
    assert np.array_equal(flat.objective, searched.objective)
    assert np.array_equal(flat.recovered_at_step, searched.recovered_at_step)
    assert np.array_equal(searched_evaluator.objectives(population), searched.objective)
    scalar = [ScheduleRules(table, tau).evaluate(row).objective for row in population]
    assert np.array_equal(np.array(scalar), searched.objective)
