"""The proven optimum for several mothers and a small swarm: per mother, the best for every split of every
subset of UAVs; then the best combination over the partitions of the swarm among the mothers.

Per mother m (her table, her tau):

1. Achievable last recoveries. For a set S recovered in some order, the sample of the last recovery is not one
   number but a set Ach(S): Eq. 7 is forced, so a later finish can be what lets an outsider's window close in
   time (the single-mother proof that the earliest finish is enough does not carry over: with several mothers
   the time t_N is shared, and recovering an extra UAV late can cost more than it brings). Every recovery
   sample is the first sample tau after the last one, or the first sample of one of the UAV's runs, or the
   first usable sample: so Ach(S) lies in a candidate set C of the (start and run starts) advanced by up to
   N-1 service times, a few hundred samples whatever the route's length. Ach is a boolean table over
   (subset, C), built one popcount layer at a time:
       Ach(S) = union over i in S of { next_i(first_after[j]) : j in Ach(S - {i}) }.
   Each UAV's map j -> next_i(first_after[j]) never decreases, so each step is a grouped OR (reduceat).
2. Splits. For A, the UAVs offered to her, and S within A, the ones she recovers: the others (A - S) must
   all be skipped, i.e. each has its last feasible sample before her last threshold first_after[j] (put them
   at the end of her order: anywhere earlier is harder). So the best finish for (A, S) is the smallest
   j in Ach(S) with first_after[j] > max_{u in A-S} L_u, and P_m(A, f) is the earliest completion over the
   S of size f. All 3^N pairs (A, S) are enumerated at once.

Combination. J depends on F, sum tau_m f_m and t_N = max_m T_m only, so per partition it is the min-max of
the completions for each vector of counts (counts are kept per distinct service time, which fixes the
weighted service). Mothers are added one at a time over the pairs (union, part) (3^N again), the last one
only over the partitions of the whole swarm.

Work: about M * 3^N * (N+1)^2 steps and (2^N x |C|) booleans per mother. Limits (EXACT_MAX_UAVS) keep it
under a few seconds; beyond them FleetExactLimitError. The answer is rebuilt as one order per mother and
checked with the scalar evaluator (planner.fleet_schedule) before it is returned.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from planner.errors import FleetExactLimitError, PlannerError
from planner.fleet_schedule import FleetOutcome, FleetRules, fleet_objective_value
from planner.result import SolverStatus
from planner.schedule import ScheduleRules

# The most UAVs the exact solver takes for each number of mothers (about M * 3^N * (N+1)^2 steps: a few seconds
# at these sizes on the 2-core reference machine). Six or more: EXACT_MAX_UAVS_MANY (the counts are kept per distinct service time, so many mothers with
# different ones multiply the states).
EXACT_MAX_UAVS = {2: 13, 3: 12, 4: 10, 5: 8}
EXACT_MAX_UAVS_MANY = 6
DEFAULT_ALTERNATIVES = 10
_NONE = np.iinfo(np.int32).max  # "no achievable sample" in index tables


def exact_max_uavs(mother_count: int) -> int:
    """The exact solver's limit on N for this many mothers."""
    return EXACT_MAX_UAVS.get(mother_count, EXACT_MAX_UAVS_MANY)


class FleetExactError(PlannerError):
    """The exact solver's answer failed its own check (a planner bug)."""


@dataclass(frozen=True)
class FleetExactResult:
    status: SolverStatus  # OPTIMAL, or INFEASIBLE when nobody can be recovered
    objective: float
    upper_bound: float  # the optimum itself
    outcome: FleetOutcome  # the best, as evaluated by FleetRules.evaluate
    alternatives: tuple[FleetOutcome, ...]  # distinct achievable schedules, best first (incl. the best)
    runtime_s: float


def _subset_pairs(uav_count: int) -> tuple[np.ndarray, np.ndarray]:
    """Every (outer, inner) with inner a subset of outer: 3^N pairs, each UAV out, in outer only, or in both."""
    outer = np.zeros(1, dtype=np.int64)
    inner = np.zeros(1, dtype=np.int64)
    for uav in range(uav_count):
        bit = np.int64(1 << uav)
        outer = np.concatenate((outer, outer | bit, outer | bit))
        inner = np.concatenate((inner, inner, inner | bit))
    return outer, inner


def _max_over_subsets(values: np.ndarray) -> np.ndarray:
    """For every mask, the largest of values[u] over its members (-1 for the empty mask)."""
    best = np.full(1 << values.size, -1, dtype=np.int64)
    for uav in range(values.size):
        low = 1 << uav
        best[low : 2 * low] = np.maximum(best[:low], values[uav])
    return best


@dataclass(frozen=True)
class _MotherTables:
    """One mother's achievable last recoveries and best finishes (module doc, steps 1 and 2)."""

    rules: ScheduleRules
    candidates: np.ndarray  # C: sorted sample indices
    first_step: np.ndarray  # (N,) C index of each UAV's first recovery from the start, _NONE if none
    step: np.ndarray  # (N, |C|) C index after recovering UAV i from last recovery C[c], _NONE if none
    achievable: np.ndarray  # (2^N, |C|) bool
    best_completion: np.ndarray  # (2^N, N+1) P(A, f), inf where no split of A recovers exactly f
    best_inner: np.ndarray  # (2^N, N+1) the S achieving it
    best_sample: np.ndarray  # (2^N, N+1) its last recovery sample (-1 for S empty)

    @staticmethod
    def build(rules: ScheduleRules, outer: np.ndarray, inner: np.ndarray) -> _MotherTables:
        table, transitions = rules.table, rules.transitions
        n, k_count = table.uav_count, table.sample_count
        first_after, start = transitions.first_after, transitions.start_index
        rows = np.arange(n)
        # The candidate samples: the start and every run start from it on, advanced by up to N-1 service times.
        seeds = np.unique(np.concatenate(([start], table.run_first[table.run_first >= start])))
        seeds = seeds[seeds < k_count]
        found, level = [seeds], seeds
        for _ in range(max(n - 1, 0)):
            level = np.unique(first_after[level])
            level = level[level < k_count]
            if not level.size:
                break
            found.append(level)
        candidates = np.unique(np.concatenate(found)).astype(np.int64)

        def to_candidate(samples: np.ndarray) -> np.ndarray:
            at = np.searchsorted(candidates, samples)
            hit = (at < candidates.size) & (samples < k_count)
            hit[hit] = candidates[at[hit]] == samples[hit]
            return np.where(hit, at, _NONE).astype(np.int64)

        first_step = to_candidate(table.next_feasible(rows, start))
        thresholds = first_after[candidates] if candidates.size else np.empty(0, dtype=np.int64)
        step = to_candidate(table.next_feasible(rows[:, None], thresholds[None, :]))

        mask_count = 1 << n
        achievable = np.zeros((mask_count, candidates.size), dtype=bool)
        popcount = np.bitwise_count(np.arange(mask_count, dtype=np.int64))
        for uav in range(n):
            if first_step[uav] != _NONE:
                achievable[1 << uav, first_step[uav]] = True
        masks = np.arange(mask_count, dtype=np.int64)
        for layer in range(2, n + 1):
            layer_masks = masks[popcount == layer]
            for uav in range(n):
                bit = np.int64(1 << uav)
                with_uav = layer_masks[(layer_masks & bit) != 0]
                valid = np.flatnonzero(step[uav] != _NONE)  # a prefix: the map never decreases
                if not with_uav.size or not valid.size:
                    continue
                images = step[uav, valid]
                starts = np.flatnonzero(np.concatenate(([True], images[1:] != images[:-1])))
                grouped = np.logical_or.reduceat(achievable[with_uav ^ bit][:, valid], starts, axis=1)
                targets = images[starts]
                achievable[np.ix_(with_uav, targets)] |= grouped

        # First achievable candidate at or after each candidate, per subset (a suffix minimum of indices).
        index = np.where(achievable, np.arange(candidates.size, dtype=np.int32)[None, :], _NONE).astype(np.int32)
        suffix_first = np.minimum.accumulate(index[:, ::-1], axis=1)[:, ::-1] if candidates.size else index
        # Closure levels: an outsider set's latest last-feasible sample lam needs a last recovery j with
        # first_after[j] > lam, i.e. j >= searchsorted(first_after, lam, 'right').
        last = table.last_feasible_index.astype(np.int64)
        outsider_last = _max_over_subsets(last)
        pair_outsider_last = outsider_last[outer ^ inner]
        needed_sample = np.searchsorted(first_after, pair_outsider_last, side="right")
        needed_candidate = np.searchsorted(candidates, needed_sample, side="left")
        in_range = needed_candidate < candidates.size
        pair_first = np.full(outer.size, _NONE, dtype=np.int64)
        pair_first[in_range] = suffix_first[inner[in_range], needed_candidate[in_range]]
        nonempty = inner != 0
        completion_by_candidate = np.append(transitions.completion_time_s[candidates], np.inf)
        reachable = pair_first != _NONE
        pair_completion = np.full(outer.size, np.inf)
        pair_completion[nonempty & reachable] = completion_by_candidate[pair_first[nonempty & reachable]]
        # Nobody recovered: every UAV offered must have closed its windows before the start.
        empty_ok = ~nonempty & (pair_outsider_last < start)
        pair_completion[empty_ok] = 0.0
        pair_sample = np.full(outer.size, -1, dtype=np.int64)
        pair_sample[nonempty & reachable] = candidates[pair_first[nonempty & reachable]]
        counts = popcount[inner]

        best_completion = np.full((mask_count, n + 1), np.inf)
        best_inner = np.full((mask_count, n + 1), -1, dtype=np.int64)
        best_sample = np.full((mask_count, n + 1), -1, dtype=np.int64)
        # Smallest completion per (outer, count); among equals the smallest inner mask (deterministic).
        order = np.lexsort((inner, pair_completion, counts, outer))
        cell = outer[order] * (n + 1) + counts[order]
        first = np.concatenate(([True], cell[1:] != cell[:-1]))
        chosen = order[first]
        flat = outer[chosen] * (n + 1) + counts[chosen]
        best_completion.ravel()[flat] = pair_completion[chosen]
        best_inner.ravel()[flat] = np.where(np.isfinite(pair_completion[chosen]), inner[chosen], -1)
        best_sample.ravel()[flat] = pair_sample[chosen]
        return _MotherTables(rules, candidates, first_step, step, achievable, best_completion, best_inner, best_sample)

    def order_of(self, inner: int, last_sample: int) -> tuple[int, ...]:
        """An order of the UAVs in `inner` whose walk recovers them all and ends at last_sample."""
        target = int(np.searchsorted(self.candidates, last_sample))
        order: list[int] = []
        mask = inner
        while mask:
            uavs = [u for u in range(self.step.shape[0]) if mask >> u & 1]
            if len(uavs) == 1:
                if self.first_step[uavs[0]] != target:
                    raise FleetExactError(f"internal: no first recovery of UAV row {uavs[0]} at candidate {target}")
                order.append(uavs[0])
                break
            for uav in uavs:
                rest = mask ^ (1 << uav)
                before = np.flatnonzero(self.achievable[rest] & (self.step[uav] == target))
                if before.size:
                    order.append(uav)
                    mask, target = rest, int(before[0])
                    break
            else:
                raise FleetExactError(f"internal: subset {inner:#x} cannot end at sample {last_sample}")
        return tuple(reversed(order))


def _group_of(service_times_s: tuple[float, ...]) -> tuple[list[int], list[float]]:
    """Each mother's group among the distinct service times (first appearance order), and those times."""
    distinct: list[float] = []
    group = []
    for tau in service_times_s:
        if tau not in distinct:
            distinct.append(tau)
        group.append(distinct.index(tau))
    return group, distinct


Key = tuple[int, ...]  # recovered counts per service-time group


def solve_fleet_exact(rules: FleetRules, alternatives: int = DEFAULT_ALTERNATIVES) -> FleetExactResult:
    """The best assignment and order per mother under Eq. 7 per mother and the fleet's J, proven.

    Parameters
    ----------
    rules : FleetRules
        One feasibility table and service time per mother (M >= 2), alpha and beta.
    alternatives : int
        How many distinct schedules to return, best first (the separation check tries them in turn): the best
        for each vector of recovered counts.

    Returns
    -------
    FleetExactResult
        OPTIMAL with the best schedule (its J is the optimum), or INFEASIBLE when no UAV can be recovered.

    Raises
    ------
    FleetExactLimitError
        Beyond exact_max_uavs(M) UAVs.

    Examples
    --------
    >>> from planner.feasibility import FeasibilityTable
    >>> times = np.arange(12) * 10.0
    >>> west = ScheduleRules(FeasibilityTable.from_mask(times, [[True] * 12, [True] * 12, [False] * 12]), 30.0)
    >>> east = ScheduleRules(FeasibilityTable.from_mask(times, [[False] * 12, [True] * 12, [True] * 12]), 30.0)
    >>> result = solve_fleet_exact(FleetRules((west, east)))
    >>> result.status.value, result.outcome.recovered_count, result.outcome.completion_time_s
    ('optimal', 3, 60.0)
    """
    started = time.perf_counter()
    n, m_count = rules.uav_count, rules.mother_count
    if m_count < 2:
        raise ValueError("solve_fleet_exact plans two mothers or more; one mother is planner.exact's job")
    limit = exact_max_uavs(m_count)
    if n > limit:
        raise FleetExactLimitError(n, m_count, limit)
    outer, inner = _subset_pairs(n)
    mothers = [_MotherTables.build(mother_rules, outer, inner) for mother_rules in rules.mothers]
    group, distinct = _group_of(rules.service_times_s)
    full = (1 << n) - 1

    # states[m][key] = (2^N,) min over ways of the first m+1 mothers recovering key from exactly U of max T.
    states: list[dict[Key, np.ndarray]] = []
    first: dict[Key, np.ndarray] = {}
    for f in range(n + 1):
        column = mothers[0].best_completion[:, f]
        if np.isfinite(column).any():
            first[_bump((0,) * len(distinct), group[0], f)] = column.copy()
    states.append(first)
    by_outer = np.argsort(outer, kind="stable")
    sorted_outer, sorted_inner = outer[by_outer], inner[by_outer]
    group_starts = np.flatnonzero(np.concatenate(([True], sorted_outer[1:] != sorted_outer[:-1])))
    for mother in range(1, m_count - 1):
        tables, combined = mothers[mother], {}
        for key, previous in states[-1].items():
            for f in range(n + 1):
                own = tables.best_completion[sorted_inner, f]
                if not np.isfinite(own).any():
                    continue
                value = np.maximum(previous[sorted_outer ^ sorted_inner], own)
                best = np.minimum.reduceat(value, group_starts)
                new_key = _bump(key, group[mother], f)
                combined[new_key] = np.minimum(combined[new_key], best) if new_key in combined else best
        states.append(combined)

    # The last mother takes the rest of the swarm: only partitions of all N UAVs.
    last_tables = mothers[-1]
    everyone = np.arange(1 << n, dtype=np.int64)
    finals: list[tuple[float, Key, int, int, float]] = []  # (J, key, f, part, T)
    for key, previous in states[-1].items():
        rest_completion = previous[full ^ everyone]
        for f in range(n + 1):
            value = np.maximum(rest_completion, last_tables.best_completion[:, f])
            if not np.isfinite(value).any():
                continue
            part = int(np.argmin(value))  # smallest t_N for this count vector; first part among equals
            new_key = _bump(key, group[-1], f)
            completion = float(value[part])
            finals.append((_objective(rules, new_key, distinct, completion), new_key, f, part, completion))
    if not finals:
        raise FleetExactError("internal: no partition of the swarm is achievable (every UAV offered somewhere is)")
    # Best J first; one per count vector.
    finals.sort(key=lambda item: -item[0])
    seen: set[Key] = set()
    outcomes: list[FleetOutcome] = []
    for objective, key, f, part, completion in finals:
        if key in seen or len(outcomes) >= max(alternatives, 1):
            continue
        seen.add(key)
        parts = _backtrack(states, mothers, group, key, f, part, completion, n)
        sequences = []
        for tables, (offered, count) in zip(mothers, parts, strict=True):
            recovered = int(tables.best_inner[offered, count])
            sample = int(tables.best_sample[offered, count])
            order = tables.order_of(recovered, sample) if recovered else ()
            outsiders = tuple(u for u in range(n) if offered >> u & 1 and not recovered >> u & 1)
            sequences.append(order + outsiders)
        outcome = rules.evaluate(sequences)
        if outcome.recovered_count != sum(key) or outcome.completion_time_s > completion:
            raise FleetExactError(
                f"internal: the exact schedule {sequences} evaluates to {outcome.recovered_count} recovered by "
                f"{outcome.completion_time_s} s, the solver predicted {sum(key)} by {completion} s"
            )
        outcomes.append(outcome)
    outcomes.sort(key=lambda o: -o.objective)
    best = outcomes[0]
    status = SolverStatus.INFEASIBLE if best.recovered_count == 0 else SolverStatus.OPTIMAL
    return FleetExactResult(
        status, best.objective, best.objective, best, tuple(outcomes), time.perf_counter() - started
    )


def _bump(key: Key, group: int, count: int) -> Key:
    return tuple(c + count if g == group else c for g, c in enumerate(key))


def _objective(rules: FleetRules, key: Key, distinct: list[float], completion_s: float) -> float:
    total = sum(key)
    weighted = 0.0
    for count, tau in zip(key, distinct, strict=True):
        weighted = weighted + count * tau
    return float(
        fleet_objective_value(total, weighted, completion_s, rules.uav_count, rules.mother_count, rules.alpha, rules.beta)
    )


def _backtrack(
    states: list[dict[Key, np.ndarray]],
    mothers: list[_MotherTables],
    group: list[int],
    key: Key,
    last_count: int,
    last_part: int,
    completion_s: float,
    uav_count: int,
) -> list[tuple[int, int]]:
    """(offered set, recovered count) per mother for the final choice, by walking the states back: at each mother,
    some part and count that keep every completion within completion_s."""
    full = (1 << uav_count) - 1
    parts = [(last_part, last_count)]
    union = full ^ last_part
    key = _bump(key, group[-1], -last_count)
    for mother in range(len(mothers) - 2, 0, -1):
        tables = mothers[mother]
        found = None
        for part in _submasks(union):
            for f in range(uav_count + 1):
                previous_key = _bump(key, group[mother], -f)
                previous = states[mother - 1].get(previous_key)
                if previous is None or min(previous_key) < 0:
                    continue
                if max(previous[union ^ part], tables.best_completion[part, f]) <= completion_s:
                    found = (part, f, previous_key)
                    break
            if found:
                break
        if found is None:
            raise FleetExactError("internal: the exact solver's states cannot be walked back")
        part, f, key = found
        parts.append((part, f))
        union ^= part
    parts.append((union, key[group[0]]))  # what is left of the counts is the first mother's
    parts.reverse()
    return parts


def _submasks(mask: int) -> list[int]:
    subs, sub = [], mask
    while True:
        subs.append(sub)
        if sub == 0:
            break
        sub = (sub - 1) & mask
    return subs
