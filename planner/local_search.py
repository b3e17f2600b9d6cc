"""Insertion-and-swap local search on the recovery order, and the memetic default for large swarms.

`local_search` repeatedly evaluates every insertion move (take the UAV at position i, put it at
position j) and every swap move of the current sequence in ONE batch call, takes the best strictly
improving neighbour (best improvement), and stops when none improves J. J only rises, so it never ends
worse than it started and it terminates.

`earliest_window_order` is the natural greedy start: UAVs sorted by their first feasible time.

`memetic_search` is the solver the planner uses above the exact solver's limit: the paper's GA, then
local search from the GA's best distinct elites and from the earliest-window order, best of all. It
holds its answer against planner.bounds.release_date_upper_bound, so on tables whose windows stay open
it can prove optimality for any N.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from planner.bounds import release_date_upper_bound
from planner.feasibility import FeasibilityTable, first_sample_at_or_after_epoch
from planner.ga import UPPER_BOUND_TOLERANCE, GaResult, GaSettings, SafetyCheck, run_ga
from planner.result import SolverStatus
from planner.schedule import BatchEvaluator, ScheduleOutcome, check_sequence, evaluate_sequence

DEFAULT_MAX_MOVES = 10_000
# With a safety check, at most this many improving neighbours are checked per move (best first) before
# the search stops: each check plans paths, and a neighbourhood has ~N^2 members.
DEFAULT_SAFETY_CHECKS_PER_MOVE = 20


def earliest_window_order(table: FeasibilityTable) -> tuple[int, ...]:
    """UAV rows sorted by their first feasible sample time at or after t_0 = 0; UAVs with no such
    sample last; ties keep row order."""
    first = table.next_feasible(np.arange(table.uav_count), first_sample_at_or_after_epoch(table.times_s))
    return tuple(int(u) for u in np.argsort(first, kind="stable"))


def neighbourhood_index(uav_count: int) -> np.ndarray:
    """(moves, N) position index: sequence[index[m]] is the m-th neighbour. All insertion moves and all
    swap moves, without duplicates (an adjacent swap is also an insertion) and without the identity."""
    n = uav_count
    rows = []
    positions = list(range(n))
    for source in range(n):
        rest = positions[:source] + positions[source + 1:]
        for target in range(n):
            if target != source:
                rows.append(rest[:target] + [source] + rest[target:])
    for a in range(n):
        for b in range(a + 1, n):
            swapped = positions.copy()
            swapped[a], swapped[b] = b, a
            rows.append(swapped)
    if not rows:
        return np.empty((0, n), dtype=np.intp)
    return np.unique(np.array(rows, dtype=np.intp), axis=0)


@dataclass(frozen=True)
class LocalSearchResult:
    start_sequence: tuple[int, ...]
    start_objective: float
    sequence: tuple[int, ...]
    outcome: ScheduleOutcome          # evaluate_sequence of `sequence`
    moves: int                        # improving moves taken
    evaluations: int                  # sequences evaluated (batch rows)
    runtime_s: float
    is_safe: bool | None = None       # the final sequence passed the safety check (None: no check given)

    @property
    def objective(self) -> float:
        return self.outcome.objective


class _SafetyCache:
    """The caller's separation check, cached by recovered order (which alone fixes the paths)."""

    def __init__(self, is_sequence_safe: SafetyCheck):
        self._is_sequence_safe = is_sequence_safe
        self._cache: dict[tuple[int, ...], bool] = {}

    def __call__(self, sequence: np.ndarray, recovered_at_step: np.ndarray) -> bool:
        key = tuple(sequence[recovered_at_step].tolist())
        if key not in self._cache:
            self._cache[key] = bool(self._is_sequence_safe(sequence.copy()))
        return self._cache[key]


def local_search(table: FeasibilityTable, start: Sequence[int], service_time_s: float, alpha: float = 0.5,
                 beta: float = 0.5, is_sequence_safe: SafetyCheck | None = None,
                 evaluator: BatchEvaluator | None = None, max_moves: int = DEFAULT_MAX_MOVES,
                 safety_checks_per_move: int = DEFAULT_SAFETY_CHECKS_PER_MOVE) -> LocalSearchResult:
    """Best-improvement insertion-and-swap local search from `start`.

    With `is_sequence_safe`, a move is taken only to a neighbour that passes it: the improving
    neighbours are checked best first, at most `safety_checks_per_move` of them (cached answers are
    free), and the search stops when none of those is safe. The start itself is taken as given;
    `is_safe` on the result says whether the final sequence passed.
    """
    started = time.perf_counter()
    evaluator = evaluator or BatchEvaluator(table, service_time_s, alpha, beta)
    current = check_sequence(start, table.uav_count)
    safety = _SafetyCache(is_sequence_safe) if is_sequence_safe is not None else None
    index = neighbourhood_index(table.uav_count)
    current_objective = float(evaluator.objectives_unchecked(current[None, :])[0])
    start_objective = current_objective
    moves = evaluations = 0
    while moves < max_moves and index.shape[0]:
        neighbours = current[index]
        objective = evaluator.objectives_unchecked(neighbours)
        evaluations += neighbours.shape[0]
        improving = np.flatnonzero(objective > current_objective)
        if improving.size == 0:
            break
        chosen = _best_acceptable(neighbours, objective, improving, evaluator, safety, safety_checks_per_move)
        if chosen is None:
            break
        current, current_objective = neighbours[chosen], float(objective[chosen])
        moves += 1
    outcome = evaluate_sequence(table, current, service_time_s, alpha, beta)
    is_safe = None if safety is None else safety(current, outcome.recovered[current])
    return LocalSearchResult(
        start_sequence=tuple(int(u) for u in start), start_objective=start_objective,
        sequence=outcome.sequence, outcome=outcome, moves=moves, evaluations=evaluations,
        runtime_s=time.perf_counter() - started, is_safe=is_safe)


def _best_acceptable(neighbours: np.ndarray, objective: np.ndarray, improving: np.ndarray,
                     evaluator: BatchEvaluator, safety: _SafetyCache | None, checks: int) -> int | None:
    # Best J first; among equal J the lower row index, so the search is deterministic.
    ranked = improving[np.argsort(-objective[improving], kind="stable")]
    if safety is None:
        return int(ranked[0])
    ranked = ranked[:checks]
    recovered_at_step = evaluator.evaluate(neighbours[ranked]).recovered_at_step
    for rank, row in enumerate(ranked):
        if safety(neighbours[row], recovered_at_step[rank]):
            return int(row)
    return None


@dataclass(frozen=True)
class ImproveResult:
    best: LocalSearchResult
    runs: tuple[LocalSearchResult, ...]     # one per distinct start; earliest-window start first


def improve(table: FeasibilityTable, candidates: Sequence[Sequence[int]], service_time_s: float,
            alpha: float = 0.5, beta: float = 0.5, is_sequence_safe: SafetyCheck | None = None,
            ) -> ImproveResult:
    """Local search from the earliest-window order and from every distinct candidate; the best result
    (ties: the earliest-window run, then the candidates in the order given). By construction never
    worse than plain local search from the earliest-window order. With a safety check, a safe result
    beats any unsafe one whatever their J."""
    evaluator = BatchEvaluator(table, service_time_s, alpha, beta)
    starts: list[tuple[int, ...]] = []
    for start in [earliest_window_order(table), *(tuple(int(u) for u in c) for c in candidates)]:
        if start not in starts:
            starts.append(start)
    runs = tuple(local_search(table, start, service_time_s, alpha, beta, is_sequence_safe, evaluator)
                 for start in starts)
    best = runs[0]
    for run in runs[1:]:
        if (run.is_safe is not False, run.objective) > (best.is_safe is not False, best.objective):
            best = run
    return ImproveResult(best=best, runs=runs)


@dataclass(frozen=True)
class MemeticResult:
    ga: GaResult | None          # None only when skip_ga_when_proven let local search settle it first
    polish: ImproveResult
    upper_bound: float           # a proven bound on J: the caller's, or release_date_upper_bound

    @property
    def best(self) -> LocalSearchResult:
        return self.polish.best

    @property
    def proven_optimal(self) -> bool:
        return self.best.is_safe is not False and self.best.objective >= self.upper_bound - UPPER_BOUND_TOLERANCE

    @property
    def status(self) -> SolverStatus:
        # The earliest-window start recovers its first UAV whenever anyone can be recovered at all.
        if self.polish.runs[0].outcome.recovered_count == 0:
            return SolverStatus.INFEASIBLE
        return SolverStatus.OPTIMAL if self.proven_optimal else SolverStatus.FEASIBLE

    @property
    def generations_run(self) -> int:
        return 0 if self.ga is None else self.ga.generations_run


def distinct_best_rows(population: np.ndarray, count: int) -> list[tuple[int, ...]]:
    """The first `count` distinct rows of a population sorted best first."""
    rows: list[tuple[int, ...]] = []
    for row in population:
        key = tuple(int(u) for u in row)
        if key not in rows:
            rows.append(key)
            if len(rows) == count:
                break
    return rows


def memetic_search(table: FeasibilityTable, service_time_s: float, alpha: float = 0.5, beta: float = 0.5,
                   settings: GaSettings | None = None, rng: np.random.Generator | int = 0,
                   upper_bound: float | None = None, is_sequence_safe: SafetyCheck | None = None,
                   polish_starts: int | None = None, skip_ga_when_proven: bool = False) -> MemeticResult:
    """The default solver above the exact limit: the paper's GA, then `improve` from the GA's best
    `polish_starts` distinct individuals (default: Ne, at least 1) and from the earliest-window order.

    `upper_bound` defaults to planner.bounds.release_date_upper_bound; the GA stops as soon as it reaches
    it, and the result's status is OPTIMAL when the best (safe) answer does. With skip_ga_when_proven,
    local search from the earliest-window order runs first and the GA only if that is not proven
    optimal (milliseconds instead of a second when the windows stay open).
    """
    settings = settings or GaSettings()
    bound = upper_bound if upper_bound is not None else \
        release_date_upper_bound(table, service_time_s, alpha, beta)
    if skip_ga_when_proven:
        first = improve(table, [], service_time_s, alpha, beta, is_sequence_safe)
        settled = MemeticResult(ga=None, polish=first, upper_bound=bound)
        if settled.proven_optimal or settled.status is SolverStatus.INFEASIBLE:
            return settled
    ga = run_ga(table, service_time_s, alpha, beta, settings, rng, bound, is_sequence_safe)
    count = polish_starts if polish_starts is not None else max(settings.elite, 1)
    candidates = [ga.best_sequence, *distinct_best_rows(ga.final_population, count)]
    polish = improve(table, candidates[: count + 1], service_time_s, alpha, beta, is_sequence_safe)
    return MemeticResult(ga=ga, polish=polish, upper_bound=bound)
