"""Repairing a schedule whose paths break the safe separation by changing the recovery order near the conflict.

The rendezvous planner first tries every path variant of the two UAVs in conflict. What it cannot separate is
usually two UAVs recovered one after the other, loitering near neighbouring route samples. Exchanging them, or
moving one a place or two, gives both other meeting points and other loiter times, and with a busy mother
(windows open, recoveries back to back) it leaves J unchanged: J depends only on how many are recovered and
when the last recovery ends.

`repair` takes the worst conflict, evaluates those order moves exactly (planner.moves), tries the best few by
J through the rendezvous planner, and keeps the first that lowers the number of conflicts; it repeats until
the schedule is safe, no move helps, or the deadline passes. A move may lower J: safe comes before better.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from planner.moves import ROTATE, SWAP, Moves, OrderWalk
from planner.rendezvous import RendezvousPaths, RendezvousPlanner
from planner.schedule import ScheduleOutcome, ScheduleRules

# How far a UAV of a conflicting pair is moved along the order, and how many of the best moves by J are
# planned per conflict (each is a rendezvous plan of the whole swarm).
MOVE_REACH = 2
TRIALS_PER_CONFLICT = 6


@dataclass(frozen=True)
class RepairResult:
    outcome: ScheduleOutcome
    paths: RendezvousPaths
    moves: int  # order changes kept
    trials: int  # schedules planned


def _moves_around(first: int, second: int, uav_count: int) -> Moves:
    """Swap the two positions, and move each of them up to MOVE_REACH places either way."""
    kinds, firsts, lasts, shifts = [SWAP], [min(first, second)], [max(first, second)], [0]
    for position in (first, second):
        for offset in range(1, MOVE_REACH + 1):
            for target in (position - offset, position + offset):
                if 0 <= target < uav_count:
                    lo, hi = min(position, target), max(position, target)
                    kinds.append(ROTATE)
                    firsts.append(lo)
                    lasts.append(hi)
                    # Moving `position` to `target`: rotate the range left by 1 (forward) or by width-1 (back).
                    shifts.append(1 if target > position else hi - lo)
    return Moves(np.array(kinds, dtype=np.int8), np.array(firsts), np.array(lasts), np.array(shifts))


def repair(
    rules: ScheduleRules,
    outcome: ScheduleOutcome,
    paths: RendezvousPaths,
    rendezvous: RendezvousPlanner,
    deadline: float,
) -> RepairResult:
    """The repaired schedule and its paths (the given ones if nothing helped)."""
    table, evaluator = rules.table, rules.batch
    row_of_id = {uav.uav_id: row for row, uav in enumerate(rendezvous.problem.uavs)}
    moves = trials = 0
    tried: set[tuple[int, ...]] = {outcome.recovered_order}
    while not paths.separation.is_safe and time.perf_counter() < deadline:
        improved = False
        for conflict in paths.separation.conflicts:
            sequence = np.array(outcome.sequence)
            position = {uav: p for p, uav in enumerate(outcome.sequence)}
            a, b = row_of_id[conflict.uav_a], row_of_id[conflict.uav_b]
            candidates = _moves_around(position[a], position[b], table.uav_count)
            objective = OrderWalk(evaluator, sequence).evaluate(candidates)
            for index in np.argsort(-objective, kind="stable")[:TRIALS_PER_CONFLICT]:
                trial = rules.evaluate(candidates.apply(sequence, int(index)))
                if trial.recovered_order in tried or time.perf_counter() >= deadline:
                    continue
                tried.add(trial.recovered_order)
                trials += 1
                trial_paths = rendezvous.plan(trial.recovery_sample_index, report=False, warm_start=paths)
                if len(trial_paths.separation.conflicts) < len(paths.separation.conflicts):
                    outcome, paths, improved = trial, trial_paths, True
                    moves += 1
                    break
            if improved:
                break
        if not improved:
            break
    if moves:
        # The trials were planned without the closest-approach report: plan the one kept with it.
        paths = rendezvous.plan(outcome.recovery_sample_index, warm_start=paths)
    return RepairResult(outcome, paths, moves, trials)
