"""Several mothers: repairing a schedule whose paths break the safe separation by changing who recovers whom,
and in which order, near the conflict.

As planner.deconflict for one mother: what the paths' free choices cannot separate is usually two UAVs recovered
one after the other near neighbouring route samples (or a UAV whose path crosses another mother's route). For
each UAV of the worst conflict, the candidate changes are: exchanging it with its neighbours in its mother's
order, moving it a place or two, exchanging it with the other UAV of the conflict, and handing it to another
mother where it fits her order. Each is evaluated exactly (planner.fleet_schedule, with the forced rule across
mothers); the best few by J are planned through the rendezvous planner, and the first that lowers the number of
conflicts is kept. Repeated until the schedule is safe, no change helps, or the deadline passes. A change may
lower J: safe comes before better.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from planner.fleet_schedule import FleetOutcome, FleetRules
from planner.rendezvous import RendezvousPaths, RendezvousPlanner

MOVE_REACH = 2
TRIALS_PER_CONFLICT = 6


@dataclass(frozen=True)
class FleetRepairResult:
    outcome: FleetOutcome
    paths: RendezvousPaths
    moves: int  # changes kept
    trials: int  # schedules planned


def _orders(outcome: FleetOutcome) -> tuple[list[list[int]], list[int]]:
    """Each mother's recovered order, and the UAVs nobody recovers."""
    orders = [list(mother.recovered_order) for mother in outcome.mothers]
    recovered = {u for order in orders for u in order}
    offered = [u for mother in outcome.mothers for u in mother.sequence]
    return orders, [u for u in offered if u not in recovered]


def _changes_around(rules: FleetRules, outcome: FleetOutcome, uavs: list[int]) -> list[list[list[int]]]:
    """Candidate recovered orders per mother (the pool is appended later), for the changes of the module doc."""
    orders, _ = _orders(outcome)
    where = {u: (m, p) for m, order in enumerate(orders) for p, u in enumerate(order)}
    changes: list[list[list[int]]] = []
    placed = [u for u in uavs if u in where]
    if len(placed) == 2:
        (ma, pa), (mb, pb) = where[placed[0]], where[placed[1]]
        swapped = [list(order) for order in orders]
        swapped[ma][pa], swapped[mb][pb] = placed[1], placed[0]
        changes.append(swapped)
    for uav in placed:
        mother, position = where[uav]
        order = orders[mother]
        for offset in range(1, MOVE_REACH + 1):
            for target in (position - offset, position + offset):
                if not 0 <= target < len(order):
                    continue
                swapped = [list(o) for o in orders]
                swapped[mother][position], swapped[mother][target] = order[target], uav
                changes.append(swapped)
                moved = [list(o) for o in orders]
                moved[mother].pop(position)
                moved[mother].insert(target, uav)
                changes.append(moved)
        for other in range(rules.mother_count):
            if other == mother:
                continue
            table = rules.mothers[other].table
            first = int(rules.mothers[other].transitions.first_feasible(table)[uav])
            if first >= table.sample_count:
                continue
            times = [float(t) for t in outcome.mothers[other].recovery_time_s]
            fit = int(np.searchsorted(times, float(table.times_s[first])))
            for target in range(max(fit - 1, 0), min(fit + 1, len(orders[other])) + 1):
                handed = [list(o) for o in orders]
                handed[mother].pop(position)
                handed[other].insert(target, uav)
                changes.append(handed)
    return changes


def repair_fleet(
    rules: FleetRules,
    outcome: FleetOutcome,
    paths: RendezvousPaths,
    rendezvous: RendezvousPlanner,
    recovery_samples: Callable[[FleetOutcome], np.ndarray],
    deadline: float,
) -> FleetRepairResult:
    """The repaired schedule and its paths (the given ones if nothing helped). recovery_samples maps a schedule to
    the rendezvous planner's recovery points."""
    n = rules.uav_count
    moves = trials = 0
    tried = {outcome.key}
    while not paths.separation.is_safe and time.perf_counter() < deadline:
        improved = False
        for flight_a, flight_b in paths.conflict_flights:
            uavs = [f for f in (flight_a, flight_b) if f < n]
            _, pool = _orders(outcome)
            candidates = []
            for orders in _changes_around(rules, outcome, uavs):
                sequences = [list(order) for order in orders]
                sequences[0] = sequences[0] + pool
                trial = rules.evaluate(sequences)
                if trial.admissible and trial.key not in tried:
                    candidates.append(trial)
            candidates.sort(key=lambda o: -o.objective)  # stable: the order the changes were listed in
            for trial in candidates[:TRIALS_PER_CONFLICT]:
                if time.perf_counter() >= deadline:
                    break
                tried.add(trial.key)
                trials += 1
                trial_paths = rendezvous.plan(recovery_samples(trial), report=False, warm_start=paths)
                if len(trial_paths.separation.conflicts) < len(paths.separation.conflicts):
                    outcome, paths, improved = trial, trial_paths, True
                    moves += 1
                    break
            if improved or time.perf_counter() >= deadline:
                break
        if not improved:
            break
    if moves:
        # The trials were planned without the closest-approach report: plan the one kept with it.
        paths = rendezvous.plan(recovery_samples(outcome), warm_start=paths)
    return FleetRepairResult(outcome, paths, moves, trials)
