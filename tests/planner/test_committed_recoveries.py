"""Recoveries the mother is committed to outside the problem (a replan keeps the UAVs on final approach): no
recovery of the problem comes within the service time of one of them. Checked against a dense mask built in
exact fractions, and on whole plans."""

from __future__ import annotations

import dataclasses
from fractions import Fraction

import numpy as np
import pytest

from planner.errors import ProblemError
from planner.feasibility import TIME_TOLERANCE_S, FeasibilityTable
from planner.solve import plan_recovery
from tests.planner.scenarios import table4_problem
from tests.planner.tables import random_table


def _exact_mask(table: FeasibilityTable, committed: list[float], tau_s: float) -> np.ndarray:
    """The dense mask without the samples within tau of a committed time, decided in fractions: a sample short
    of tau by at most TIME_TOLERANCE_S counts as tau away (the planner's one tolerance on times)."""
    mask = table.dense_mask().copy()
    tau = Fraction(tau_s) - Fraction(TIME_TOLERANCE_S)
    for k, t in enumerate(table.times_s):
        exact_t = Fraction(float(t))
        if any(abs(exact_t - Fraction(c)) < tau for c in committed):
            mask[:, k] = False
    return mask


@pytest.mark.parametrize("seed", range(60))
def test_the_samples_within_tau_of_a_committed_recovery_are_removed_and_no_other(seed):
    rng = np.random.default_rng(seed)
    table = random_table(rng, int(rng.integers(1, 8)), sample_count=int(rng.integers(20, 150)))
    tau_s = float(rng.choice([0.7 * 5, 7.3, 14.0]))
    span_s = float(table.times_s[-1])
    committed = [float(x) for x in rng.uniform(-10.0, span_s + 10.0, size=int(rng.integers(0, 4)))]
    # Some committed times exactly tau away from a sample: the boundary must stay feasible.
    committed += [float(table.times_s[int(rng.integers(0, table.sample_count))]) + tau_s for _ in range(2)]
    cut = table.without_service_near(committed, tau_s)
    np.testing.assert_array_equal(cut.dense_mask(), _exact_mask(table, committed, tau_s))


def test_no_committed_recovery_leaves_the_table_as_it_is():
    table = random_table(np.random.default_rng(1), 5)
    assert table.without_service_near([], 60.0) is table


def test_a_plan_keeps_the_service_time_from_every_committed_recovery():
    free = plan_recovery(table4_problem(6))
    recovered = sorted(u.recovery_time_s for u in free.uavs if u.recovery_time_s is not None)
    # Commit the mother at the free plan's second recovery: the replan must move away from it.
    committed = (recovered[1],)
    problem = dataclasses.replace(table4_problem(6), committed_recovery_times_s=committed)
    plan = plan_recovery(problem)
    tau_s = problem.parameters.service_time_s
    times = [u.recovery_time_s for u in plan.uavs if u.recovery_time_s is not None]
    assert times, plan.solver
    assert all(abs(t - c) >= tau_s - 1e-9 for t in times for c in committed)
    assert plan.objective <= free.objective + 1e-12  # a constraint more can only cost


def test_a_committed_recovery_far_from_the_route_changes_nothing():
    free = plan_recovery(table4_problem(5))
    far = plan_recovery(dataclasses.replace(table4_problem(5), committed_recovery_times_s=(-1e6,)))
    assert far.sequence == free.sequence and far.objective == free.objective


def test_a_committed_time_that_is_not_finite_is_refused_naming_it():
    with pytest.raises(ProblemError, match=r"committed_recovery_times_s\[1\]"):
        dataclasses.replace(table4_problem(2), committed_recovery_times_s=(10.0, float("nan")))
