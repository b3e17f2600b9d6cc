"""The paper's genetic algorithm for the recovery order (Section 4.1, Table 5), vectorised with numpy.

Chromosome: a permutation of the N UAV rows. Each generation: evaluate J (Eq. 10) for the whole population
at once, keep the Ne best as elites, pick parents by roulette wheel, cross pairs with OX1 with
probability Pc, and give every gene of every child an exchange (swap) mutation with probability Pm.
Stop after Ng generations, or earlier once the best J reaches a proven upper bound (e.g. from
planner.exact).

Choices the paper leaves open, made here and kept fixed:

* Roulette weights are max(fitness, 0): an individual is drawn with probability J / sum J. When every
  weight is zero (nobody recovers anyone, or everything left is penalised) parents are drawn uniformly
  among individuals not known to be unsafe, or among all if every one is. A -1 ("death penalty")
  individual therefore never becomes a parent while anything else can.
* Death penalty: the separation check is expensive, so it is applied only to candidates about to enter
  the elite set. The population is walked best first; each candidate is checked (the answer is cached by
  its recovered order, which alone determines the paths) until Ne safe ones are found (at least one, so
  the returned best is always a checked one), and every unsafe
  one met on the way gets fitness -1. Candidates below the elites are never checked: they can only be
  parents, and any child good enough to matter is checked when it reaches the elite set. At most
  `safety_checks_per_generation` new checks are made per generation; if the budget runs out, the
  generation keeps fewer elites.
* Children per generation: Np - Ne, made in pairs (both OX1 children of a pair), the last one dropped
  when Np - Ne is odd. Elites are copied unmutated.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import cast

import numpy as np

from planner.errors import PlannerError
from planner.result import SolverStatus
from planner.schedule import ScheduleOutcome, ScheduleRules

DEATH_PENALTY_FITNESS = -1.0
# J values are compared with the exact solver's bound, computed by the same formula; the tolerance only
# absorbs a last-bit difference should one ever appear.
UPPER_BOUND_TOLERANCE = 1e-12

SafetyCheck = Callable[[np.ndarray], bool]


class GaSettingsError(PlannerError, ValueError):
    """A GA setting is out of range."""


@dataclass(frozen=True, slots=True)
class GaSettings:
    """Table 5 of the paper by default."""

    generations: int = 3000  # Ng
    population: int = 100  # Np
    elite: int = 3  # Ne
    crossover_probability: float = 0.95  # Pc, per parent pair
    mutation_probability: float = 0.01  # Pm, per gene
    safety_checks_per_generation: int = 20

    def __post_init__(self) -> None:
        for name in ("generations", "population"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise GaSettingsError(f"GaSettings.{name} must be a positive integer, got {value!r}")
        if not isinstance(self.elite, int) or not 0 <= self.elite < self.population:
            raise GaSettingsError(f"GaSettings.elite must be an integer in [0, population), got {self.elite!r}")
        for name in ("crossover_probability", "mutation_probability"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and 0.0 <= value <= 1.0):
                raise GaSettingsError(f"GaSettings.{name} must be in [0, 1], got {value!r}")
        if not isinstance(self.safety_checks_per_generation, int) or self.safety_checks_per_generation < 1:
            raise GaSettingsError("GaSettings.safety_checks_per_generation must be a positive integer")


# ---- operators: small pure functions, the Generator injected -------------------------------------------


class OrderCrossover:
    """OX1 (Davis' order crossover) on permutations of 0..N-1, vectorised over rows.

    The child keeps segment_parents[lo..hi] in place and fills the other positions, starting after hi
    and wrapping, with the remaining genes in the order they appear in order_parents read from hi+1
    (as in Eiben & Smith and DEAP's cxOrdered). No sort and no Python loop: the k-th gene of
    order_parents (read from hi+1) that is outside the segment goes to position (hi + 1 + k) mod N.
    Everything that depends only on the cut pair (rotations, masks) is tabulated once per N here,
    because with ~100 rows a numpy call costs more than the work it does.
    """

    def __init__(self, gene_count: int):
        n = gene_count
        self.gene_count = n
        wrap = (np.arange(2 * n) % n)[np.add.outer(np.arange(n + 1), np.arange(n))]  # (s+j) mod n
        lo, hi = np.triu_indices(n, k=1)  # every cut pair lo < hi
        self._pair_lo, self._pair_hi = lo, hi
        self._pair_of = np.full((max(n, 1), max(n, 1)), -1, dtype=np.intp)
        self._pair_of[lo, hi] = np.arange(lo.size)
        self._whole_pair = int(self._pair_of[0, n - 1]) if n >= 2 else -1
        # Per pair: how many positions lie outside [lo, hi]; for child position p, its rank in the
        # filling order, (p - hi - 1) mod n (the segment ranks last); whether p is outside; and the
        # positions of order_parents read from hi+1 round.
        self._fill_count = n - 1 - (hi - lo)
        self._fill_rank = wrap[n - 1 - hi]
        self._outside = self._fill_rank < self._fill_count[:, None]
        self._read_positions = wrap[(hi + 1) % max(n, 1)] if n else wrap[:0]
        self._row_start_memo = np.empty((0, 1), dtype=np.intp)

    def _row_start(self, rows: int) -> np.ndarray:
        """(rows, 1) flat index of each row's first gene; kept, since the GA asks for the same size."""
        if self._row_start_memo.shape[0] != rows:
            self._row_start_memo = (np.arange(rows) * self.gene_count)[:, None]
        return self._row_start_memo

    def draw_cut_points(self, rng: np.random.Generator, count: int) -> tuple[np.ndarray, np.ndarray]:
        """Two distinct cut positions per row, uniformly, sorted; the segment is [lo, hi] inclusive."""
        pair = self._draw_pairs(rng, count)
        return self._pair_lo[pair], self._pair_hi[pair]

    def _draw_pairs(self, rng: np.random.Generator, count: int) -> np.ndarray:
        return (rng.random(count) * self._pair_lo.size).astype(np.intp)

    def __call__(
        self, segment_parents: np.ndarray, order_parents: np.ndarray, cut_lo: np.ndarray, cut_hi: np.ndarray
    ) -> np.ndarray:
        pair = self._pair_of[np.asarray(cut_lo), np.asarray(cut_hi)]
        if np.any(pair < 0):
            raise ValueError("OX1 cut points must satisfy 0 <= lo < hi < N")
        return self._cross(segment_parents, order_parents, pair)

    def _cross(self, segment_parents: np.ndarray, order_parents: np.ndarray, pair: np.ndarray) -> np.ndarray:
        m, n = segment_parents.shape
        row_start = self._row_start(m)
        fill_count = self._fill_count.take(pair)
        fill_rank = self._fill_rank.take(pair, axis=0)
        outside_positions = self._outside.take(pair, axis=0)
        gene_outside = np.empty(m * n, dtype=bool)
        gene_outside[row_start + segment_parents] = outside_positions
        read_order = order_parents.ravel().take(row_start + self._read_positions.take(pair, axis=0))
        fill_genes = read_order.ravel().compress(gene_outside.take(row_start + read_order).ravel())  # all rows
        fill_start = np.cumsum(fill_count) - fill_count
        # Segment positions index past their row's fill genes (into the next row or the padding);
        # the segment itself replaces them.
        filled = np.append(fill_genes, np.zeros(n, dtype=fill_genes.dtype)).take(fill_start[:, None] + fill_rank)
        return np.where(outside_positions, filled, segment_parents)

    def crossover_pairs(
        self, rng: np.random.Generator, population: np.ndarray, parent_rows: np.ndarray, probability: float
    ) -> np.ndarray:
        """Pair parent_rows[p] with parent_rows[P + p] (2P rows). With probability Pc a pair is crossed
        and yields both OX1 children (same cut points), otherwise copies of its parents. Returns (2P, N):
        row p keeps the first parent's segment, row P + p the second's."""
        pairs = parent_rows.size // 2
        first_parents: np.ndarray = population[parent_rows]
        crossed = rng.random(pairs) < probability
        if self.gene_count < 2:
            return first_parents
        # An uncrossed pair gets the segment [0, N-1]: OX1 then returns the parent unchanged, which
        # costs less than selecting rows.
        pair = np.where(crossed, self._draw_pairs(rng, pairs), self._whole_pair)
        second_parents = population[np.concatenate((parent_rows[pairs:], parent_rows[:pairs]))]
        return self._cross(first_parents, second_parents, np.concatenate((pair, pair)))


def order_crossover(
    segment_parents: np.ndarray, order_parents: np.ndarray, cut_lo: np.ndarray, cut_hi: np.ndarray
) -> np.ndarray:
    """OX1 of each row pair with segment [cut_lo, cut_hi] inclusive; see OrderCrossover."""
    return OrderCrossover(segment_parents.shape[1])(segment_parents, order_parents, cut_lo, cut_hi)


def exchange_mutation(rng: np.random.Generator, population: np.ndarray, probability: float) -> np.ndarray:
    """Each gene, with probability Pm, swaps places with another position of its row drawn uniformly
    (DEAP's mutShuffleIndexes), the swaps applied in the order a per-gene loop would apply them.
    Returns a mutated copy.

    Only the hits are drawn and looped over (about M*N*Pm of them): the gaps between successes of
    independent Bernoulli(Pm) trials are independent Geometric(Pm), so drawing gaps gives exactly the
    per-gene distribution without a draw per gene.
    """
    return _mutate_in_place(rng, population.copy(), probability)


def _mutate_in_place(rng: np.random.Generator, mutated: np.ndarray, probability: float) -> np.ndarray:
    m, n = mutated.shape
    total = m * n
    if n < 2 or probability <= 0.0:
        return mutated
    flat = mutated.reshape(-1)
    expected = total * probability
    batch = int(expected + 6.0 * math.sqrt(expected) + 8)  # gaps drawn per call: almost always enough
    hit = -1
    while True:
        gaps = rng.geometric(probability, size=batch).tolist()
        partner_draws = rng.random(batch).tolist()
        # A plain loop over the ~M*N*Pm hits beats a dozen numpy calls on arrays of thirty.
        for gap, draw in zip(gaps, partner_draws, strict=True):
            hit += gap
            if hit >= total:
                return mutated
            position = hit % n
            partner = int(draw * (n - 1))
            partner += partner >= position  # any other position, uniformly
            other = hit - position + partner
            flat[hit], flat[other] = flat[other], flat[hit]


def roulette_select(rng: np.random.Generator, fitness: np.ndarray, count: int) -> np.ndarray:
    """Row indices drawn with probability proportional to max(fitness, 0); see the module doc for the
    all-zero case."""
    cumulative = np.cumsum(np.maximum(fitness, 0.0))
    if not cumulative[-1] > 0:
        weights = (fitness > DEATH_PENALTY_FITNESS).astype(float)
        cumulative = np.cumsum(weights if weights.any() else np.ones_like(fitness))
    picks = np.searchsorted(cumulative, rng.random(count) * cumulative[-1], side="right")
    # Guards a draw that rounds onto the total. (The cast: numpy's stubs type this as Any.)
    return cast(np.ndarray, np.minimum(picks, fitness.size - 1))


def random_population(rng: np.random.Generator, size: int, gene_count: int) -> np.ndarray:
    return rng.permuted(np.tile(np.arange(gene_count), (size, 1)), axis=1)


# ---- the algorithm --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class GaResult:
    best_sequence: tuple[int, ...]
    best_outcome: ScheduleOutcome
    best_is_safe: bool | None  # None when no safety check was given
    generations_run: int
    fitness_history: np.ndarray  # (generations_run,) best fitness of each generation
    final_population: np.ndarray  # (Np, N) last population, best first (fallbacks for the caller)
    final_fitness: np.ndarray  # (Np,) its fitness; -1 marks candidates found unsafe
    reached_upper_bound: bool  # stopped early: the best J equals the given proven bound
    nobody_feasible: bool  # no UAV has any feasible sample at or after t_0
    safety_checks: int  # calls made to the safety check (cache misses)
    runtime_s: float
    time_limited: bool = False  # stopped at the deadline before Ng generations

    @property
    def status(self) -> SolverStatus:
        if self.nobody_feasible:
            return SolverStatus.INFEASIBLE
        return SolverStatus.OPTIMAL if self.reached_upper_bound else SolverStatus.FEASIBLE


class _DeathPenalty:
    """Checks elite candidates with the caller's separation test, caching by recovered order."""

    def __init__(self, is_sequence_safe: SafetyCheck, checks_per_generation: int):
        self._is_sequence_safe = is_sequence_safe
        self._checks_per_generation = checks_per_generation
        self._cache: dict[tuple[int, ...], bool] = {}
        self.calls = 0

    def is_known_safe(self, sequence: np.ndarray, recovered_at_step: np.ndarray) -> bool | None:
        return self._cache.get(tuple(sequence[recovered_at_step].tolist()))

    def select_elites(
        self, population: np.ndarray, recovered_at_step: np.ndarray, fitness: np.ndarray, wanted: int
    ) -> list[int]:
        """Rows of the `wanted` best safe candidates; penalises (in place) the unsafe ones met."""
        elites: list[int] = []
        new_checks = 0
        for row in np.argsort(-fitness, kind="stable"):
            if len(elites) == wanted:
                break
            key = tuple(population[row][recovered_at_step[row]].tolist())
            safe = self._cache.get(key)
            if safe is None:
                if new_checks == self._checks_per_generation:
                    break
                safe = bool(self._is_sequence_safe(population[row].copy()))
                self._cache[key] = safe
                new_checks += 1
                self.calls += 1
            if safe:
                elites.append(int(row))
            else:
                fitness[row] = DEATH_PENALTY_FITNESS
        return elites


def run_ga(
    rules: ScheduleRules,
    settings: GaSettings | None = None,
    rng: np.random.Generator | int = 0,
    upper_bound: float | None = None,
    is_sequence_safe: SafetyCheck | None = None,
    deadline: float | None = None,
) -> GaResult:
    """The paper's GA (module doc).

    Parameters
    ----------
    rules : ScheduleRules
        The feasibility table, tau, alpha and beta.
    settings : GaSettings, optional
        Ng, Np, Ne, Pc, Pm; the paper's Table 5 by default.
    rng : numpy.random.Generator or int
        The random stream or its seed. Same stream and inputs, same result, unless `deadline` stops the run.
    upper_bound : float, optional
        A proven bound on J: the run stops once its best (safe) individual reaches it.
    is_sequence_safe : callable, optional
        The separation check for the death penalty; without it every individual counts as safe.
    deadline : float, optional
        A time.perf_counter() value; the run stops there before Ng generations (`time_limited` says so).

    Returns
    -------
    GaResult
        The best sequence and its outcome, the final population best first, and how the run ended.

    Examples
    --------
    >>> import numpy as np
    >>> from planner.feasibility import FeasibilityTable
    >>> table = FeasibilityTable.from_mask(np.arange(40.0), np.ones((4, 40), dtype=bool))
    >>> run_ga(ScheduleRules(table, 5.0), GaSettings(generations=20, population=10), rng=0).best_outcome.recovered_count
    4
    """
    started = time.perf_counter()
    table = rules.table
    settings = settings or GaSettings()
    rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    evaluator = rules.batch
    crossover = OrderCrossover(table.uav_count)
    n, size, elite_count = table.uav_count, settings.population, settings.elite
    penalty = (
        _DeathPenalty(is_sequence_safe, settings.safety_checks_per_generation) if is_sequence_safe is not None else None
    )
    # With a safety check, at least the best is checked every generation, so the answer is a safe one.
    wanted_safe = max(elite_count, 1)

    population = random_population(rng, size, n)
    history = np.empty(settings.generations)
    best_sequence, best_fitness = population[0].copy(), -math.inf
    best_checked = penalty is None  # without a safety check every candidate counts as checked
    reached_bound = time_limited = False
    generation = 0
    while True:
        if penalty is None:
            fitness = evaluator.objectives_unchecked(population)
            ranking = np.argsort(-fitness, kind="stable")
            elites = ranking[:elite_count]
            best_row, row_checked = ranking[0], True
        else:
            batch = evaluator.evaluate(population)
            fitness = batch.objective.copy()
            safe_rows = penalty.select_elites(population, batch.recovered_at_step, fitness, wanted_safe)
            elites = np.array(safe_rows[:elite_count], dtype=np.intp)
            best_row, row_checked = (safe_rows[0], True) if safe_rows else (int(np.argmax(fitness)), False)
        generation_best = float(fitness[best_row])
        history[generation] = generation_best if row_checked else fitness.max()
        # A checked-safe best always beats an unchecked one; among equals, a strictly higher J wins.
        if (row_checked, generation_best) > (best_checked, best_fitness):
            best_sequence, best_fitness = population[best_row].copy(), generation_best
            best_checked = row_checked
        generation += 1
        if upper_bound is not None and best_checked and best_fitness >= upper_bound - UPPER_BOUND_TOLERANCE:
            reached_bound = True
            break
        if generation == settings.generations:
            break
        if deadline is not None and time.perf_counter() >= deadline:
            time_limited = True
            break
        child_count = size - len(elites)
        pair_count = math.ceil(child_count / 2)
        parents = roulette_select(rng, fitness, 2 * pair_count)
        children = crossover.crossover_pairs(rng, population, parents, settings.crossover_probability)
        # The children are fresh arrays: mutate them where they are.
        children = _mutate_in_place(rng, children[:child_count], settings.mutation_probability)
        population = np.concatenate((population[elites], children))

    final_order = np.argsort(-fitness, kind="stable")
    outcome = rules.evaluate(best_sequence)
    best_is_safe = None
    if penalty is not None:
        recovered_at_step = outcome.recovered[best_sequence]
        best_is_safe = penalty.is_known_safe(best_sequence, recovered_at_step) is True
    transitions = evaluator.transitions
    nobody_feasible = not np.any(transitions.first_feasible(table) < table.sample_count)
    return GaResult(
        best_sequence=tuple(int(u) for u in best_sequence),
        best_outcome=outcome,
        best_is_safe=best_is_safe,
        generations_run=generation,
        fitness_history=history[:generation].copy(),
        final_population=population[final_order].copy(),
        final_fitness=fitness[final_order].copy(),
        reached_upper_bound=reached_bound,
        nobody_feasible=nobody_feasible,
        safety_checks=0 if penalty is None else penalty.calls,
        runtime_s=time.perf_counter() - started,
        time_limited=time_limited,
    )
