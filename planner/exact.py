"""The proven optimum of Eq. 10 for small swarms: a dynamic programme over subsets of UAVs.

For a set R of UAVs that are all recovered, the earliest completion time T*(R) is a sufficient statistic,
because "earliest feasible sample >= t" never decreases as t grows. So
    best[R] = min over i in R of next_i(best[R - {i}])          (tau is built into next_i)
gives T*(R) for every R in about 2^N * N steps, computed here one popcount layer at a time.

The subtlety is that Eq. 7 is *forced*: a UAV feasible at its turn is recovered. A recovered set R with
completion T is achievable as a sequence iff every outsider u has its last feasible time L_u < T (put
the outsiders at the end: they are then skipped; anywhere earlier they would be skipped only at an even
earlier time, which is harder). So for every sequence recovering exactly R, its completion T satisfies
T >= T*(R) and T > max_{u not in R} L_u, and J(|R|, T) is at most
    bound(R) = J(|R|, earliest completion sample that satisfies both).
A mask is *closed* when T*(R) itself satisfies the second condition; then bound(R) is reached by the
DP's own order followed by the outsiders. The best closed mask is therefore a valid sequence, and it is
proven optimal iff no other mask has a strictly higher bound. Otherwise the answer would be reported as
feasible with the honest upper bound max_R bound(R), so the caller can state the gap.

With the second condition in the bound, that never happens (for alpha, beta >= 0, not both 0): take a
non-closed R with bound J(f, T0), T0 > L_max(R), T0 >= T*(R) >= f*tau. Append to R's optimal order an
outsider still feasible at its end, and repeat from the DP order of the larger set while it is not
closed. Each appended UAV is an outsider of R, so it is recovered by L_max(R) and the chain ends after
m >= 1 steps at a closed set with completion T_m < T0 + tau. Then (f+m)/T_m > (f+m)/(T0+tau) >= f/T0
because m*T0 >= f*tau, so that closed set's J beats bound(R). The best closed mask is thus always
proven optimal; the "feasible" branch stays as a guard, and the tests brute-force it on random tables.
Without the second condition (the plain DP value as bound) a late-opening window leaves a gap.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from planner.errors import PlannerError
from planner.feasibility import FeasibilityTable
from planner.result import SolverStatus
from planner.schedule import SampleTransitions, ScheduleOutcome, ScheduleRules

DEFAULT_MAX_UAVS = 22
DEFAULT_ALTERNATIVES = 5


class ExactSolverError(PlannerError):
    """The exact solver could not produce a certified answer."""


class ExactSolverLimitError(ExactSolverError, ValueError):
    """The swarm is too large for the subset DP, whose memory and time grow as 2^N."""

    def __init__(self, uav_count: int, max_uavs: int):
        states = 2**uav_count
        # Measured peak: about 100 bytes per subset (state tables plus the per-subset bounds).
        approx_mib = states * 100 / 2**20
        super().__init__(
            f"the exact solver is limited to {max_uavs} UAVs and this swarm has {uav_count}: it keeps one "
            f"state per subset of UAVs (2^{uav_count} = {states} subsets, about {approx_mib:.0f} MiB and "
            f"2^N * N steps). Use the GA (method 'ga'), or raise max_uavs if the memory is there."
        )
        self.uav_count = uav_count
        self.max_uavs = max_uavs


@dataclass(frozen=True)
class ExactResult:
    status: SolverStatus  # optimal / feasible (gap possible) / infeasible
    objective: float  # J of the returned sequence
    upper_bound: float  # proven upper bound on J over all sequences
    sequence: tuple[int, ...]  # full sequence: recovered UAVs in order, then the rest
    outcome: ScheduleOutcome  # evaluate_sequence of `sequence` (verified)
    runtime_s: float
    alternatives: tuple[ScheduleOutcome, ...]  # achievable sequences ranked by J, best first (incl. it)

    @property
    def gap(self) -> float:
        return self.upper_bound - self.objective


def _subset_dp(table: FeasibilityTable, transitions: SampleTransitions) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """best[mask] (rank: 0 = start, j+1 = last recovery at sample j, INF = not achievable) and the
    UAV recovered last on the optimal order of each mask."""
    n, k_count = table.uav_count, table.sample_count
    inf = k_count + 1
    # Rank table: rank_next[i, r] = rank after recovering UAV i from rank r, INF if it cannot be.
    threshold = np.concatenate(([transitions.start_index], transitions.first_after))
    sample = table.next_feasible(np.arange(n)[:, None], threshold[None, :])  # (N, K+1)
    rank_next = np.full((n, k_count + 2), inf, dtype=np.int32)
    rank_next[:, : k_count + 1] = np.where(sample < k_count, sample + 1, inf)

    mask_count = 1 << n
    masks = np.arange(mask_count, dtype=np.int32)
    popcount = np.bitwise_count(masks).astype(np.uint8)
    by_layer = np.argsort(popcount, kind="stable").astype(np.int32)  # radix sort on uint8
    layer_ends = np.cumsum(np.bincount(popcount, minlength=n + 1))

    best = np.full(mask_count, inf, dtype=np.int32)
    best[0] = 0
    last_uav = np.full(mask_count, -1, dtype=np.int8)
    for layer in range(1, n + 1):
        layer_masks = by_layer[layer_ends[layer - 1] : layer_ends[layer]]
        layer_best = np.full(layer_masks.size, inf, dtype=np.int32)
        layer_last = np.full(layer_masks.size, -1, dtype=np.int8)
        for uav in range(n):
            # For masks without this bit, mask ^ bit is in the next layer, still INF, so it adds nothing.
            previous = best[layer_masks ^ np.int32(1 << uav)]
            candidate = rank_next[uav][previous]
            better = candidate < layer_best
            np.copyto(layer_best, candidate, where=better)
            layer_last[better] = uav
        best[layer_masks] = layer_best
        last_uav[layer_masks] = layer_last
    return best, last_uav, popcount


def _outsider_last_index(last_feasible_index: np.ndarray) -> np.ndarray:
    """For every mask, the latest last-feasible sample of the UAVs NOT in it (-1 for the full mask)."""
    n = last_feasible_index.size
    inside = np.full(1 << n, -1, dtype=np.int64)
    for uav in range(n):
        low = 1 << uav
        inside[low : 2 * low] = np.maximum(inside[:low], last_feasible_index[uav])
    return inside[::-1]  # complement of mask = (2^N - 1) - mask: the reversed array


def _reconstruct(mask: int, last_uav: np.ndarray, uav_count: int) -> tuple[int, ...]:
    order = []
    while mask:
        uav = int(last_uav[mask])
        order.append(uav)
        mask ^= 1 << uav
    recovered = order[::-1]
    rest = sorted(set(range(uav_count)) - set(recovered))
    return tuple(recovered + rest)


def solve_exact(
    rules: ScheduleRules, max_uavs: int = DEFAULT_MAX_UAVS, alternatives: int = DEFAULT_ALTERNATIVES
) -> ExactResult:
    """The best sequence under Eq. 7 / Eq. 10 with a proven upper bound, for N <= max_uavs.

    Parameters
    ----------
    rules : ScheduleRules
        The feasibility table, tau, alpha and beta.
    max_uavs : int
        Refuse larger swarms: memory and time grow as 2^N.
    alternatives : int
        How many achievable sequences to return, best first (the separation check tries them in turn).

    Returns
    -------
    ExactResult
        Status OPTIMAL with the best sequence (the module doc proves it always is), its outcome, the bound, and
        the ranked alternatives; INFEASIBLE when nobody can be recovered.

    Raises
    ------
    ExactSolverLimitError
        For more than max_uavs UAVs, with the memory the DP would need.

    Examples
    --------
    >>> import numpy as np
    >>> from planner.feasibility import FeasibilityTable
    >>> mask = np.zeros((3, 8), dtype=bool); mask[0, [1, 2]] = True; mask[1, [0, 6]] = True; mask[2, 3] = True
    >>> solve_exact(ScheduleRules(FeasibilityTable.from_mask(np.arange(8) * 10.0, mask), 15.0)).sequence
    (0, 2, 1)
    """
    started = time.perf_counter()
    table = rules.table
    n, k_count = table.uav_count, table.sample_count
    if n > max_uavs:
        raise ExactSolverLimitError(n, max_uavs)
    transitions = rules.transitions

    if n == 0 or not np.any(transitions.first_feasible(table) < k_count):
        sequence = tuple(range(n))
        outcome = rules.evaluate(sequence)
        return ExactResult(
            SolverStatus.INFEASIBLE,
            outcome.objective,
            0.0,
            sequence,
            outcome,
            time.perf_counter() - started,
            (outcome,),
        )

    best, last_uav, popcount = _subset_dp(table, transitions)
    inf = k_count + 1
    achievable = best < inf
    completion_by_rank = np.concatenate(([0.0], transitions.completion_time_s, [np.inf]))
    completion = completion_by_rank[best]
    objective = np.asarray(rules.objective(popcount, completion))  # one J per mask: already an array, not copied

    # "Every outsider has closed its windows by the completion" is decided in sample indices with the exact
    # service-time rule: an outsider offered after the last recovery (at sample j) is skipped iff its last
    # feasible sample comes before first_after[j] (before start_index when nothing is recovered).
    outsider_last = _outsider_last_index(table.last_feasible_index)
    usable_by_rank = np.concatenate(([transitions.start_index], transitions.first_after, [k_count]))
    closed = achievable & (outsider_last < usable_by_rank[best])
    # Earliest last recovery sample any sequence recovering exactly this mask could have (see module doc).
    first_closing = np.searchsorted(transitions.first_after, outsider_last, side="right")
    earliest = np.maximum(best.astype(np.int64) - 1, first_closing)
    reachable = achievable & (earliest < k_count)
    bound = np.full(best.size, -np.inf)
    bound[reachable] = rules.objective(popcount[reachable], transitions.completion_time_s[earliest[reachable]])
    bound[closed] = objective[closed]  # exact for closed masks (incl. the empty one)
    upper_bound = float(bound.max())

    closed_masks = np.flatnonzero(closed)
    closed_objective = objective[closed_masks]
    keep = min(max(alternatives, 1), closed_masks.size)
    if keep < closed_masks.size:
        threshold_value = np.partition(closed_objective, closed_objective.size - keep)[-keep]
        chosen = closed_objective >= threshold_value
        closed_masks, closed_objective = closed_masks[chosen], closed_objective[chosen]
    ranked = closed_masks[np.lexsort((closed_masks, -closed_objective))][:keep]

    outcomes = []
    for mask in ranked:
        sequence = _reconstruct(int(mask), last_uav, n)
        outcome = rules.evaluate(sequence)
        expected_recovered = [(int(mask) >> uav) & 1 == 1 for uav in range(n)]
        if outcome.recovered.tolist() != expected_recovered or outcome.objective != objective[mask]:
            raise ExactSolverError(
                f"internal inconsistency: the DP's sequence {sequence} evaluates to "
                f"J={outcome.objective}, the DP predicted J={objective[mask]}"
            )
        outcomes.append(outcome)

    best_outcome = outcomes[0]
    status = SolverStatus.OPTIMAL if best_outcome.objective >= upper_bound else SolverStatus.FEASIBLE
    return ExactResult(
        status,
        best_outcome.objective,
        max(upper_bound, best_outcome.objective),
        best_outcome.sequence,
        best_outcome,
        time.perf_counter() - started,
        tuple(outcomes),
    )
