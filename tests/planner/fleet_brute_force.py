"""An independent brute force for several mothers: every assignment of the UAVs to the mothers and every order
per mother, scheduled from first principles in exact rational arithmetic.

Nothing here uses the planner's scheduling code. The rule, as the paper's Eq. 7 states it for each mother: walk
her sequence from t = 0; a UAV with a feasible sample time t_k >= (her last recovery + tau), or >= 0 before her
first, is recovered at the earliest such t_k; otherwise it is skipped. J = alpha F / N + beta (sum_m tau_m f_m)
/ (M t_N), with t_N the latest (last recovery + tau_m) over the mothers, and J = 0 when F = 0. The forced rule
across mothers: a combination that leaves a UAV unrecovered while some mother has a feasible time for it at or
after her last recovery + tau (at or after 0 if she recovers nobody) leaves a recoverable UAV behind, and is not
a schedule.

A mother's result depends on her own sequence only, so the per-mother results of every order of every subset
are computed once and combined for every assignment (the product over the mothers of the distinct (recovered
set, completion, free time) her orders reach is every combination the orders can make). Times, tau and J are
Fractions.
"""

from __future__ import annotations

import bisect
import itertools
from dataclasses import dataclass
from fractions import Fraction


@dataclass(frozen=True)
class BruteMother:
    """One mother: per UAV, the sorted exact times of its feasible samples; her service time."""

    feasible_times: tuple[tuple[Fraction, ...], ...]
    service_time: Fraction


def walk(mother: BruteMother, order: tuple[int, ...]) -> tuple[frozenset[int], Fraction, Fraction]:
    """(recovered UAVs, completion, the first time she is free again) of one mother's sequence."""
    earliest = Fraction(0)
    completion, recovered = Fraction(0), set()
    for uav in order:
        times = mother.feasible_times[uav]
        at = bisect.bisect_left(times, earliest)
        if at == len(times):
            continue
        recovered.add(uav)
        completion = times[at] + mother.service_time
        earliest = completion
    return frozenset(recovered), completion, earliest


def objective(
    counts: tuple[int, ...], completions: tuple[Fraction, ...], taus: tuple[Fraction, ...], n: int, alpha, beta
) -> Fraction:
    total = sum(counts)
    if total == 0:
        return Fraction(0)
    weighted = sum(c * t for c, t in zip(counts, taus, strict=True))
    return alpha * Fraction(total, n) + beta * weighted / (len(counts) * max(completions))


def still_recoverable(mother: BruteMother, uav: int, free: Fraction) -> bool:
    return bool(mother.feasible_times[uav]) and mother.feasible_times[uav][-1] >= free


def brute_force_optimum(mothers: list[BruteMother], n: int, alpha=Fraction(1, 2), beta=Fraction(1, 2)) -> Fraction:
    """The best J over every assignment and every order per mother that leaves no recoverable UAV behind."""
    m_count = len(mothers)
    taus = tuple(m.service_time for m in mothers)
    outcomes: list[dict[tuple[int, ...], set[tuple[frozenset[int], Fraction, Fraction]]]] = []
    for mother in mothers:
        by_subset: dict[tuple[int, ...], set[tuple[frozenset[int], Fraction, Fraction]]] = {}
        for size in range(n + 1):
            for subset in itertools.combinations(range(n), size):
                by_subset[subset] = {walk(mother, order) for order in itertools.permutations(subset)}
        outcomes.append(by_subset)
    best = Fraction(-1)
    for assignment in itertools.product(range(m_count), repeat=n):
        subsets = [tuple(u for u in range(n) if assignment[u] == m) for m in range(m_count)]
        for combination in itertools.product(*(outcomes[m][subsets[m]] for m in range(m_count))):
            recovered = frozenset().union(*(r for r, _, _ in combination))
            if any(
                still_recoverable(mothers[m], uav, combination[m][2])
                for uav in range(n)
                if uav not in recovered
                for m in range(m_count)
            ):
                continue
            counts = tuple(len(r) for r, _, _ in combination)
            completions = tuple(t for _, t, _ in combination)
            best = max(best, objective(counts, completions, taus, n, alpha, beta))
    return best
