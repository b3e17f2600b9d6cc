"""Eq. 7 / Eq. 10: the scalar reference against hand-worked answers, the batch evaluator against it."""

from __future__ import annotations

import numpy as np
import pytest

from planner.errors import PlannerError
from planner.feasibility import FeasibilityTable
from planner.schedule import BatchEvaluator, ScheduleRules, SequenceError, objective_value
from tests.planner.tables import WORKED_TAU_S, random_table, realistic_table, worked_table

# ---- the scalar reference ------------------------------------------------------------------------------


def test_worked_example_forced_greedy_skips_a_uav_whose_window_has_passed():
    # 0 at 10 s (t=25); 1: first >= 25 is 60 s (t=75); 2: needs >= 75, only 30 s: skipped, t stays 75.
    outcome = ScheduleRules(worked_table(), WORKED_TAU_S).evaluate((0, 1, 2))
    assert outcome.recovered.tolist() == [True, True, False]
    assert outcome.recovery_sample_index.tolist() == [1, 6, -1]
    assert outcome.recovery_time_s[:2].tolist() == [10.0, 60.0] and np.isnan(outcome.recovery_time_s[2])
    assert outcome.recovered_count == 2
    assert outcome.completion_time_s == 75.0
    assert outcome.objective == pytest.approx(0.5 * 2 / 3 + 0.5 * 15 * 2 / 75)
    assert outcome.recovered_order == (0, 1)


def test_worked_example_best_order_uses_the_second_region_of_a_window():
    # 0 at 10 (t=25), 2 at 30 (t=45), 1 in its second region at 60 (t=75): all three.
    outcome = ScheduleRules(worked_table(), WORKED_TAU_S).evaluate((0, 2, 1))
    assert outcome.recovered_count == 3
    assert outcome.recovery_time_s.tolist() == [10.0, 60.0, 30.0]
    assert outcome.completion_time_s == 75.0
    assert outcome.objective == pytest.approx(0.5 + 0.5 * 15 * 3 / 75)


def test_worked_example_service_time_pushes_the_next_recovery():
    # 1 at 0 s (t=15), then 0 cannot take 10 s and takes 20 s (t=35), then 2 (30 s < 35) is skipped.
    outcome = ScheduleRules(worked_table(), WORKED_TAU_S).evaluate((1, 0, 2))
    assert outcome.recovery_time_s[:2].tolist() == [20.0, 0.0]
    assert outcome.completion_time_s == 35.0
    assert outcome.objective == pytest.approx(0.5 * 2 / 3 + 0.5 * 15 * 2 / 35)


def test_recovery_exactly_at_previous_completion_is_allowed():
    # UAV 1 feasible exactly at 0 + tau: ">= t_(s-1)" admits it.
    feasible = np.array([[True, False, False], [False, True, False]])
    outcome = ScheduleRules(FeasibilityTable.from_mask([0.0, 15.0, 30.0], feasible), 15.0).evaluate((0, 1))
    assert outcome.recovery_time_s.tolist() == [0.0, 15.0]


def test_samples_before_the_epoch_are_never_used():
    feasible = np.array([[True, False, True]])
    outcome = ScheduleRules(FeasibilityTable.from_mask([-5.0, 0.0, 5.0], feasible), 1.0).evaluate((0,))
    assert outcome.recovery_time_s.tolist() == [5.0]


def test_nobody_recovered_gives_zero_objective_and_zero_completion():
    outcome = ScheduleRules(FeasibilityTable.from_mask([0.0, 1.0], np.zeros((2, 2), bool)), 60.0).evaluate((1, 0))
    assert outcome.recovered_count == 0
    assert outcome.completion_time_s == 0.0
    assert outcome.objective == 0.0


def test_objective_weights_follow_eq_10():
    assert objective_value(3, 300.0, 4, 60.0, 1.0, 0.0) == pytest.approx(0.75)
    assert objective_value(3, 300.0, 4, 60.0, 0.0, 1.0) == pytest.approx(60.0 * 3 / 300.0)
    assert objective_value(0, 0.0, 4, 60.0, 0.5, 0.5) == 0.0


@pytest.mark.parametrize("sequence", [(0, 1), (0, 1, 1), (0, 1, 3), (0.0, 1.0, 2.0), [[0, 1, 2]]])
def test_a_sequence_must_be_a_permutation(sequence):
    with pytest.raises(SequenceError):
        ScheduleRules(worked_table(), WORKED_TAU_S).evaluate(sequence)


@pytest.mark.parametrize("service_time_s", [0.0, -1.0, float("nan")])
def test_service_time_must_be_positive(service_time_s):
    with pytest.raises(SequenceError) as error:
        ScheduleRules(worked_table(), service_time_s).evaluate((0, 1, 2))
    assert isinstance(error.value, PlannerError)


# ---- batch == scalar -----------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(8))
def test_batch_agrees_exactly_with_scalar_on_random_tables(seed):
    rng = np.random.default_rng(seed)
    uav_count = int(rng.integers(1, 12))
    table = random_table(
        rng,
        uav_count,
        sample_count=int(rng.integers(1, 200)),
        spacing_s=float(rng.choice([0.7, 1.0 / 3.0, 2.5])),
        start_s=float(rng.choice([0.0, -3.1, 4.2])),
    )
    tau = float(rng.choice([0.9, 7.3, 12.5, 60.0]))
    alpha = float(rng.choice([0.5, 0.2, 1.0]))
    evaluator = BatchEvaluator(ScheduleRules(table, tau, alpha, 1.0 - alpha))
    population = np.array([rng.permutation(uav_count) for _ in range(64)])
    batch = evaluator.evaluate(population)
    objectives = evaluator.objectives(population)
    for row, sequence in enumerate(population):
        scalar = ScheduleRules(table, tau, alpha, 1.0 - alpha).evaluate(sequence)
        assert objectives[row] == scalar.objective  # bit for bit
        assert batch.objective[row] == scalar.objective
        assert batch.recovered_count[row] == scalar.recovered_count
        assert batch.completion_time_s[row] == scalar.completion_time_s
        assert batch.recovered_at_step[row].tolist() == scalar.recovered[sequence].tolist()


def test_batch_agrees_with_scalar_on_a_realistic_table():
    rng = np.random.default_rng(42)
    table = realistic_table(rng, 30)
    evaluator = BatchEvaluator(ScheduleRules(table, 60.0))
    population = np.array([rng.permutation(30) for _ in range(50)])
    expected = [ScheduleRules(table, 60.0).evaluate(row).objective for row in population]
    assert evaluator.objectives(population).tolist() == expected


def test_batch_handles_a_table_with_no_samples():
    evaluator = BatchEvaluator(ScheduleRules(FeasibilityTable.from_mask(np.empty(0), np.zeros((3, 0), bool)), 60.0))
    assert evaluator.objectives(np.array([[0, 1, 2], [2, 1, 0]])).tolist() == [0.0, 0.0]


def test_batch_rejects_a_population_of_the_wrong_shape_or_range():
    evaluator = BatchEvaluator(ScheduleRules(worked_table(), WORKED_TAU_S))
    with pytest.raises(SequenceError):
        evaluator.objectives(np.array([0, 1, 2]))
    with pytest.raises(SequenceError):
        evaluator.objectives(np.array([[0, 1, 3]]))
