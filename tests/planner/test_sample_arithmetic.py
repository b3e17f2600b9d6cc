"""The service-time rule on real sample clocks, against exact rational arithmetic.

Sample times are arc_length / speed in float64. With spacings and speeds that are not binary fractions (100 m at
150 m/s), "t_j + tau" lands an ulp past the sample exactly tau later in about 5 % of cases; these tests show the
one rule (planner.feasibility.first_admissible_samples) never loses it, and that every evaluator, the exact
solver and the bound agree with a brute force computed in fractions.
"""

import itertools
from fractions import Fraction

import numpy as np
import pytest

from planner.bounds import release_date_upper_bound
from planner.exact import solve_exact
from planner.feasibility import FeasibilityTable, first_admissible_samples
from planner.path import Path, Pose, Segment
from planner.route import sample_route
from planner.schedule import BatchEvaluator, ScheduleRules

# (spacing m, mother speed m/s) as decimal strings: none of these steps is a binary fraction.
CLOCKS = [("100", "150"), ("70", "130"), ("33.3", "111"), ("100", "150.5"), ("12.5", "97")]


def route_clock(spacing: str, speed: str, length_m: float):
    """The production sampling of a straight route: (times, step, regular count)."""
    samples = sample_route(Path(Pose(0.0, 0.0, 0.0), (Segment.line(length_m),)), float(speed), float(spacing))
    return samples.times_s, samples.step_s, samples.regular_count


def exact_times(spacing: str, speed: str, length_m: float, regular_count: int, sample_count: int):
    """The same samples in fractions: k * spacing / speed on the grid, the route's end after it."""
    step = Fraction(spacing) / Fraction(speed)
    times = [k * step for k in range(regular_count)]
    if sample_count > regular_count:
        times.append(Fraction(length_m) / Fraction(speed))
    return times


def exact_first_admissible(times: list[Fraction], tau: Fraction) -> list[int]:
    return [next((k for k, t in enumerate(times) if t >= tj + tau), len(times)) for tj in times]


@pytest.mark.parametrize(("spacing", "speed"), CLOCKS)
@pytest.mark.parametrize("whole_steps", [1, 7, 90, 200])
def test_recoveries_exactly_tau_apart_are_admissible(spacing, speed, whole_steps):
    times, step, regular = route_clock(spacing, speed, 450_000.0)
    tau_s = whole_steps * float(spacing) / float(speed)
    admissible = first_admissible_samples(times, tau_s, step, regular)
    j = np.arange(regular - whole_steps)
    assert np.array_equal(admissible[j], j + whole_steps)
    # float64 alone loses some of them: the reason the rule exists (at these clocks it always does for
    # some j; the assertion keeps the test honest about what it guards).
    naive = np.searchsorted(times, times + tau_s, side="left")
    if spacing == "100" and speed == "150" and whole_steps == 90:
        assert np.count_nonzero(naive[j] != j + whole_steps) > 100


@pytest.mark.parametrize("seed", range(20))
def test_first_admissible_equals_rational_arithmetic(seed):
    rng = np.random.default_rng(seed)
    spacing = f"{rng.integers(5, 400)}.{rng.integers(0, 10)}"
    speed = f"{rng.integers(20, 300)}.{rng.integers(0, 100):02d}"
    length_m = float(rng.integers(2_000, 60_000)) + 0.25
    times, step, regular = route_clock(spacing, speed, length_m)
    exact = exact_times(spacing, speed, length_m, regular, times.size)
    assert np.allclose(times, [float(t) for t in exact], rtol=1e-13, atol=0)
    # A whole number of steps, and a service time that is not one (a decimal of its own).
    tau_steps = int(rng.integers(1, max(2, regular // 3)))
    for tau, tau_s in (
        (tau_steps * Fraction(spacing) / Fraction(speed), tau_steps * float(spacing) / float(speed)),
        (Fraction(f"{rng.integers(1, 90)}.{rng.integers(0, 10)}"), None),
    ):
        tau_s = float(tau) if tau_s is None else tau_s
        assert first_admissible_samples(times, tau_s, step, regular).tolist() == exact_first_admissible(exact, tau)


def test_integer_offsets_hold_where_float64_times_are_too_coarse():
    # A mother at 0.1 m/s sampled every 100 m: samples 1000 s apart, times up to 1e8 s, where float64 spacing
    # (1.5e-8 s) is coarser than the tolerance. With the clock's regular grid the rule is still exact.
    times, step, regular = route_clock("100", "0.1", 10_000_000.0)
    tau_s = 3 * 100 / 0.1
    admissible = first_admissible_samples(times, tau_s, step, regular)
    j = np.arange(regular - 3)
    assert np.array_equal(admissible[j], j + 3)


def test_every_evaluator_keeps_the_recovery_exactly_tau_later():
    # UAV 0 can only be recovered at sample j, UAV 1 only 90 samples (60 s) later, for every j of a route at
    # the defaults. Both must be recovered, by every evaluator, the exact solver and the bound.
    times, step, regular = route_clock("100", "150", 300_000.0)
    tau_s = 60.0
    lost = []
    for j in range(0, 2900):
        mask = np.zeros((2, times.size), dtype=bool)
        mask[0, j] = mask[1, j + 90] = True
        table = FeasibilityTable.from_mask(times, mask, step, regular)
        scalar = ScheduleRules(table, tau_s).evaluate((0, 1))
        batch = BatchEvaluator(ScheduleRules(table, tau_s)).evaluate(np.array([[0, 1]]))
        exact = solve_exact(ScheduleRules(table, tau_s))
        bound = release_date_upper_bound(ScheduleRules(table, tau_s))
        if not (
            scalar.recovered_count == 2
            and batch.recovered_count[0] == 2
            and exact.outcome.recovered_count == 2
            and bound == pytest.approx(scalar.objective, abs=0)
        ):
            lost.append(j)
    assert lost == []


def random_clock_table(rng: np.random.Generator):
    """A small table on a real, non-representable sample clock, with a service time that is a whole number of
    steps or not, and its exact twin in fractions."""
    spacing, speed = CLOCKS[int(rng.integers(len(CLOCKS)))]
    sample_count = int(rng.integers(12, 50))
    length_m = (sample_count - 1) * float(spacing) + float(rng.choice([0.0, 0.5 * float(spacing)]))
    times, step, regular = route_clock(spacing, speed, length_m)
    exact = exact_times(spacing, speed, length_m, regular, times.size)
    if rng.random() < 0.7:
        steps = int(rng.integers(1, 6))
        tau, tau_s = steps * Fraction(spacing) / Fraction(speed), steps * float(spacing) / float(speed)
    else:
        tau = Fraction(f"{rng.integers(0, 3)}.{rng.integers(1, 10)}")
        tau_s = float(tau)
    uav_count = int(rng.integers(2, 8)) if rng.random() < 0.85 else 8
    mask = np.zeros((uav_count, times.size), dtype=bool)
    for uav in range(uav_count):
        for _ in range(int(rng.integers(0, 3))):
            first = int(rng.integers(0, times.size))
            mask[uav, first : first + int(rng.integers(1, 6))] = True
    return FeasibilityTable.from_mask(times, mask, step, regular), mask, exact, tau, tau_s


def brute_force_best(
    mask: np.ndarray, exact_times_s: list[Fraction], tau: Fraction, alpha=Fraction(1, 2), beta=Fraction(1, 2)
) -> Fraction:
    """max J over every order, in fractions, with its own next-feasible scan and its own tau rule."""
    uav_count, sample_count = mask.shape
    after = exact_first_admissible(exact_times_s, tau)
    next_feasible = np.full((uav_count, sample_count + 1), sample_count)
    for k in range(sample_count - 1, -1, -1):
        next_feasible[:, k] = np.where(mask[:, k], k, next_feasible[:, k + 1])
    seen: set[tuple[int, int]] = set()
    for order in itertools.permutations(range(uav_count)):
        earliest, recovered, last = 0, 0, -1
        for uav in order:
            k = next_feasible[uav, earliest]
            if k < sample_count:
                recovered, last, earliest = recovered + 1, k, after[k]
        seen.add((recovered, last))
    best = Fraction(0)
    for recovered, last in seen:
        if recovered:
            best = max(best, recovered * (alpha / uav_count + beta * tau / (exact_times_s[last] + tau)))
    return best


def test_exact_solver_equals_brute_force_in_fractions_on_real_clocks():
    rng = np.random.default_rng(2026)
    for _ in range(220):
        table, mask, exact_times_s, tau, tau_s = random_clock_table(rng)
        best = float(brute_force_best(mask, exact_times_s, tau))
        result = solve_exact(ScheduleRules(table, tau_s))
        assert result.objective == pytest.approx(best, rel=1e-12, abs=1e-15)
        assert result.upper_bound >= best - 1e-12
        assert release_date_upper_bound(ScheduleRules(table, tau_s)) >= best - 1e-12
        assert ScheduleRules(table, tau_s).evaluate(result.sequence).objective == result.objective
