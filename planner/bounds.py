"""Proven upper bounds on J for swarms of any size: what lets a heuristic answer be called optimal.

Both bounds hold for alpha, beta >= 0 (J then grows with the number recovered and falls with t_N) and use the
evaluators' own sample arithmetic (planner.feasibility), so "a solver reached the bound" is an exact
comparison of numbers computed the same way.

Notation: e_u and L_u are UAV u's first (at or after the epoch) and last feasible samples, first_after[j] the
first sample at least tau after sample j, and t_j the time of sample j.

release_date_upper_bound relaxes every window to [e_u, end of route). Any sequence recovering f UAVs does so
at samples r_1 < ... < r_f with r_(k+1) >= first_after[r_k]; the k recovered first are k distinct UAVs, so
r_k >= e_(k), the k-th smallest release. By induction r_k >= c_k with c_1 = e_(1) and
c_k = max(first_after[c_(k-1)], e_(k)), hence J <= max_f J(f, t_(c_f) + tau). It is reached when windows stay
open (the earliest-window order then attains it).

closing_upper_bound adds what Eq. 7's forced rule implies about the last recovery sample j of a sequence:
* f <= f_max(j), the number of chain samples c_k at or before j (the release-date argument);
* every UAV u with L_u >= first_after[j] is recovered. Offered at any point of the walk, the earliest usable
  sample is at most first_after[j] (it only grows, and is first_after[j] after the last recovery), so a UAV
  still feasible from there would have been recovered when offered;
* so each such UAV has e_u <= j (it was recovered at a sample in [e_u, j]), and there are at most f_max(j).
A sample j that fails either condition cannot end any sequence, and
    J <= max over admissible j of J(f_max(j), t_j + tau)      (0 if no UAV has a window).
Over admissible j it is a max of terms each dominated by the release-date bound's, so it is never looser; where
windows close before the route ends it is often the optimum itself (it certifies the swarms whose early
windows close while the mother is busy). O(N log N + K) time and O(N + K) memory.
"""

from __future__ import annotations

import numpy as np

from planner.schedule import SampleTransitions, ScheduleRules


def _release_chain(transitions: SampleTransitions, first_feasible: np.ndarray, sample_count: int) -> np.ndarray:
    """c_1..c_f: the earliest possible sample of each successive recovery, while it is on the route."""
    chain: list[int] = []
    for release in np.sort(first_feasible[first_feasible < sample_count]).tolist():
        sample = release if not chain else max(int(transitions.first_after[chain[-1]]), release)
        if sample >= sample_count:
            break
        chain.append(sample)
    return np.array(chain, dtype=np.int64)


def release_date_upper_bound(rules: ScheduleRules) -> float:
    """J <= max_f J(f, t_(c_f) + tau): every window relaxed to [its first feasible sample, end of route)."""
    table, transitions = rules.table, rules.transitions
    chain = _release_chain(transitions, transitions.first_feasible(table), table.sample_count)
    if chain.size == 0:
        return 0.0
    values = rules.objective(np.arange(1, chain.size + 1), transitions.completion_time_s[chain])
    return float(np.max(values))


def closing_upper_bound(rules: ScheduleRules) -> float:
    """The release-date bound, restricted to last recovery samples that the forced rule admits (module doc).

    Parameters
    ----------
    rules : ScheduleRules
        The table, tau, alpha and beta (alpha, beta >= 0).

    Returns
    -------
    float
        An upper bound on J over every recovery order: a plan that reaches it is optimal.

    Examples
    --------
    >>> import numpy as np
    >>> from planner.feasibility import FeasibilityTable
    >>> mask = np.zeros((2, 101), dtype=bool); mask[0, :] = True; mask[1, 60:] = True
    >>> round(closing_upper_bound(ScheduleRules(FeasibilityTable.from_mask(np.arange(101.0), mask), 10.0)), 4)
    0.6429
    """
    table, transitions = rules.table, rules.transitions
    k_count = table.sample_count
    first = transitions.first_feasible(table)
    chain = _release_chain(transitions, first, k_count)
    if chain.size == 0:
        return 0.0
    candidates = np.arange(k_count)
    most_recovered = np.searchsorted(chain, candidates, side="right")  # f_max(j)
    with_window = first < k_count
    last = table.last_feasible_index[with_window]
    release = first[with_window]
    # The UAVs that must be recovered when the last recovery is at j are those with L_u >= first_after[j]:
    # a prefix of the UAVs sorted by L_u descending, of this length.
    by_last_descending = np.argsort(-last, kind="stable")
    must_count = last.size - np.searchsorted(np.sort(last), transitions.first_after, side="left")
    latest_release = np.maximum.accumulate(release[by_last_descending])
    must_latest_release = np.where(must_count > 0, latest_release[np.maximum(must_count - 1, 0)], -1)
    admissible = (most_recovered >= 1) & (must_count <= most_recovered) & (must_latest_release <= candidates)
    if not admissible.any():
        return 0.0
    values = rules.objective(most_recovered[admissible], transitions.completion_time_s[admissible])
    return float(np.max(values))
