"""The default search for several mothers above the exact solver's limit: anytime, and proven where it can.

A solution is, per mother, the sequence of the UAVs she recovers (every UAV in it is recovered), and the pool of
the UAVs nobody recovers, whose windows have closed on every route by each mother's last threshold (the forced
rule across mothers, planner.fleet_schedule). Every neighbour keeps both: a move that would make a mother skip
a UAV, or leave a pool UAV recoverable, is not taken.

1. The bound: planner.fleet_bounds.fleet_upper_bound. The search stops the moment an answer reaches it.
2. The start: a list schedule over the mothers. Whenever a mother can make a recovery, the one that can make it
   soonest takes, of the UAVs she can recover then, the one whose current window closes first (earliest
   deadline first); until no mother can recover anyone left.
3. Descent over, in this order: relocating a UAV to another mother (at the positions where it first fits in
   her order, and near her order's end), exchanging two UAVs between mothers, recovering a pool UAV, leaving a
   UAV out (when it may be), and each mother's own order (planner.moves: swaps, insertions, or-opt, 2-opt).
   Every neighbour is evaluated incrementally (planner.moves.OrderWalk) and J computed for the whole fleet;
   the best improving neighbour of the first batch that has one is taken.
4. Iterated local search: relocate a few UAVs of the mother who finishes last to other mothers, descend again,
   keep the better; until the bound, a run of rounds without improvement, or the time limit.

Separation is not checked here: every local optimum is kept, so that planner.fleet_solve can try the best
distinct schedules in turn. Same seed, same answer, unless the time limit cuts the search short.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from planner.fleet_bounds import fleet_upper_bound
from planner.fleet_schedule import FleetOutcome, FleetRules, fleet_objective_value, weighted_service_s
from planner.local_search import DESCENT_BATCH_MOVES, OBJECTIVE_TOLERANCE, default_neighbourhoods
from planner.moves import Moves, OrderWalk
from planner.result import SolverStatus

# Positions tried around where a UAV first fits in another mother's order, and at her order's end.
FIT_REACH = 3
# Iterated local search: rounds without a better J before it stops (plus one per 10 UAVs), and how many UAVs a
# perturbation relocates.
STALE_ROUNDS = 30
PERTURB_UAVS = (2, 6)
# Neighbours that make a mother skip a UAV are built and checked (is the UAV then closed everywhere?) at most this
# many per batch, best first.
UNCLEAN_CHECKS = 8


@dataclass(frozen=True)
class FleetSearchResult:
    candidates: tuple[FleetOutcome, ...]  # distinct admissible schedules, best J first
    method: str  # "ls" (the descent from the start) or "ils"
    status: SolverStatus
    upper_bound: float
    time_limited: bool
    runtime_s: float

    @property
    def best(self) -> FleetOutcome:
        return self.candidates[0]


@dataclass
class _Solution:
    """Sequences of recovered UAVs per mother and the pool, with their walks and what J needs."""

    walks: list[OrderWalk]
    pool: np.ndarray  # sorted UAV rows nobody recovers
    counts: np.ndarray  # (M,)
    completions: np.ndarray  # (M,) s, 0 for a mother who recovers nobody
    thresholds: np.ndarray  # (M,) first sample each can use after her last recovery
    pool_last: np.ndarray  # (M,) latest last-feasible sample of a pool UAV on each route (-1: none)
    objective: float

    @property
    def key(self) -> tuple[tuple[int, ...], ...]:
        return tuple(tuple(walk.sequence.tolist()) for walk in self.walks)


class _FleetSearch:
    """The neighbourhoods and descent of one search (module doc)."""

    def __init__(self, rules: FleetRules, deadline: float, upper_bound: float):
        self.rules = rules
        self.deadline = deadline
        self.upper_bound = upper_bound
        self.mother_count, self.uav_count = rules.mother_count, rules.uav_count
        self.evaluators = [mother.batch for mother in rules.mothers]
        self.last = np.stack([mother.table.last_feasible_index for mother in rules.mothers])  # (M, N)
        self.first = np.stack([mother.transitions.first_feasible(mother.table) for mother in rules.mothers])
        self.completion_by_state = [np.append(m.transitions.completion_time_s, 0.0) for m in rules.mothers]
        self.threshold_by_state = [m.transitions.threshold_by_state for m in rules.mothers]
        self.taus = rules.service_times_s
        self._hoods: dict[int, tuple[Moves, ...]] = {}
        self.evaluations = 0

    # ------------------------------------------------------------------ solutions

    def expired(self) -> bool:
        return time.perf_counter() >= self.deadline

    def proven(self, objective: float) -> bool:
        return objective >= self.upper_bound - OBJECTIVE_TOLERANCE

    def objective(self, counts: np.ndarray, completions: np.ndarray) -> np.ndarray:
        """J of (B, M) counts and completions."""
        return np.asarray(
            fleet_objective_value(
                counts.sum(axis=-1),
                weighted_service_s(counts, self.taus),
                completions.max(axis=-1),
                self.uav_count,
                self.mother_count,
                self.rules.alpha,
                self.rules.beta,
            )
        )

    def solution(self, sequences: list[np.ndarray], pool: np.ndarray) -> _Solution:
        walks = [
            OrderWalk.stepped(ev, np.asarray(seq, dtype=np.int64))
            for ev, seq in zip(self.evaluators, sequences, strict=True)
        ]
        states = np.array([walk.states[-1] for walk in walks])
        counts = np.array([walk.recovered_count for walk in walks], dtype=np.int64)
        completions = np.array([self.completion_by_state[m][states[m]] for m in range(self.mother_count)])
        thresholds = np.array([self.threshold_by_state[m][states[m]] for m in range(self.mother_count)])
        pool = np.sort(np.asarray(pool, dtype=np.int64))
        pool_last = self.last[:, pool].max(axis=1) if pool.size else np.full(self.mother_count, -1, dtype=np.int64)
        objective = float(self.objective(counts[None, :], completions[None, :])[0])
        return _Solution(walks, pool, counts, completions, thresholds, pool_last, objective)

    def outcome(self, solution: _Solution) -> FleetOutcome:
        sequences = [walk.sequence.tolist() for walk in solution.walks]
        sequences[0] = sequences[0] + solution.pool.tolist()  # skipped: their windows have closed
        return self.rules.evaluate(sequences)

    # ------------------------------------------------------------------ the start

    def list_schedule(self) -> _Solution:
        """Module doc, step 2."""
        remaining = np.arange(self.uav_count)
        thresholds = [int(m.transitions.start_index) for m in self.rules.mothers]
        sequences: list[list[int]] = [[] for _ in range(self.mother_count)]
        while remaining.size:
            best: tuple[float, float, int, int, int] | None = None  # (time, deadline, mother, uav, sample)
            for index, mother in enumerate(self.rules.mothers):
                table = mother.table
                soonest = table.next_feasible(remaining, thresholds[index])
                feasible = soonest < table.sample_count
                if not feasible.any():
                    continue
                now = int(soonest[feasible].min())
                ready = remaining[soonest == now]
                closes = table.times_s[table.run_last_through(ready, now)]
                pick = int(np.argmin(closes))  # first of equals: row order
                option = (float(table.times_s[now]), float(closes[pick]), index, int(ready[pick]), now)
                if best is None or option[:2] < best[:2]:
                    best = option
            if best is None:
                break
            _, _, index, uav, sample = best
            sequences[index].append(uav)
            thresholds[index] = int(self.rules.mothers[index].transitions.first_after[sample])
            remaining = remaining[remaining != uav]
        return self.solution([np.array(seq, dtype=np.int64) for seq in sequences], remaining)

    # ------------------------------------------------------------------ neighbourhoods

    def _fit_positions(self, solution: _Solution, mother: int, uavs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(UAV, position) pairs: where each UAV first fits in the mother's order (+- FIT_REACH), and near her
        order's end; only UAVs with a window on her route."""
        walk = solution.walks[mother]
        n = walk.sequence.size
        if not uavs.size:
            return uavs, uavs
        # Every UAV in a solution's sequence is recovered, so the states after each step increase.
        fit = np.searchsorted(walk.states[1:], self.first[mother, uavs], side="left")
        near = np.clip(fit[:, None] + np.arange(-FIT_REACH, FIT_REACH + 1)[None, :], 0, n)
        tail = np.broadcast_to(np.clip(n - np.arange(FIT_REACH + 1), 0, n)[None, :], (uavs.size, FIT_REACH + 1))
        positions = np.concatenate((near, tail), axis=1)
        pairs = np.unique(np.stack((np.repeat(uavs, positions.shape[1]), positions.ravel())), axis=1)
        reachable = self.first[mother, pairs[0]] < self.rules.mothers[mother].table.sample_count
        return pairs[0][reachable], pairs[1][reachable]

    def _fleet_values(
        self,
        solution: _Solution,
        changes: list[tuple[int, np.ndarray, np.ndarray]],
        pool_last: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """J and admissibility (the pool stays closed) of a batch in which each (mother, count, final state)
        replaces that mother's; pool_last is the (B, M) pool after each move (default: unchanged)."""
        size = changes[0][1].size
        counts = np.repeat(solution.counts[None, :], size, axis=0)
        completions = np.repeat(solution.completions[None, :], size, axis=0)
        thresholds = np.repeat(solution.thresholds[None, :], size, axis=0)
        for mother, count, state in changes:
            counts[:, mother] = count
            completions[:, mother] = self.completion_by_state[mother][state]
            thresholds[:, mother] = self.threshold_by_state[mother][state]
        last = (
            np.broadcast_to(solution.pool_last[None, :], (size, self.mother_count)) if pool_last is None else pool_last
        )
        self.evaluations += size
        return self.objective(counts, completions), np.all(last < thresholds, axis=1)

    def _sequences(self, solution: _Solution) -> list[np.ndarray]:
        return [walk.sequence.copy() for walk in solution.walks]

    def _relocation_batch(self, solution: _Solution, source: int, target: int) -> _Batch:
        """Each UAV of `source` moved to `target`, at its fit positions."""
        walk_s, walk_t = solution.walks[source], solution.walks[target]
        n_s, n_t = walk_s.sequence.size, walk_t.sequence.size
        uavs, insert_at = self._fit_positions(solution, target, walk_s.sequence)
        if not uavs.size:
            return _Batch.empty()
        positions = np.arange(n_s)
        count_s, state_s = walk_s.final_after_edits(positions, np.full(n_s, -1), positions + 1)
        position_of = np.empty(self.uav_count, dtype=np.int64)
        position_of[walk_s.sequence] = positions
        origin = position_of[uavs]
        count_t, state_t = walk_t.final_after_edits(insert_at, uavs, insert_at)
        values, admissible = self._fleet_values(
            solution, [(source, count_s[origin], state_s[origin]), (target, count_t, state_t)]
        )
        clean = (count_s[origin] == n_s - 1) & (count_t == n_t + 1)

        def make(index: int) -> _Solution | None:
            sequences = self._sequences(solution)
            sequences[source] = np.delete(sequences[source], origin[index])
            sequences[target] = np.insert(sequences[target], insert_at[index], uavs[index])
            return self.normalized(sequences, solution.pool)

        return _Batch(np.where(admissible, values, -np.inf), clean, make)

    def _exchange_batch(self, solution: _Solution, source: int, target: int) -> _Batch:
        """Each UAV u of `source` exchanged with a UAV of `target` near where u first fits in her order."""
        walk_s, walk_t = solution.walks[source], solution.walks[target]
        n_s, n_t = walk_s.sequence.size, walk_t.sequence.size
        uavs, at = self._fit_positions(solution, target, walk_s.sequence)
        keep = at < n_t
        uavs, at = uavs[keep], at[keep]
        if not uavs.size:
            return _Batch.empty()
        others = walk_t.sequence[at]
        # The other UAV must have a window on the source's route.
        keep = self.first[source, others] < self.rules.mothers[source].table.sample_count
        uavs, at, others = uavs[keep], at[keep], others[keep]
        if not uavs.size:
            return _Batch.empty()
        position_of = np.empty(self.uav_count, dtype=np.int64)
        position_of[walk_s.sequence] = np.arange(n_s)
        origin = position_of[uavs]
        count_s, state_s = walk_s.final_after_edits(origin, others, origin + 1)
        count_t, state_t = walk_t.final_after_edits(at, uavs, at + 1)
        values, admissible = self._fleet_values(solution, [(source, count_s, state_s), (target, count_t, state_t)])
        clean = (count_s == n_s) & (count_t == n_t)

        def make(index: int) -> _Solution | None:
            sequences = self._sequences(solution)
            sequences[source][origin[index]] = others[index]
            sequences[target][at[index]] = uavs[index]
            return self.normalized(sequences, solution.pool)

        return _Batch(np.where(admissible, values, -np.inf), clean, make)

    def _pool_batch(self, solution: _Solution, target: int) -> _Batch:
        """Each pool UAV recovered by `target`, at its fit positions."""
        walk_t = solution.walks[target]
        n_t = walk_t.sequence.size
        uavs, insert_at = self._fit_positions(solution, target, solution.pool)
        if not uavs.size:
            return _Batch.empty()
        count_t, state_t = walk_t.final_after_edits(insert_at, uavs, insert_at)
        pool_last = np.stack([self._pool_last_without(solution, int(u)) for u in uavs])
        values, admissible = self._fleet_values(solution, [(target, count_t, state_t)], pool_last)
        clean = count_t == n_t + 1

        def make(index: int) -> _Solution | None:
            sequences = self._sequences(solution)
            sequences[target] = np.insert(sequences[target], insert_at[index], uavs[index])
            return self.normalized(sequences, solution.pool[solution.pool != uavs[index]])

        return _Batch(np.where(admissible, values, -np.inf), clean, make)

    def _pool_last_without(self, solution: _Solution, uav: int) -> np.ndarray:
        rest = solution.pool[solution.pool != uav]
        return self.last[:, rest].max(axis=1) if rest.size else np.full(self.mother_count, -1, dtype=np.int64)

    def _drop_batch(self, solution: _Solution, source: int) -> _Batch:
        """Each UAV of `source` left out, where its windows on every route then close in time."""
        walk_s = solution.walks[source]
        n_s = walk_s.sequence.size
        if not n_s:
            return _Batch.empty()
        positions = np.arange(n_s)
        count_s, state_s = walk_s.final_after_edits(positions, np.full(n_s, -1), positions + 1)
        pool_last = np.maximum(solution.pool_last[None, :], self.last[:, walk_s.sequence].T)
        values, admissible = self._fleet_values(solution, [(source, count_s, state_s)], pool_last)
        clean = count_s == n_s - 1

        def make(index: int) -> _Solution | None:
            sequences = self._sequences(solution)
            dropped = sequences[source][index]
            sequences[source] = np.delete(sequences[source], index)
            return self.normalized(sequences, np.append(solution.pool, dropped))

        return _Batch(np.where(admissible, values, -np.inf), clean, make)

    def _own_order(self, solution: _Solution, mother: int, threshold: float) -> _Solution | None:
        """The best improving move of one mother's own order, batch by batch (planner.moves)."""
        walk = solution.walks[mother]
        n = walk.sequence.size
        if n < 2:
            return None
        if n not in self._hoods:
            self._hoods[n] = default_neighbourhoods(n)
        for hood in self._hoods[n]:
            for lo in range(0, len(hood), DESCENT_BATCH_MOVES):
                batch = hood.take(np.arange(lo, min(lo + DESCENT_BATCH_MOVES, len(hood))))
                count, state = walk.final_after_moves(batch)
                values, admissible = self._fleet_values(solution, [(mother, count, state)])

                def make(index: int, batch: Moves = batch) -> _Solution | None:
                    sequences = self._sequences(solution)
                    sequences[mother] = batch.apply(walk.sequence, index)
                    return self.normalized(sequences, solution.pool)

                found = self._take(_Batch(np.where(admissible, values, -np.inf), count == n, make), threshold)
                if found is not None or self.expired():
                    return found
        return None

    def best_move(self, solution: _Solution) -> _Solution | None:
        """The best improving neighbour of the first neighbourhood (in the module doc's order) that has one."""
        threshold = solution.objective + OBJECTIVE_TOLERANCE
        mothers = np.argsort(-solution.completions, kind="stable").tolist()  # who finishes last first
        batches: list[Callable[[], _Batch]] = [
            *(
                (lambda s=source, t=target: self._relocation_batch(solution, s, t))
                for source in mothers
                for target in mothers
                if target != source
            ),
            *(
                (lambda s=source, t=target: self._exchange_batch(solution, s, t))
                for source in mothers
                for target in mothers
                if target != source
            ),
            *((lambda t=target: self._pool_batch(solution, t)) for target in mothers if solution.pool.size),
            *((lambda s=source: self._drop_batch(solution, s)) for source in mothers),
        ]
        for build in batches:
            found = self._take(build(), threshold)
            if found is not None or self.expired():
                return found
        for mother in mothers:
            found = self._own_order(solution, mother, threshold)
            if found is not None or self.expired():
                return found
        return None

    def _take(self, batch: _Batch, threshold: float) -> _Solution | None:
        """The best neighbour above threshold: a clean one as evaluated, or one that makes a mother skip UAVs
        that may then be left out (at most UNCLEAN_CHECKS of those are built and checked per batch)."""
        above = np.flatnonzero(batch.values > threshold)
        checked = 0
        for index in above[np.argsort(-batch.values[above], kind="stable")].tolist():
            if not batch.clean[index]:
                if checked >= UNCLEAN_CHECKS:
                    continue
                checked += 1
            found = batch.make(index)
            if found is not None and found.objective > threshold:
                return found
        return None

    def normalized(self, sequences: list[np.ndarray], pool: np.ndarray) -> _Solution | None:
        """The solution of these sequences, the UAVs they skip handed to the mother (and position) where they fit
        best, or else left out; None when a UAV left out could still be recovered by some mother (the forced rule
        across mothers). Handing a skipped UAV on is what lets one move recover another UAV at the price of
        re-placing a third (an ejection chain of one link)."""
        solution = self.solution(sequences, pool)
        skipped = [walk.states[1:] == walk.states[:-1] for walk in solution.walks]
        if any(mask.any() for mask in skipped):
            ejected = np.concatenate([walk.sequence[mask] for walk, mask in zip(solution.walks, skipped, strict=True)])
            solution = self.solution(
                [walk.sequence[~mask] for walk, mask in zip(solution.walks, skipped, strict=True)], solution.pool
            )
            for uav in ejected.tolist():
                placed = self._best_insertion(solution, uav)
                solution = (
                    placed
                    if placed is not None
                    else self.solution([walk.sequence for walk in solution.walks], np.append(solution.pool, uav))
                )
        return solution if bool(np.all(solution.pool_last < solution.thresholds)) else None

    def _best_insertion(self, solution: _Solution, uav: int) -> _Solution | None:
        """The best clean admissible solution with `uav` (in no sequence and not in the pool) inserted into some
        mother's order where it fits; None if there is none."""
        best_value, best = -np.inf, None
        for mother in range(self.mother_count):
            uavs, at = self._fit_positions(solution, mother, np.array([uav], dtype=np.int64))
            if not uavs.size:
                continue
            walk = solution.walks[mother]
            count, state = walk.final_after_edits(at, uavs, at)
            values, admissible = self._fleet_values(solution, [(mother, count, state)])
            values = np.where(admissible & (count == walk.sequence.size + 1), values, -np.inf)
            index = int(np.argmax(values))
            if values[index] > best_value:
                best_value, best = float(values[index]), (mother, int(at[index]))
        if best is None:
            return None
        sequences = self._sequences(solution)
        sequences[best[0]] = np.insert(sequences[best[0]], best[1], uav)
        return self.solution(sequences, solution.pool)

    def descend(self, solution: _Solution) -> _Solution:
        while not self.expired() and not self.proven(solution.objective):
            better = self.best_move(solution)
            if better is None:
                break
            solution = better
        return solution

    # ------------------------------------------------------------------ iterated local search

    def perturb(self, solution: _Solution, rng: np.random.Generator) -> _Solution:
        """A few random changes: recover a left-out UAV where it fits (displacing whom it must); relocate a UAV of
        the mother who finishes last (or of a random one) to another mother, at a random one of the positions
        where it first fits; or shuffle a window of one mother's order. A change that would leave a recoverable
        UAV out is not made."""
        count = int(rng.integers(PERTURB_UAVS[0], PERTURB_UAVS[1] + 1))
        for _ in range(count):
            if solution.pool.size and rng.random() < 0.2:
                # Recover a left-out UAV somewhere it fits, whatever it displaces (handed on, or left out).
                uav = int(solution.pool[int(rng.integers(solution.pool.size))])
                mother = int(rng.integers(self.mother_count))
                uavs, positions = self._fit_positions(solution, mother, np.array([uav]))
                if not uavs.size:
                    continue
                sequences = self._sequences(solution)
                at = int(positions[int(rng.integers(positions.size))])
                sequences[mother] = np.insert(sequences[mother], at, uav)
                moved = self.normalized(sequences, solution.pool[solution.pool != uav])
            elif self.mother_count < 2 or rng.random() < 0.3:
                mother = int(rng.integers(self.mother_count))
                sequence = solution.walks[mother].sequence
                if sequence.size < 3:
                    continue
                width = int(rng.integers(3, min(8, sequence.size) + 1))
                first = int(rng.integers(0, sequence.size - width + 1))
                sequences = self._sequences(solution)
                sequences[mother][first : first + width] = rng.permutation(sequences[mother][first : first + width])
                moved = self.normalized(sequences, solution.pool)
            else:
                source = (
                    int(np.argmax(solution.completions)) if rng.random() < 0.7 else int(rng.integers(self.mother_count))
                )
                others = [m for m in range(self.mother_count) if m != source]
                target = others[int(rng.integers(len(others)))]
                sequence = solution.walks[source].sequence
                if not sequence.size:
                    continue
                uav = int(sequence[int(rng.integers(sequence.size))])
                uavs, positions = self._fit_positions(solution, target, np.array([uav]))
                if not uavs.size:
                    continue
                sequences = self._sequences(solution)
                sequences[source] = sequences[source][sequences[source] != uav]
                at = int(positions[int(rng.integers(positions.size))])
                sequences[target] = np.insert(sequences[target], at, uav)
                moved = self.normalized(sequences, solution.pool)
            if moved is not None:
                solution = moved
        return solution

    def is_clean(self, solution: _Solution) -> bool:
        """Every UAV in a sequence is recovered, and the pool is closed on every route."""
        lengths = np.array([walk.sequence.size for walk in solution.walks])
        return bool(np.all(solution.counts == lengths) and np.all(solution.pool_last < solution.thresholds))


@dataclass(frozen=True)
class _Batch:
    values: np.ndarray  # J of each neighbour, -inf where a pool UAV would become recoverable
    clean: np.ndarray  # (bool) the neighbour recovers every UAV in its sequences
    make: Callable[[int], _Solution | None]  # the neighbour, with UAVs it skips in the pool; None if not admissible

    @staticmethod
    def empty() -> _Batch:
        return _Batch(np.empty(0), np.empty(0, dtype=bool), _no_neighbour)


def _no_neighbour(index: int) -> _Solution | None:
    raise IndexError(f"an empty batch has no neighbour {index}")


class _Kept:
    """The best distinct solutions seen, by who each mother recovers in which order."""

    def __init__(self, capacity: int):
        self._capacity = capacity
        self._by_key: dict[tuple[tuple[int, ...], ...], tuple[_Solution, str]] = {}

    def add(self, solution: _Solution, method: str) -> None:
        if solution.key not in self._by_key:
            self._by_key[solution.key] = (solution, method)
            if len(self._by_key) > 2 * self._capacity:
                self._by_key = dict(self.ranked())

    def ranked(self) -> list[tuple[tuple[tuple[int, ...], ...], tuple[_Solution, str]]]:
        # Best J first; among equals the one found first (insertion order; the sort is stable).
        return sorted(self._by_key.items(), key=lambda item: -item[1][0].objective)[: self._capacity]


def search_fleet(rules: FleetRules, seed: int, time_limit_s: float, candidates: int = 40) -> FleetSearchResult:
    """The pipeline of the module doc.

    Parameters
    ----------
    rules : FleetRules
        One table and service time per mother, alpha and beta.
    seed : int
        Seeds the perturbations: same seed, same answer (unless time-limited).
    time_limit_s : float
        The search stops there with the best schedules found so far.
    candidates : int
        How many distinct schedules to keep, best first, for the separation check.

    Returns
    -------
    FleetSearchResult
        The candidates best first, the proven bound, and OPTIMAL when the best reaches it.

    Examples
    --------
    >>> from planner.feasibility import FeasibilityTable
    >>> from planner.schedule import ScheduleRules
    >>> times = np.arange(300.0)
    >>> table = FeasibilityTable.from_mask(times, np.ones((4, 300), dtype=bool))
    >>> result = search_fleet(FleetRules((ScheduleRules(table, 20.0), ScheduleRules(table, 20.0))), 0, 5.0)
    >>> result.status.value, [m.recovered_count for m in result.best.mothers], result.best.completion_time_s
    ('optimal', [2, 2], 40.0)
    """
    started = time.perf_counter()
    bound = fleet_upper_bound(rules)
    search = _FleetSearch(rules, started + time_limit_s, bound)
    kept = _Kept(candidates)
    rng = np.random.default_rng(seed)
    current = search.descend(search.list_schedule())
    kept.add(current, "ls")
    best = current
    stale, stale_limit = 0, STALE_ROUNDS + rules.uav_count // 10
    while stale < stale_limit and not search.expired() and not search.proven(best.objective):
        local = search.descend(search.perturb(best, rng))
        kept.add(local, "ils")
        if local.objective > best.objective + OBJECTIVE_TOLERANCE:
            best, stale = local, 0
        else:
            stale += 1
            if local.objective >= best.objective - OBJECTIVE_TOLERANCE:
                best = local  # drift along plateaus
    ranked = kept.ranked()
    outcomes = [search.outcome(solution) for _, (solution, _) in ranked]
    top = outcomes[0]
    if top.recovered_count == 0:
        status = SolverStatus.INFEASIBLE
    else:
        status = SolverStatus.OPTIMAL if top.objective >= bound - OBJECTIVE_TOLERANCE else SolverStatus.FEASIBLE
    return FleetSearchResult(
        tuple(outcomes),
        ranked[0][1][1],
        status,
        max(bound, top.objective),
        search.expired() and status is not SolverStatus.OPTIMAL,
        time.perf_counter() - started,
    )
