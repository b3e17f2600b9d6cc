"""Local search on the recovery order: constructive starts, descents to a local optimum, and iterated
local search.

Starts:
* `earliest_window_order`: UAVs sorted by their first feasible sample.
* `earliest_closing_order`: a list schedule. Whenever the mother is free, of the UAVs she can recover
  soonest, take the one whose current run of feasible samples ends first (earliest deadline first). Where
  windows have gaps it serves a UAV before its gap rather than waiting through it.

Descents (planner.moves evaluates a whole batch of neighbours incrementally):
* `descend`: variable neighbourhood descent over pairwise swaps, insertions, or-opt of blocks of 2 and 3, and
  2-opt reversals, each to a local optimum, starting again from the first whenever one improves. Moves are
  taken best first within batches of DESCENT_BATCH_MOVES (first improvement between batches). With a safety
  check, a move is taken only to a neighbour that passes it, and an unsafe start moves to a safe neighbour
  whatever its J.
* `swap_hill_climb`: first-improvement pairwise swaps in lexicographic order, the plainest climb there is;
  the default solver runs it too, so it can never do worse.
* `iterated_local_search`: from a local optimum, shuffle a window of the order (centred, mostly, where the
  mother waits or a UAV is skipped) and descend again; keep the better. Stops at a deadline, at a proven
  bound, or after a run of rounds without improvement.

J only ever rises, so every function returns something at least as good as its start.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import cast

import numpy as np

from planner.feasibility import FeasibilityTable, first_sample_at_or_after_epoch
from planner.moves import Moves, OrderWalk, block_moves, insertion_moves, reversal_moves, swap_moves
from planner.schedule import BatchEvaluator, ScheduleOutcome, ScheduleRules, check_sequence

SafetyCheck = Callable[[np.ndarray], bool]

# Neighbours evaluated per batch: large enough to amortise numpy's per-call cost, small enough that an
# improving move is taken without evaluating the whole neighbourhood of a large swarm first.
DESCENT_BATCH_MOVES = 32_768
# Each neighbourhood is limited to about this many moves, by the distance between the positions a move
# touches: full up to N of about 180 for insertions (2N^2 moves), and the nearest moves beyond.
NEIGHBOURHOOD_MOVES = 65_536
# With a safety check, at most this many improving neighbours are checked per move, best first: each
# check plans paths.
SAFETY_CHECKS_PER_MOVE = 20
# J values equal to within this are equal (they come from one formula; this absorbs a last bit).
OBJECTIVE_TOLERANCE = 1e-12


def earliest_window_order(table: FeasibilityTable) -> tuple[int, ...]:
    """UAV rows sorted by their first feasible sample at or after t_0 = 0; UAVs with none last; ties keep
    row order."""
    first = table.next_feasible(np.arange(table.uav_count), first_sample_at_or_after_epoch(table.times_s))
    return tuple(int(u) for u in np.argsort(first, kind="stable"))


def earliest_closing_order(rules: ScheduleRules) -> tuple[int, ...]:
    """The list schedule described in the module doc, as a sequence (UAVs it never recovers last, in row
    order). Their windows have all closed by then, so Eq. 7 recovers exactly the ones it chose."""
    table, transitions = rules.table, rules.transitions
    k_count = table.sample_count
    remaining = np.arange(table.uav_count)
    earliest = transitions.start_index
    order: list[int] = []
    while remaining.size and earliest < k_count:
        soonest = table.next_feasible(remaining, earliest)
        now = int(soonest.min())
        if now >= k_count:
            break
        ready = remaining[soonest == now]
        chosen = int(ready[np.argmin(table.run_last_through(ready, now))])  # first of equals: row order
        order.append(chosen)
        remaining = remaining[remaining != chosen]
        earliest = int(transitions.first_after[now])
    return tuple(order + sorted(int(u) for u in remaining))


@dataclass(frozen=True)
class LocalSearchResult:
    start_sequence: tuple[int, ...]
    start_objective: float
    sequence: tuple[int, ...]
    outcome: ScheduleOutcome  # evaluate_sequence of `sequence`
    moves: int  # improving moves taken
    evaluations: int  # neighbours evaluated
    runtime_s: float
    is_safe: bool | None = None  # the final sequence passed the safety check (None: no check given)

    @property
    def objective(self) -> float:
        return self.outcome.objective


class SafetyCache:
    """The caller's separation check, cached by recovered order (which alone fixes the paths)."""

    def __init__(self, is_sequence_safe: SafetyCheck):
        self._is_sequence_safe = is_sequence_safe
        self._cache: dict[tuple[int, ...], bool] = {}

    def __call__(self, sequence: np.ndarray, recovered_at_step: np.ndarray) -> bool:
        key = tuple(sequence[recovered_at_step].tolist())
        if key not in self._cache:
            self._cache[key] = bool(self._is_sequence_safe(sequence.copy()))
        return self._cache[key]


@dataclass
class SearchContext:
    """What every descent of one search shares: the evaluator, the neighbourhoods, the deadline and the bound."""

    rules: ScheduleRules
    neighbourhoods: tuple[Moves, ...]
    deadline: float = float("inf")  # time.perf_counter() value
    upper_bound: float = float("inf")  # stop once this is reached: nothing can be better
    safety: SafetyCache | None = None
    evaluations: int = 0

    @staticmethod
    def build(
        rules: ScheduleRules,
        deadline: float = float("inf"),
        upper_bound: float = float("inf"),
        is_sequence_safe: SafetyCheck | None = None,
    ) -> SearchContext:
        return SearchContext(
            rules,
            default_neighbourhoods(rules.uav_count),
            deadline,
            upper_bound,
            SafetyCache(is_sequence_safe) if is_sequence_safe is not None else None,
        )

    @property
    def evaluator(self) -> BatchEvaluator:
        return self.rules.batch

    def expired(self) -> bool:
        return time.perf_counter() >= self.deadline

    def proven(self, objective: float) -> bool:
        return objective >= self.upper_bound - OBJECTIVE_TOLERANCE


def default_neighbourhoods(uav_count: int, moves_per_neighbourhood: int = NEIGHBOURHOOD_MOVES) -> tuple[Moves, ...]:
    """Swaps, insertions, or-opt blocks and reversals, each limited to about moves_per_neighbourhood moves."""
    builders = ((swap_moves, 1), (insertion_moves, 2), (lambda n, d: block_moves(n, (2, 3), d), 4), (reversal_moves, 1))
    hoods = []
    for build, moves_per_pair in builders:
        # A move per (position, distance) pair and direction: N * d * moves_per_pair moves at distance <= d.
        distance = max(2, moves_per_neighbourhood // max(uav_count * moves_per_pair, 1))
        hoods.append(build(uav_count, None if distance >= uav_count else distance))
    return tuple(hood for hood in hoods if len(hood))


def _result(
    start: Sequence[int] | np.ndarray,
    start_objective: float,
    current: np.ndarray,
    moves: int,
    evaluations: int,
    started: float,
    context: SearchContext,
) -> LocalSearchResult:
    outcome = context.rules.evaluate(current)
    is_safe = None if context.safety is None else context.safety(current, outcome.recovered[current])
    return LocalSearchResult(
        tuple(int(u) for u in start),
        start_objective,
        outcome.sequence,
        outcome,
        moves,
        evaluations,
        time.perf_counter() - started,
        is_safe,
    )


def descend(
    rules: ScheduleRules,
    start: Sequence[int] | np.ndarray,
    context: SearchContext | None = None,
    is_sequence_safe: SafetyCheck | None = None,
) -> LocalSearchResult:
    """Variable neighbourhood descent from `start` (module doc).

    Parameters
    ----------
    rules : ScheduleRules
        The feasibility table, tau, alpha and beta.
    start : sequence of int
        A permutation of the UAV rows.
    context : SearchContext, optional
        Shared by the descents of one search: neighbourhoods, deadline, bound, safety check.
    is_sequence_safe : callable, optional
        With it (and no context), moves go only to safe neighbours, and from an unsafe start to the best safe
        neighbour whatever its J (safe before better).

    Returns
    -------
    LocalSearchResult
        The local optimum reached (never worse than the start), its outcome, and whether it passed the safety
        check (`is_safe`, None without one).

    Raises
    ------
    SequenceError
        If start is not a permutation of the rows.

    Examples
    --------
    >>> import numpy as np
    >>> from planner.feasibility import FeasibilityTable
    >>> mask = np.zeros((2, 60), dtype=bool); mask[0, :] = True; mask[1, 0:5] = True
    >>> descend(ScheduleRules(FeasibilityTable.from_mask(np.arange(60.0), mask), 10.0), (0, 1)).sequence
    (1, 0)
    """
    started = time.perf_counter()
    context = context or SearchContext.build(rules, is_sequence_safe=is_sequence_safe)
    current = check_sequence(start, rules.uav_count)
    walk = OrderWalk(context.evaluator, current)
    start_objective = walk.objective
    safe = context.safety is None or context.safety(current, _recovered_at_step(context, current))
    moves = evaluations = 0
    hood = 0
    while (
        hood < len(context.neighbourhoods) and not context.expired() and not (safe and context.proven(walk.objective))
    ):
        taken = _first_improving_batch(walk, context.neighbourhoods[hood], context, any_objective=not safe)
        evaluations += taken[1]
        if taken[0] is None:
            hood += 1
            continue
        walk = OrderWalk(context.evaluator, taken[0])
        safe = True
        moves += 1
        hood = 0
    context.evaluations += evaluations
    return _result(start, start_objective, walk.sequence, moves, evaluations, started, context)


def _recovered_at_step(context: SearchContext, sequence: np.ndarray) -> np.ndarray:
    # (The cast: numpy's stubs type indexing by an untyped array as Any.)
    return cast(np.ndarray, context.evaluator.evaluate(sequence[None, :]).recovered_at_step[0])


def _first_improving_batch(
    walk: OrderWalk, hood: Moves, context: SearchContext, any_objective: bool = False
) -> tuple[np.ndarray | None, int]:
    """The best acceptable improving neighbour (any neighbour, with any_objective) of the first batch that has
    one, and the neighbours evaluated."""
    evaluated = 0
    for lo in range(0, len(hood), DESCENT_BATCH_MOVES):
        batch = hood.take(np.arange(lo, min(lo + DESCENT_BATCH_MOVES, len(hood))))
        objective = walk.evaluate(batch)
        evaluated += len(batch)
        threshold = -np.inf if any_objective else walk.objective + OBJECTIVE_TOLERANCE
        improving = np.flatnonzero(objective > threshold)
        if improving.size:
            chosen = _best_acceptable(walk, batch, objective, improving, context)
            if chosen is not None:
                return chosen, evaluated
        if context.expired():
            break
    return None, evaluated


def _best_acceptable(
    walk: OrderWalk, batch: Moves, objective: np.ndarray, improving: np.ndarray, context: SearchContext
) -> np.ndarray | None:
    # Best J first; among equal J the earlier move, so the search is deterministic.
    ranked = improving[np.argsort(-objective[improving], kind="stable")]
    if context.safety is None:
        return batch.apply(walk.sequence, int(ranked[0]))
    for index in ranked[:SAFETY_CHECKS_PER_MOVE]:
        neighbour = batch.apply(walk.sequence, int(index))
        if context.safety(neighbour, _recovered_at_step(context, neighbour)):
            return neighbour
    return None


def swap_hill_climb(
    rules: ScheduleRules, start: Sequence[int] | np.ndarray, context: SearchContext | None = None
) -> LocalSearchResult:
    """First-improvement pairwise swaps: scan the pairs (i, j), i < j, in lexicographic order, make each
    improving swap at once and scan on from the next pair, until a whole scan improves nothing."""
    started = time.perf_counter()
    context = context or SearchContext.build(rules)
    walk = OrderWalk(context.evaluator, check_sequence(start, rules.uav_count))
    start_objective = walk.objective
    pairs = swap_moves(rules.uav_count)
    # swap_moves lists pairs by first position, then distance: the lexicographic order of (i, j).
    order = np.lexsort((pairs.last, pairs.first))
    pairs = pairs.take(order)
    moves = evaluations = 0
    position, improved_in_scan = 0, False
    while len(pairs) and not context.expired() and not context.proven(walk.objective):
        if position >= len(pairs):
            if not improved_in_scan:
                break
            position, improved_in_scan = 0, False
        batch_index = np.arange(position, min(position + DESCENT_BATCH_MOVES, len(pairs)))
        objective = walk.evaluate(pairs.take(batch_index))
        evaluations += batch_index.size
        improving = np.flatnonzero(objective > walk.objective + OBJECTIVE_TOLERANCE)
        if improving.size == 0:
            position = int(batch_index[-1]) + 1
            continue
        move = int(batch_index[improving[0]])
        walk = OrderWalk(context.evaluator, pairs.apply(walk.sequence, move))
        moves += 1
        improved_in_scan = True
        position = move + 1
    context.evaluations += evaluations
    return _result(start, start_objective, walk.sequence, moves, evaluations, started, context)


def _waiting_positions(walk: OrderWalk, minimum_step: int) -> np.ndarray:
    """Positions where the mother waits (the state jumps by more than one service time) or a UAV is skipped:
    where a better order can gain."""
    states = walk.states
    start = walk.evaluator.start_state
    previous, following = states[:-1], states[1:]
    skipped = previous == following
    recovered = ~skipped & (previous != start)
    waited = np.zeros_like(skipped)
    waited[recovered] = following[recovered] - previous[recovered] > minimum_step
    return np.flatnonzero(skipped | waited)


def iterated_local_search(
    rules: ScheduleRules,
    start: LocalSearchResult,
    rng: np.random.Generator,
    context: SearchContext | None = None,
    max_stale_rounds: int = 40,
    on_local_optimum: Callable[[LocalSearchResult], object] | None = None,
) -> LocalSearchResult:
    """Perturb and descend from `start` (a local optimum) until the deadline, the bound, or max_stale_rounds
    rounds in a row without a strictly better J. Equal J is accepted, so the search drifts along plateaus.
    `on_local_optimum` sees every local optimum reached (the caller keeps candidates for the separation check)."""
    context = context or SearchContext.build(rules)
    table = rules.table
    n = table.uav_count
    best = start
    if n < 3:
        return best
    transitions = context.evaluator.transitions
    # One service time in samples (at the route's start), to tell waiting from back-to-back recoveries.
    service_steps = int(transitions.first_after[0]) if table.sample_count else 1
    stale = 0
    while stale < max_stale_rounds and not context.expired() and not context.proven(best.objective):
        sequence = np.array(best.sequence)
        walk = OrderWalk(context.evaluator, sequence)
        hot = _waiting_positions(walk, service_steps)
        width = int(rng.integers(3, min(12, n) + 1))
        centre = int(rng.choice(hot)) if hot.size and rng.random() < 0.7 else int(rng.integers(n))
        first = min(max(centre - width // 2, 0), n - width)
        sequence[first : first + width] = rng.permutation(sequence[first : first + width])
        local = descend(rules, sequence, context)
        if on_local_optimum is not None:
            on_local_optimum(local)
        if local.objective > best.objective + OBJECTIVE_TOLERANCE:
            best, stale = local, 0
        else:
            stale += 1
            if local.objective >= best.objective - OBJECTIVE_TOLERANCE and (context.safety is None or local.is_safe):
                best = local
    return best
