"""The default recovery-order search above the exact solver's limit ('auto'): anytime, and proven where it can.

1. The bound: planner.bounds.closing_upper_bound. The search stops the moment an answer reaches it.
2. Descents (planner.local_search.descend) from the earliest-window order and from the earliest-closing list
   schedule, and the first-improvement swap climb from the earliest-window order, so the answer is never worse
   than that plain climb.
3. Iterated local search from the best, until the bound, a run of rounds without improvement, or the time
   limit.

The paper's GA is not part of it: on random, adversarial and realistic tables of 25 to 80 UAVs
(bench/bench_scheduling.py (e)), the GA followed by descents from its five best distinct individuals never
found a better order than these steps did (better on 6 of 12, equal on 6). It remains the 'ga' method, as the
paper describes it.

Separation is not checked here. Every local optimum reached is kept, so that planner.solve can try the best
distinct schedules in turn until one keeps the safe separation.

Same seed, same answer, unless the time limit cuts the search short (`time_limited` says when it did).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from planner.bounds import closing_upper_bound
from planner.local_search import (
    OBJECTIVE_TOLERANCE,
    LocalSearchResult,
    SafetyCheck,
    SearchContext,
    descend,
    earliest_closing_order,
    earliest_window_order,
    iterated_local_search,
    swap_hill_climb,
)
from planner.result import SolverStatus
from planner.schedule import ScheduleOutcome, ScheduleRules

# Iterated local search stops after this many rounds in a row without a better J (plus one per 10 UAVs).
STALE_ROUNDS = 40


@dataclass(frozen=True)
class OrderSearchResult:
    candidates: tuple[ScheduleOutcome, ...]  # distinct recovered orders, best J first
    method: str  # what found the best: "ls" (a descent) or "ils"
    status: SolverStatus
    upper_bound: float
    time_limited: bool  # the time limit stopped the search before its own criteria
    runtime_s: float

    @property
    def best(self) -> ScheduleOutcome:
        return self.candidates[0]


class CandidatePool:
    """The best distinct schedules seen (by recovered order, which alone fixes the paths), best first."""

    def __init__(self, capacity: int):
        self._capacity = capacity
        self._by_order: dict[tuple[int, ...], tuple[ScheduleOutcome, str]] = {}

    def add(self, outcome: ScheduleOutcome, method: str) -> None:
        key = outcome.recovered_order
        if key not in self._by_order:
            self._by_order[key] = (outcome, method)

    def ranked(self) -> list[tuple[ScheduleOutcome, str]]:
        # Best J first; among equals the one found first (dicts keep insertion order; the sort is stable).
        return sorted(self._by_order.values(), key=lambda item: -item[0].objective)[: self._capacity]


def search_order(
    rules: ScheduleRules,
    seed: int,
    time_limit_s: float,
    candidates: int = 40,
    is_sequence_safe: SafetyCheck | None = None,
) -> OrderSearchResult:
    """The pipeline of the module doc.

    Parameters
    ----------
    rules : ScheduleRules
        The feasibility table, tau, alpha and beta.
    seed : int
        Seeds the iterated local search's perturbations: same seed, same answer (unless time-limited).
    time_limit_s : float
        The search stops there with the best orders found so far.
    candidates : int
        How many distinct schedules to keep, best first, for the separation check.
    is_sequence_safe : callable, optional
        With it, every descent only moves to safe neighbours and only safe schedules are kept.

    Returns
    -------
    OrderSearchResult
        The candidates best first, the proven bound, and OPTIMAL when the best reaches it.

    Examples
    --------
    >>> import numpy as np
    >>> from planner.feasibility import FeasibilityTable
    >>> table = FeasibilityTable.from_mask(np.arange(300.0), np.arange(300)[None, :] >= [[0], [40], [90]])
    >>> search_order(ScheduleRules(table, 20.0), seed=0, time_limit_s=5.0).status
    <SolverStatus.OPTIMAL: 'optimal'>
    """
    started = time.perf_counter()
    table = rules.table
    deadline = started + time_limit_s
    bound = closing_upper_bound(rules)
    context = SearchContext.build(rules, deadline, bound, is_sequence_safe)
    pool = CandidatePool(candidates)
    rng = np.random.default_rng(seed)

    def keep(result: LocalSearchResult, method: str) -> LocalSearchResult:
        if context.safety is None or result.is_safe:
            pool.add(result.outcome, method)
        return result

    def settled() -> bool:
        ranked = pool.ranked()
        return bool(ranked) and context.proven(ranked[0][0].objective) or context.expired()

    early = earliest_window_order(table)
    runs = [keep(descend(rules, early, context), "ls")]
    if not settled():
        runs.append(keep(descend(rules, earliest_closing_order(rules), context), "ls"))
    if not settled() and context.safety is None:
        runs.append(keep(swap_hill_climb(rules, early, context), "ls"))
    if not settled():
        best_run = max(runs, key=lambda run: (run.is_safe is not False, run.objective))
        stale_rounds = STALE_ROUNDS + table.uav_count // 10
        keep(
            iterated_local_search(
                rules, best_run, rng, context, stale_rounds, on_local_optimum=lambda local: keep(local, "ils")
            ),
            "ils",
        )
    ranked = pool.ranked()
    if not ranked:  # a safety-constrained search that found nothing safe: the plain start, unchecked
        ranked = [(runs[0].outcome, "ls")]
    best = ranked[0][0]
    if best.recovered_count == 0:
        status = SolverStatus.INFEASIBLE
    else:
        status = SolverStatus.OPTIMAL if best.objective >= bound - OBJECTIVE_TOLERANCE else SolverStatus.FEASIBLE
    time_limited = context.expired() and status is not SolverStatus.OPTIMAL
    return OrderSearchResult(
        tuple(outcome for outcome, _ in ranked),
        ranked[0][1],
        status,
        max(bound, best.objective),
        time_limited,
        time.perf_counter() - started,
    )
