"""A proven upper bound on the fleet's J for any number of mothers and UAVs: what a heuristic answer is
measured against (the gap) and what lets it be called optimal.

Notation, per mother m: e^m_u and L^m_u are UAV u's first (at or after the epoch) and last feasible samples on
her route, first_after_m her service-time rule, c^m_1 < c^m_2 < ... her release chain (planner.bounds: the
earliest possible sample of her k-th recovery, with every window relaxed to [e^m_u, end of route)), and
E_u = min_m (t^m(e^m_u) + tau_m) the earliest any mother can have finished recovering u.

Take any schedule, with F recovered, f_m by mother m, and t_N = T (the completion of some mother's last
recovery, so T is one of the times t^m_j + tau_m). Then:

* f_m <= n_m(T), the chain entries of mother m that complete by T (the release-date argument, per mother);
* F <= R(T) = #{u : E_u <= T}: every recovered UAV has some mother that finished it by T;
* forced recoveries: mother m's last threshold is at most G_m(T) = first_after_m[j_m(T)], j_m(T) her last
  sample completing by T (her start, if none), and a schedule leaves a UAV out only if its windows on every
  route have closed by each mother's last threshold. So a UAV with L^m_u >= G_m(T) for some m is recovered:
  there are at most F of them, and each has E_u <= T. A T that fails either is no schedule's t_N.

So J <= max over admissible T of  alpha F(T) / N + beta W(T) / (M T), where F(T) = min(R(T), sum_m n_m(T)) and
W(T) is the largest sum tau_m f_m with f_m <= n_m(T) and sum f_m <= F(T) (the largest tau first). Between two
of the times above the counts are constant and J falls with T, so evaluating it at every t^m_j + tau_m is
exact. O(N M log K + sum_m K_m) time and memory. With one mother it is planner.bounds.closing_upper_bound's
argument; tests check it against brute-force optima of two and three mothers.
"""

from __future__ import annotations

import numpy as np

from planner.bounds import _release_chain
from planner.fleet_schedule import FleetRules, fleet_objective_value


def fleet_upper_bound(rules: FleetRules) -> float:
    """The bound of the module doc.

    Parameters
    ----------
    rules : FleetRules
        One table and service time per mother, alpha and beta (alpha, beta >= 0).

    Returns
    -------
    float
        An upper bound on J over every assignment and order per mother: a schedule that reaches it is optimal.

    Examples
    --------
    >>> from planner.feasibility import FeasibilityTable
    >>> from planner.schedule import ScheduleRules
    >>> times = np.arange(12) * 10.0
    >>> open_all = ScheduleRules(FeasibilityTable.from_mask(times, np.ones((2, 12), dtype=bool)), 30.0)
    >>> fleet_upper_bound(FleetRules((open_all, open_all)))
    1.0
    """
    n, m_count = rules.uav_count, rules.mother_count
    taus = np.array(rules.service_times_s)
    per_mother = []
    for mother in rules.mothers:
        table, transitions = mother.table, mother.transitions
        k_count = table.sample_count
        first = transitions.first_feasible(table)
        chain = _release_chain(transitions, first, k_count)
        completion = transitions.completion_time_s  # t_j + tau_m
        finished = np.where(first < k_count, completion[np.minimum(first, k_count - 1)], np.inf)
        per_mother.append((transitions, completion, completion[chain], finished, table.last_feasible_index))
    earliest_finish = np.min(np.stack([p[3] for p in per_mother]), axis=0) if n else np.empty(0)
    if n == 0 or not np.isfinite(earliest_finish).any():
        return 0.0
    # Every time a mother's recovery can complete, from her start on: t_N is one of them.
    candidates = np.unique(
        np.concatenate([p[1][p[0].start_index :] for p in per_mother if p[1].size > p[0].start_index])
    )
    chain_count = np.stack([np.searchsorted(p[2], candidates, side="right") for p in per_mother])  # (M, T)
    reach = np.searchsorted(np.sort(earliest_finish), candidates, side="right")
    total = np.minimum(reach, chain_count.sum(axis=0))

    # Forced recoveries: u is forced at candidate t iff t < forced_until[u] (a prefix, since G_m grows with T):
    # forced on some route.
    forced_until = np.zeros(n, dtype=np.int64)
    for transitions, completion, _, _, last in per_mother:
        last_index = np.searchsorted(completion, candidates, side="right") - 1  # j_m(T)
        start = transitions.start_index
        safe = np.clip(last_index, 0, max(completion.size - 1, 0))
        threshold = np.where(last_index >= start, transitions.first_after[safe], start)  # G_m(T), non-decreasing
        forced_until = np.maximum(forced_until, np.searchsorted(threshold, last, side="right"))
    by_forced = np.argsort(-forced_until, kind="stable")
    forced_count = n - np.searchsorted(np.sort(forced_until), np.arange(candidates.size), side="right")
    latest_finish = np.maximum.accumulate(earliest_finish[by_forced])
    forced_latest = np.where(forced_count > 0, latest_finish[np.maximum(forced_count - 1, 0)], -np.inf)
    admissible = (total >= 1) & (forced_count <= total) & (forced_latest <= candidates)
    if not admissible.any():
        return 0.0

    # The largest weighted service: fill the mothers with the longest service times first.
    remaining = total[admissible].astype(np.int64)
    counts = np.zeros((m_count, remaining.size), dtype=np.int64)
    for longest in np.argsort(-taus, kind="stable").tolist():
        take = np.minimum(chain_count[longest, admissible], remaining)
        counts[longest] = take
        remaining = remaining - take
    weighted = np.zeros(remaining.size)
    for index in range(m_count):  # left to right, as planner.fleet_schedule.weighted_service_s
        weighted = weighted + counts[index] * float(taus[index])
    values = fleet_objective_value(
        total[admissible], weighted, candidates[admissible], n, m_count, rules.alpha, rules.beta
    )
    return float(np.max(values))
