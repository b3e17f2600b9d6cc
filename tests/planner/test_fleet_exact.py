"""The exact solver for several mothers against an independent brute force over every assignment and every
order per mother (tests/planner/fleet_brute_force.py), on seeded random tables and on real windows; and the
fleet's bound against the same optima."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest

from planner.errors import FleetExactLimitError
from planner.feasibility import FeasibilityTable
from planner.fleet_bounds import fleet_upper_bound
from planner.fleet_exact import exact_max_uavs, solve_fleet_exact
from planner.fleet_problem import FleetProblem, Mother
from planner.fleet_schedule import FleetRules
from planner.fleet_windows import compute_fleet_windows
from planner.path import Path, Pose, Segment
from planner.problem import RecoveryParameters, UavState
from planner.result import SolverStatus
from planner.schedule import ScheduleRules
from tests.planner.fleet_brute_force import BruteMother, brute_force_optimum

SPACING_S = 10


def random_case(seed: int, mother_count: int) -> tuple[FleetRules, list[BruteMother], int]:
    """Windows of 0-2 regions per (UAV, mother) on a 10 s sample clock (integer times: exact in floats), and a
    service time per mother that is, or is not, a whole number of samples."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 8 if mother_count == 2 else 7))
    k_count = int(rng.integers(8, 30))
    times = np.arange(k_count) * float(SPACING_S)
    rules, brute = [], []
    for _ in range(mother_count):
        tau = int(rng.choice([15, 20, 30, 40]))
        mask = np.zeros((n, k_count), dtype=bool)
        for uav in range(n):
            for _ in range(int(rng.integers(0, 3))):
                first = int(rng.integers(0, k_count))
                mask[uav, first : first + int(rng.integers(1, 10))] = True
        rules.append(ScheduleRules(FeasibilityTable.from_mask(times, mask), float(tau)))
        brute.append(
            BruteMother(
                tuple(tuple(Fraction(int(k) * SPACING_S) for k in np.flatnonzero(row)) for row in mask), Fraction(tau)
            )
        )
    return FleetRules(tuple(rules)), brute, n


def assert_exact_is_the_brute_force_optimum(rules: FleetRules, brute: list[BruteMother], n: int, alpha, beta):
    result = solve_fleet_exact(rules)
    best = brute_force_optimum(brute, n, alpha, beta)
    assert result.objective == pytest.approx(float(best), rel=1e-12, abs=1e-15)
    # The schedule is real: evaluating its sequences gives it back.
    assert rules.evaluate([m.sequence for m in result.outcome.mothers]) == result.outcome
    assert result.status is (SolverStatus.OPTIMAL if best > 0 else SolverStatus.INFEASIBLE)
    assert fleet_upper_bound(rules) >= float(best) - 1e-12
    return result


@pytest.mark.timeout(120)
@pytest.mark.parametrize("mother_count", [2, 3])
@pytest.mark.parametrize("seed", range(50))
def test_equals_brute_force_on_random_tables(seed, mother_count):
    rules, brute, n = random_case(seed, mother_count)
    assert_exact_is_the_brute_force_optimum(rules, brute, n, Fraction(1, 2), Fraction(1, 2))


@pytest.mark.timeout(120)
@pytest.mark.parametrize("seed", range(10))
def test_equals_brute_force_with_other_weights(seed):
    rng = np.random.default_rng(1000 + seed)
    alpha, beta = (Fraction(1, 10), Fraction(9, 10)) if seed % 2 else (Fraction(0), Fraction(1))
    rules, brute, n = random_case(1000 + seed, int(rng.integers(2, 4)))
    weighted = FleetRules(rules.mothers, float(alpha), float(beta))
    assert_exact_is_the_brute_force_optimum(weighted, brute, n, alpha, beta)


def fleet_geometry(seed: int) -> FleetProblem:
    """Four or five UAVs between two mothers flying east 30 km apart (one slower, with a longer service time)."""
    rng = np.random.default_rng(seed)
    uavs = tuple(
        UavState(10 + i, Pose(rng.uniform(5_000, 40_000), rng.uniform(-10_000, 40_000), rng.uniform(0, 2 * math.pi)))
        for i in range(int(rng.integers(4, 6)))
    )
    south = Mother(1, Path(Pose(0.0, 0.0, 0.0), (Segment.line(70_000.0),)))
    north = Mother(2, Path(Pose(0.0, 30_000.0, 0.0), (Segment.line(50_000.0),)), speed_m_s=125.0, service_time_s=80.0)
    return FleetProblem(uavs, (south, north), RecoveryParameters())


@pytest.mark.timeout(120)
@pytest.mark.parametrize("seed", range(8))
def test_equals_brute_force_on_real_windows(seed):
    problem = fleet_geometry(seed)
    windows = compute_fleet_windows(problem)
    rules = windows.rules(problem)
    brute = []
    for index, window_set in enumerate(windows.by_mother):
        speed = Fraction(problem.mother_speed_m_s(index))
        # Exact sample times: arc length / speed, in rationals (100 m at 150 or 125 m/s).
        exact_times = [Fraction(float(s)) / speed for s in window_set.samples.arc_length_m]
        mask = window_set.table.dense_mask()
        brute.append(
            BruteMother(
                tuple(tuple(exact_times[k] for k in np.flatnonzero(row)) for row in mask),
                Fraction(problem.service_time_s(index)),
            )
        )
    assert any(window_set.table.has_window.any() for window_set in windows.by_mother)
    assert_exact_is_the_brute_force_optimum(rules, brute, len(problem.uavs), Fraction(1, 2), Fraction(1, 2))


def test_a_mother_finishes_later_on_purpose():
    # tau = 10 s. Mother 0 recovers a1..a4 back to back (t_N = 40 s at best). Mother 1 has z1 (always feasible)
    # and z2 (feasible at 0 and 30 s): (z2, z1) ends at 10 s, (z1, z2) at 30 s. u's one sample on her is at 39 s,
    # and on mother 0 it closes at 2 s. Ending at 10 s, mother 1 is free again at 20 s, so u must be recovered
    # (at 39 s: t_N = 49 s); ending at 30 s she is free at 40 s and u is left out, t_N = 40 s. With alpha = 0.1
    # the later finish wins: J = 0.1 * 6/7 + 0.9 * 60 / 80 against 0.1 + 0.9 * 70 / 98 (and 0.1 + 0.9 * 70 / 100
    # with u first on mother 0). The earliest finish of each set alone would miss it.
    times = np.arange(61) * 1.0
    mother0 = np.zeros((7, 61), dtype=bool)
    mother0[:4, :] = True  # a1..a4
    mother0[6, :3] = True  # u
    mother1 = np.zeros((7, 61), dtype=bool)
    mother1[4, :] = True  # z1
    mother1[5, [0, 30]] = True  # z2
    mother1[6, 39] = True  # u
    rules = FleetRules(
        (
            ScheduleRules(FeasibilityTable.from_mask(times, mother0), 10.0),
            ScheduleRules(FeasibilityTable.from_mask(times, mother1), 10.0),
        ),
        0.1,
        0.9,
    )
    result = solve_fleet_exact(rules)
    assert result.objective == pytest.approx(0.1 * 6 / 7 + 0.9 * 60 / 80)
    second = result.outcome.mothers[1]
    assert second.recovered_order == (4, 5) and second.recovery_time_s == (0.0, 30.0)
    assert result.outcome.recovered_count == 6 and result.outcome.completion_time_s == 40.0
    brute = [
        BruteMother(tuple(tuple(Fraction(int(k)) for k in np.flatnonzero(row)) for row in mask), Fraction(10))
        for mask in (mother0, mother1)
    ]
    assert brute_force_optimum(brute, 7, Fraction(1, 10), Fraction(9, 10)) == Fraction(1, 10) * Fraction(
        6, 7
    ) + Fraction(9, 10) * Fraction(60, 80)


def test_refuses_beyond_its_limit_naming_it():
    limit = exact_max_uavs(3)
    times = np.arange(5) * 10.0
    table = FeasibilityTable.from_mask(times, np.ones((limit + 1, 5), dtype=bool))
    rules = FleetRules(tuple(ScheduleRules(table, 20.0) for _ in range(3)))
    with pytest.raises(FleetExactLimitError, match=f"3 mothers is limited to {limit} UAVs") as raised:
        solve_fleet_exact(rules)
    assert raised.value.max_uavs == limit and raised.value.uav_count == limit + 1


def test_nobody_recoverable_is_infeasible():
    times = np.arange(5) * 10.0
    table = FeasibilityTable.from_mask(times, np.zeros((3, 5), dtype=bool))
    result = solve_fleet_exact(FleetRules((ScheduleRules(table, 20.0), ScheduleRules(table, 20.0))))
    assert result.status is SolverStatus.INFEASIBLE and result.objective == 0.0
    assert fleet_upper_bound(FleetRules((ScheduleRules(table, 20.0), ScheduleRules(table, 20.0)))) == 0.0
