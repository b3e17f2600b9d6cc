"""The paper's GA: operators against textbook examples and DEAP, determinism, and optimality on small
swarms certified by the exact solver."""

from __future__ import annotations

import numpy as np
import pytest

from planner.errors import PlannerError
from planner.exact import solve_exact
from planner.feasibility import FeasibilityTable
from planner.ga import (
    DEATH_PENALTY_FITNESS,
    GaSettings,
    GaSettingsError,
    OrderCrossover,
    exchange_mutation,
    order_crossover,
    roulette_select,
    run_ga,
)
from planner.result import SolverStatus
from planner.schedule import ScheduleRules
from tests.planner.tables import random_table, realistic_table

# ---- OX1 -----------------------------------------------------------------------------------------------


def ox1(parent_with_segment, parent_with_order, lo, hi):
    """One child through the vectorised operator, genes given 1-based as in the textbooks."""
    child = order_crossover(
        np.array([parent_with_segment]) - 1, np.array([parent_with_order]) - 1, np.array([lo]), np.array([hi])
    )
    return (child[0] + 1).tolist()


def test_ox1_eiben_smith_worked_example():
    # Eiben & Smith, Introduction to Evolutionary Computing, Fig. 4.10 (OX1): cut after position 3 and
    # after position 7 (segment 4 5 6 7, 0-based 3..6); the rest copied from the other parent starting
    # after the second cut: 1 9 3 8 2 -> child 3 8 2 4 5 6 7 1 9; and the second child symmetrically.
    first, second = [1, 2, 3, 4, 5, 6, 7, 8, 9], [9, 3, 7, 8, 2, 6, 5, 1, 4]
    assert ox1(first, second, 3, 6) == [3, 8, 2, 4, 5, 6, 7, 1, 9]
    assert ox1(second, first, 3, 6) == [3, 4, 7, 8, 2, 6, 5, 9, 1]


def test_ox1_reversed_parents():
    # Segment 4 5 6 7 of 1..9; reading 9..1 from position 7: 2 1 9 8 (7 6 5 4 skipped) 3, placed from
    # position 7 round: positions 7, 8, 0, 1, 2 get 2, 1, 9, 8, 3.
    ascending, descending = list(range(1, 10)), list(range(9, 0, -1))
    assert ox1(ascending, descending, 3, 6) == [9, 8, 3, 4, 5, 6, 7, 2, 1]
    assert ox1(ascending, descending, 7, 8) == [7, 6, 5, 4, 3, 2, 1, 8, 9]  # segment at the end
    assert ox1(ascending, descending, 0, 1) == [1, 2, 7, 6, 5, 4, 3, 9, 8]  # segment at the start
    assert ox1(ascending, descending, 0, 8) == ascending  # whole: a copy


def test_ox1_equals_deap_cx_ordered_on_random_parents(monkeypatch):
    deap_crossover = pytest.importorskip("deap.tools.crossover")
    rng = np.random.default_rng(5)
    for _ in range(200):
        n = int(rng.integers(2, 25))
        first, second = rng.permutation(n), rng.permutation(n)
        lo, hi = sorted(rng.choice(n, size=2, replace=False).tolist())
        monkeypatch.setattr(deap_crossover.random, "sample", lambda population, k, cut=(lo, hi): list(cut))
        # DEAP's first child keeps the SECOND parent's segment and the first parent's order elsewhere.
        deap_first, deap_second = deap_crossover.cxOrdered(first.tolist(), second.tolist())
        ours = order_crossover(
            np.array([second, first]), np.array([first, second]), np.array([lo, lo]), np.array([hi, hi])
        )
        assert ours.tolist() == [deap_first, deap_second]


def test_cut_points_are_distinct_sorted_and_cover_every_pair():
    lo, hi = OrderCrossover(5).draw_cut_points(np.random.default_rng(0), 5000)
    assert np.all(lo < hi) and lo.min() == 0 and hi.max() == 4
    assert len(set(zip(lo.tolist(), hi.tolist(), strict=True))) == 10  # all C(5, 2) pairs


def test_crossover_probability_zero_copies_the_parents():
    rng = np.random.default_rng(1)
    population = np.array([rng.permutation(12) for _ in range(10)])
    rows = np.arange(10)
    children = OrderCrossover(12).crossover_pairs(rng, population, rows, 0.0)
    assert children.tolist() == population.tolist()


# ---- mutation and selection ----------------------------------------------------------------------------


def test_exchange_mutation_keeps_permutations_and_zero_probability_changes_nothing():
    rng = np.random.default_rng(2)
    population = np.array([rng.permutation(20) for _ in range(50)])
    original = population.copy()
    assert exchange_mutation(rng, population, 0.0).tolist() == original.tolist()
    mutated = exchange_mutation(rng, population, 0.3)
    assert np.all(np.sort(mutated, axis=1) == np.arange(20))
    assert (mutated != original).any()
    assert population.tolist() == original.tolist()  # the input is not modified


def test_exchange_mutation_is_applied_gene_by_gene_in_order():
    # With Pm = 1 and two genes, gene 0 swaps with 1, then gene 1 swaps back: the identity, which only
    # a sequential per-gene application gives (a simultaneous one would leave [b, a]).
    population = np.array([[0, 1], [1, 0]])
    assert exchange_mutation(np.random.default_rng(3), population, 1.0).tolist() == population.tolist()


def test_exchange_mutation_hits_each_gene_independently_with_probability_pm():
    # Two genes per row: the row ends swapped iff an odd number of its two genes were hit, which for
    # independent per-gene hits has probability 2 Pm (1 - Pm).
    rows = np.tile([0, 1], (40_000, 1))
    for probability in (0.3, 0.05):
        mutated = exchange_mutation(np.random.default_rng(8), rows, probability)
        swapped = np.mean(mutated[:, 0] == 1)
        assert swapped == pytest.approx(2 * probability * (1 - probability), abs=0.01)


def test_roulette_is_fitness_proportional():
    picks = roulette_select(np.random.default_rng(4), np.array([1.0, 3.0, 0.0]), 40_000)
    frequency = np.bincount(picks, minlength=3) / picks.size
    assert frequency == pytest.approx([0.25, 0.75, 0.0], abs=0.01)


def test_roulette_never_picks_the_death_penalty_while_anything_else_can_be():
    fitness = np.array([DEATH_PENALTY_FITNESS, 0.0, 0.0, DEATH_PENALTY_FITNESS])
    picks = roulette_select(np.random.default_rng(5), fitness, 10_000)
    assert set(picks.tolist()) == {1, 2}  # all-zero: uniform among the others
    all_penalised = roulette_select(np.random.default_rng(5), np.full(3, DEATH_PENALTY_FITNESS), 3000)
    assert set(all_penalised.tolist()) == {0, 1, 2}


# ---- the algorithm -------------------------------------------------------------------------------------


def test_same_seed_same_result_and_another_seed_differs():
    table = realistic_table(np.random.default_rng(0), 15, sample_count=600)
    settings = GaSettings(generations=60, population=30)
    first = run_ga(ScheduleRules(table, 60.0), settings=settings, rng=11)
    again = run_ga(ScheduleRules(table, 60.0), settings=settings, rng=np.random.default_rng(11))
    other = run_ga(ScheduleRules(table, 60.0), settings=settings, rng=12)
    assert first.best_sequence == again.best_sequence
    assert first.fitness_history.tolist() == again.fitness_history.tolist()
    assert first.final_population.tolist() == again.final_population.tolist()
    assert first.final_population.tolist() != other.final_population.tolist()


def test_result_is_consistent():
    table = realistic_table(np.random.default_rng(1), 12, sample_count=600)
    result = run_ga(ScheduleRules(table, 60.0), settings=GaSettings(generations=40, population=20), rng=0)
    assert result.generations_run == 40 and result.fitness_history.size == 40
    assert np.all(np.diff(result.fitness_history) >= 0)  # elitism: the best never gets worse
    assert result.best_outcome == ScheduleRules(table, 60.0).evaluate(result.best_sequence)
    assert result.best_outcome.objective == result.fitness_history[-1] == result.final_fitness[0]
    assert np.all(np.diff(result.final_fitness) <= 0)  # sorted best first
    assert result.final_population.shape == (20, 12)
    assert result.status == SolverStatus.FEASIBLE and result.best_is_safe is None


@pytest.mark.parametrize("seed", range(10))
def test_reaches_the_exact_optimum_on_small_swarms(seed):
    rng = np.random.default_rng(100 + seed)
    uav_count = int(rng.integers(8, 11))
    if seed % 2:
        table, tau = random_table(rng, uav_count, sample_count=150, spacing_s=1.0), 5.0
    else:
        table, tau = realistic_table(rng, uav_count, sample_count=900), 60.0
    exact = solve_exact(ScheduleRules(table, tau))
    assert exact.status == SolverStatus.OPTIMAL
    result = run_ga(ScheduleRules(table, tau), rng=seed, upper_bound=exact.upper_bound)  # Table 5 settings
    assert result.best_outcome.objective == exact.objective
    assert result.reached_upper_bound and result.status == SolverStatus.OPTIMAL
    assert result.generations_run < 3000  # stopped early


def test_an_empty_swarm_is_infeasible_not_an_error():
    table = FeasibilityTable.from_mask(np.arange(4.0), np.zeros((0, 4), dtype=bool))
    result = run_ga(ScheduleRules(table, 60.0), settings=GaSettings(generations=3, population=4), rng=0)
    assert result.status == SolverStatus.INFEASIBLE and result.best_sequence == ()
    assert solve_exact(ScheduleRules(table, 60.0)).status == SolverStatus.INFEASIBLE


def test_nobody_feasible_is_infeasible():
    table = FeasibilityTable.from_mask(np.arange(4.0), np.zeros((5, 4), dtype=bool))
    result = run_ga(ScheduleRules(table, 60.0), settings=GaSettings(generations=5, population=10), rng=0)
    assert result.status == SolverStatus.INFEASIBLE and result.best_outcome.objective == 0.0


def test_death_penalty_keeps_unsafe_sequences_out_of_the_elites():
    # Declare unsafe every sequence whose FIRST recovery is UAV 0 or UAV 1 (a stand-in for the lead's
    # separation check). The true optimum among safe sequences is then found by brute force.
    import itertools

    rng = np.random.default_rng(9)
    table = random_table(rng, 6, sample_count=80, spacing_s=1.0)
    calls = []

    def recovered_order(sequence):
        outcome = ScheduleRules(table, 5.0).evaluate(sequence)
        return outcome.recovered_order

    def is_safe(sequence):
        calls.append(tuple(sequence))
        order = recovered_order(sequence)
        return not order or order[0] not in (0, 1)

    best_safe = max(
        ScheduleRules(table, 5.0).evaluate(p).objective
        for p in itertools.permutations(range(6))
        if is_safe(np.array(p))
    )
    calls.clear()
    result = run_ga(
        ScheduleRules(table, 5.0), settings=GaSettings(generations=200, population=40), rng=1, is_sequence_safe=is_safe
    )
    assert result.best_is_safe is True
    assert result.best_outcome.objective == pytest.approx(best_safe)
    assert is_safe(np.array(result.best_sequence))
    assert result.safety_checks == len(calls) - 1  # the assert above made one more
    # The cache is keyed by recovered order: never asked twice about the same schedule.
    assert len({recovered_order(np.array(c)) for c in calls[:-1]}) == len(calls) - 1
    penalised = result.final_fitness == DEATH_PENALTY_FITNESS
    assert all(not is_safe(row) for row in result.final_population[penalised])


def test_when_nothing_is_safe_the_result_says_so_and_checks_stay_bounded():
    table = realistic_table(np.random.default_rng(4), 10, sample_count=600)
    calls = []

    def never_safe(sequence):
        calls.append(1)
        return False

    settings = GaSettings(generations=30, population=20, safety_checks_per_generation=5)
    result = run_ga(ScheduleRules(table, 60.0), settings=settings, rng=0, is_sequence_safe=never_safe)
    assert result.best_is_safe is False
    assert len(calls) == result.safety_checks <= 30 * 5
    assert result.status == SolverStatus.FEASIBLE and not result.reached_upper_bound


@pytest.mark.parametrize(
    "field, value",
    [
        ("generations", 0),
        ("population", 1.5),
        ("elite", 100),
        ("crossover_probability", 1.2),
        ("mutation_probability", -0.1),
    ],
)
def test_settings_are_validated_with_a_typed_error(field, value):
    with pytest.raises(GaSettingsError) as error:
        GaSettings(**{field: value})
    assert isinstance(error.value, PlannerError) and field in str(error.value)
