"""The proven upper bounds against brute force over every order, and where each is tight."""

from __future__ import annotations

import numpy as np
import pytest

from planner.bounds import closing_upper_bound, release_date_upper_bound
from planner.exact import solve_exact
from planner.feasibility import FeasibilityTable
from planner.schedule import ScheduleRules
from tests.planner.tables import WORKED_TAU_S, late_window_table, random_table, realistic_table, worked_table
from tests.planner.test_exact import brute_force_best


def test_release_date_bound_worked_example():
    # First feasible samples 0, 10, 30 s (UAVs 1, 0, 2); tau = 15: c = 0, then first sample >= 15 is 20,
    # then first sample >= 35 is 40 (after 30): three recoveries done by 55 s.
    expected = max(0.5 / 3 + 0.5 * 15 / 15, 2 * (0.5 / 3 + 0.5 * 15 / 35), 0.5 + 0.5 * 15 * 3 / 55)
    assert release_date_upper_bound(ScheduleRules(worked_table(), WORKED_TAU_S)) == pytest.approx(expected)


@pytest.mark.parametrize("seed", range(30))
def test_release_date_bound_is_never_below_the_optimum(seed):
    rng = np.random.default_rng(2000 + seed)
    uav_count = int(rng.integers(1, 8))
    table = late_window_table(rng, uav_count) if seed % 2 else random_table(rng, uav_count, sample_count=90)
    alpha = float(rng.choice([0.5, 0.1, 0.0, 1.0]))
    tau = float(rng.choice([2.0, 7.3, 12.5]))
    rules = ScheduleRules(table, tau, alpha, 1.0 - alpha)
    assert release_date_upper_bound(rules) >= brute_force_best(table, tau, alpha, 1.0 - alpha)


def test_release_date_bound_is_exact_when_windows_stay_open():
    # Windows from a random first sample to the end of the route: the relaxation is no relaxation.
    rng = np.random.default_rng(12)
    times = np.arange(600) * 100.0 / 150.0
    feasible = np.arange(600)[None, :] >= rng.integers(0, 500, size=12)[:, None]
    table = FeasibilityTable.from_mask(times, feasible)
    assert release_date_upper_bound(ScheduleRules(table, 60.0)) == solve_exact(ScheduleRules(table, 60.0)).objective


@pytest.mark.parametrize("seed", range(60))
def test_closing_bound_is_never_below_the_optimum_nor_above_the_release_date_bound(seed):
    rng = np.random.default_rng(3000 + seed)
    uav_count = int(rng.integers(1, 8))
    table = late_window_table(rng, uav_count) if seed % 3 else random_table(rng, uav_count, sample_count=90)
    alpha = float(rng.choice([0.5, 0.1, 0.0, 1.0]))
    tau = float(rng.choice([2.0, 7.3, 12.5]))
    closing = closing_upper_bound(ScheduleRules(table, tau, alpha, 1.0 - alpha))
    assert closing >= brute_force_best(table, tau, alpha, 1.0 - alpha)
    assert closing <= release_date_upper_bound(ScheduleRules(table, tau, alpha, 1.0 - alpha))


def test_closing_bound_worked_example_a_late_window_cannot_be_left_out():
    # UAV 0 is feasible throughout, UAV 1 from t = 60 s; tau = 10 s. The release dates allow J(1, 10 s) = 0.75
    # (UAV 0 alone at t = 0), but UAV 1's window is still open then, so the forced rule recovers it too: no
    # sequence ends at t = 0, and the bound is the optimum J(2, 70 s), UAV 0 at 0 and UAV 1 at 60 s.
    feasible = np.zeros((2, 101), dtype=bool)
    feasible[0, :] = True
    feasible[1, 60:] = True
    table = FeasibilityTable.from_mask(np.arange(101.0), feasible)
    assert release_date_upper_bound(ScheduleRules(table, 10.0)) == pytest.approx(0.75)
    optimum = 2 * (0.5 / 2 + 0.5 * 10 / 70)
    assert closing_upper_bound(ScheduleRules(table, 10.0)) == pytest.approx(optimum)
    assert solve_exact(ScheduleRules(table, 10.0)).objective == pytest.approx(optimum)


def test_closing_bound_needs_every_forced_uav_released_in_time():
    # Without the release condition, ending at t = 20 s with 2 recoveries would be admitted: UAVs 0 and 1
    # (windows open to the end) must be recovered, and 2 recoveries fit by 20 s, but UAV 1 opens only at 80 s.
    feasible = np.zeros((3, 101), dtype=bool)
    feasible[0, :] = True
    feasible[1, 80:] = True
    feasible[2, 0:30] = True
    table = FeasibilityTable.from_mask(np.arange(101.0), feasible)
    best = brute_force_best(table, 10.0, 0.5, 0.5)
    assert closing_upper_bound(ScheduleRules(table, 10.0)) == pytest.approx(best)
    assert release_date_upper_bound(ScheduleRules(table, 10.0)) > best + 0.05


def test_closing_bound_is_the_optimum_more_often_than_the_release_date_bound():
    # On these adversarial tables (short early windows, late ones, two regions) neither bound is always tight:
    # measured, the closing bound is the optimum on 25 of 40 and the release-date bound on 18.
    rng = np.random.default_rng(44)
    tight_closing = tight_release = 0
    for _ in range(40):
        table = late_window_table(rng, int(rng.integers(4, 9)))
        best = brute_force_best(table, 4.0, 0.5, 0.5)
        tight_closing += closing_upper_bound(ScheduleRules(table, 4.0)) == pytest.approx(best, abs=1e-12)
        tight_release += release_date_upper_bound(ScheduleRules(table, 4.0)) == pytest.approx(best, abs=1e-12)
    assert tight_closing >= tight_release + 5 and tight_closing >= 20


@pytest.mark.parametrize("seed", range(5))
def test_closing_bound_is_the_optimum_on_realistic_tables(seed):
    table = realistic_table(np.random.default_rng(8 + seed), 14, sample_count=1200)
    assert closing_upper_bound(ScheduleRules(table, 60.0)) == solve_exact(ScheduleRules(table, 60.0)).objective
