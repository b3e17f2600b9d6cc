"""The proven optimum for several mothers and a small swarm: per mother, the best finish of every subset of UAVs
for every closure requirement; then the best over every split of the swarm among the mothers and the unrecovered.

Per mother m (her table, her tau):

1. Achievable last recoveries. For a set S recovered in some order, the sample of the last recovery is not one
   number but a set Ach(S). Eq. 7 is forced, so a later finish can be what lets a left-out UAV's window close in
   time: the single-mother proof that the earliest finish is enough (planner.exact) does not carry over, since
   t_N is shared and recovering one more UAV late can cost more than it brings. Every recovery sample is the
   first sample tau after the last one, or the first sample of one of the UAV's runs, or the first usable
   sample; so Ach(S) lies in a candidate set C (the start and the run starts, advanced by up to N-1 service
   times): a few hundred samples whatever the route's length. Ach is a boolean table over (subset, C), built
   one popcount layer at a time:
       Ach(S) = union over i in S of { next_i(first_after[j]) : j in Ach(S - {i}) }.
   Each UAV's map j -> next_i(first_after[j]) never decreases, so each step is a grouped OR (reduceat).
2. Closure levels. The UAVs nobody recovers (U) must have closed their windows on every route by each
   mother's last threshold (planner.fleet_schedule): first_after[j] > lam_m(U) = max_{u in U} L^m_u. lam_m
   takes at most N+1 values; for each, the best finish of S is the smallest j in Ach(S) that meets it, read
   from a suffix minimum over C: a (2^N, N+1) table of completions per mother.

Combination. Each UAV is recovered by one of the M mothers or by nobody: all (M+1)^N labellings are enumerated,
vectorised a block of UAVs at a time; each gives the counts, t_N = max over the mothers of their completion at
the labelling's closure level, and J. The best is rebuilt as one order per mother (the unrecovered offered
last to the first mother, who skips them) and checked with the scalar evaluator before it is returned.

Work: (M+1)^N labellings, and N * 2^N * |C| booleans per mother. EXACT_MAX_LABELLINGS keeps that under a few
seconds (exact_max_uavs(M): 15 UAVs for 2 mothers, 12 for 3, 10 for 4, 7 for 8); beyond, FleetExactLimitError.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from planner.errors import FleetExactLimitError, PlannerError
from planner.fleet_schedule import FleetOutcome, FleetRules, fleet_objective_value, weighted_service_s
from planner.result import SolverStatus
from planner.schedule import ScheduleRules

# (M+1)^N labellings are enumerated: at most this many (about 2 s on the 2-core reference machine).
EXACT_MAX_LABELLINGS = 1 << 24
# Beyond this the per-mother tables (2^N x |C| booleans) dominate.
EXACT_MAX_UAVS_ANY = 15
DEFAULT_ALTERNATIVES = 10
# Labellings evaluated per vectorised block.
_BLOCK_LABELLINGS = 1 << 18
_NONE = np.iinfo(np.int32).max  # "no achievable sample" in index tables


def exact_max_uavs(mother_count: int) -> int:
    """The exact solver's limit on N for this many mothers: (M+1)^N <= EXACT_MAX_LABELLINGS, N <= 15."""
    n = 0
    while n < EXACT_MAX_UAVS_ANY and (mother_count + 1) ** (n + 1) <= EXACT_MAX_LABELLINGS:
        n += 1
    return n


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
    level_of: np.ndarray  # (2^N,) the closure level of an unrecovered set U: index of max_{u in U} L_u
    completion: np.ndarray  # (2^N, levels) the earliest completion of S meeting each level, inf if none
    last_sample: np.ndarray  # (2^N, levels) its last recovery sample, -1 for S empty or none

    @staticmethod
    def build(rules: ScheduleRules) -> _MotherTables:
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
        # Closure levels: an unrecovered set whose latest last-feasible sample is lam needs a last recovery j
        # with first_after[j] > lam, i.e. j >= searchsorted(first_after, lam, 'right').
        last = table.last_feasible_index.astype(np.int64)
        levels = np.unique(np.concatenate(([-1], last)))
        level_of = np.searchsorted(levels, _max_over_subsets(last))
        needed = np.searchsorted(candidates, np.searchsorted(first_after, levels, side="right"), side="left")
        first_met = np.full((mask_count, levels.size), _NONE, dtype=np.int64)
        in_range = needed < candidates.size
        first_met[:, in_range] = suffix_first[:, needed[in_range]]
        met = first_met != _NONE
        completion = np.full((mask_count, levels.size), np.inf)
        completion[met] = transitions.completion_time_s[candidates[first_met[met]]]
        last_sample = np.full((mask_count, levels.size), -1, dtype=np.int64)
        last_sample[met] = candidates[first_met[met]]
        # Nobody recovered: the unrecovered must have closed their windows before her start.
        completion[0] = np.where(levels < start, 0.0, np.inf)
        last_sample[0] = -1
        return _MotherTables(rules, candidates, first_step, step, achievable, level_of, completion, last_sample)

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


def _labelling_block(uav_count: int, mother_count: int) -> tuple[np.ndarray, list[np.ndarray]]:
    """Every labelling of uav_count UAVs (label m < M: recovered by mother m; M: by nobody), as (unrecovered mask,
    [recovered mask per mother]), in lexicographic order of the labels."""
    if uav_count == 0:
        return np.zeros(1, dtype=np.int64), [np.zeros(1, dtype=np.int64) for _ in range(mother_count)]
    labels = np.indices((mother_count + 1,) * uav_count).reshape(uav_count, -1)  # (UAVs, labellings)
    bits = (np.int64(1) << np.arange(uav_count, dtype=np.int64))[:, None]
    nobody = np.asarray(np.sum((labels == mother_count) * bits, axis=0, dtype=np.int64))
    return nobody, [np.asarray(np.sum((labels == m) * bits, axis=0, dtype=np.int64)) for m in range(mother_count)]


def solve_fleet_exact(rules: FleetRules, alternatives: int = DEFAULT_ALTERNATIVES) -> FleetExactResult:
    """The best assignment and order per mother under Eq. 7 per mother and the fleet's J, proven.

    Parameters
    ----------
    rules : FleetRules
        One feasibility table and service time per mother (M >= 2), alpha and beta.
    alternatives : int
        How many distinct schedules to return, best first (the separation check tries them in turn).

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
    mothers = [_MotherTables.build(mother_rules) for mother_rules in rules.mothers]
    taus = rules.service_times_s
    # The last `low` UAVs are labelled in one vectorised block; the first `high` ones in a loop around it.
    low = n
    while low > 0 and (m_count + 1) ** low > _BLOCK_LABELLINGS:
        low -= 1
    high = n - low
    low_nobody, low_parts = _labelling_block(low, m_count)
    low_nobody, low_parts = low_nobody << high, [part << high for part in low_parts]
    high_nobody, high_parts = _labelling_block(high, m_count)
    keep = max(alternatives, 1)
    best_values = np.empty(0)
    best_index = np.empty(0, dtype=np.int64)
    for high_index in range(high_nobody.size):
        nobody = low_nobody | high_nobody[high_index]
        parts = [low_parts[m] | high_parts[m][high_index] for m in range(m_count)]
        completion = np.zeros(nobody.size)
        counts = []
        for tables, part in zip(mothers, parts, strict=True):
            np.maximum(completion, tables.completion[part, tables.level_of[nobody]], out=completion)
            counts.append(np.bitwise_count(part).astype(np.int64))
        count_array = np.stack(counts, axis=-1)
        values = fleet_objective_value(
            count_array.sum(axis=-1),
            weighted_service_s(count_array, taus),
            completion,
            n,
            m_count,
            rules.alpha,
            rules.beta,
        )
        values = np.where(np.isfinite(completion), values, -np.inf)
        # Keep the best few, first labelling first among equal J (a stable sort on -J of the merged candidates).
        top = np.argsort(-values, kind="stable")[:keep]
        best_values = np.concatenate((best_values, values[top]))
        best_index = np.concatenate((best_index, high_index * low_nobody.size + top))
        order = np.lexsort((best_index, -best_values))[:keep]
        best_values, best_index = best_values[order], best_index[order]
    if not np.isfinite(best_values[0]):
        raise FleetExactError("internal: no labelling of the swarm is achievable (all unrecovered always is)")
    outcomes = []
    for value, index in zip(best_values.tolist(), best_index.tolist(), strict=True):
        if not np.isfinite(value):
            break
        high_index, low_index = divmod(int(index), low_nobody.size)
        nobody = int(low_nobody[low_index] | high_nobody[high_index])
        sequences: list[tuple[int, ...]] = []
        for m, tables in enumerate(mothers):
            part = int(low_parts[m][low_index] | high_parts[m][high_index])
            level = int(tables.level_of[nobody])
            sample = int(tables.last_sample[part, level])
            sequences.append(tables.order_of(part, sample) if part else ())
        sequences[0] = sequences[0] + tuple(u for u in range(n) if nobody >> u & 1)
        outcome = rules.evaluate(sequences)
        if not outcome.admissible or outcome.objective < value - 1e-12:
            raise FleetExactError(
                f"internal: the exact schedule {sequences} evaluates to J = {outcome.objective} (left open: "
                f"{outcome.left_open}), the solver predicted {value}"
            )
        outcomes.append(outcome)
    outcomes.sort(key=lambda o: -o.objective)
    best = outcomes[0]
    status = SolverStatus.INFEASIBLE if best.recovered_count == 0 else SolverStatus.OPTIMAL
    return FleetExactResult(
        status, best.objective, best.objective, best, tuple(outcomes), time.perf_counter() - started
    )
