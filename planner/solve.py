"""The recovery planning framework, assembled: windows -> order -> schedule -> exact-length paths.

plan_recovery(problem) is the planner's one entry point. Methods:

* "exact": the subset DP (planner.exact), proven optimal for small swarms.
* "ga": the paper's GA exactly (Table 5 settings by default), with the death penalty for separation.
* "auto" (default): "exact" up to solver.exact_max_uavs UAVs; above that, planner.order_search (descents,
  the swap climb and iterated local search, stopping at the proven closing bound or the time limit).

Whatever the method, the best schedule is planned first, with the homotopies' free choices searched to keep
every recovered UAV at the safe separation from all others. Conflicts they cannot remove are repaired by
changing the order near them (planner.deconflict); only then are worse candidates tried (_separate; a second
time budget of solver.time_limit_s).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from planner import bounds, exact, ga
from planner.deconflict import repair
from planner.order_search import search_order
from planner.problem import RecoveryProblem
from planner.rendezvous import RendezvousPaths, RendezvousPlanner
from planner.result import RecoveryPlan, SolverReport, SolverStatus, UavPlan
from planner.schedule import ScheduleOutcome, ScheduleRules
from planner.windows import WindowSet, compute_windows

# How many ranked candidate schedules are tried for separation before giving up on the better ones.
MAX_CANDIDATES = 40
# Objectives come from one formula (planner.schedule.objective_value); this only absorbs a last bit.
OPTIMALITY_TOLERANCE = 1e-12


@dataclass(frozen=True)
class _OrderSearch:
    candidates: tuple[ScheduleOutcome, ...]  # ranked best first
    method: str
    status: SolverStatus
    upper_bound: float | None
    generations_run: int
    time_limited: bool
    note: str = ""


def plan_recovery(problem: RecoveryProblem) -> RecoveryPlan:
    """Plan the recovery of a swarm: who is recovered, when, where, and on which path of exactly the right length.

    Parameters
    ----------
    problem : RecoveryProblem
        The UAVs' poses at the epoch, the mother's route from her pose then, the parameters and solver settings
        (validated on construction, work caps included).

    Returns
    -------
    RecoveryPlan
        J, the recovery order, each UAV's window, recovery time, pose and path (or the reason it is not
        recovered), the solver's status with its proven bound and gap, and the separation achieved. A plan
        that breaks the safe separation says so (separation_ok false, and the note names the pair).

    Raises
    ------
    ExactSolverLimitError
        For method "exact" beyond solver.exact_max_uavs.
    PlannerError
        For the planner's other deliberate refusals, each with a message a user can act on.

    Examples
    --------
    >>> import math
    >>> from planner.path import Path, Pose, Segment
    >>> from planner.problem import RecoveryProblem, UavState
    >>> route = Path(Pose(0.0, 0.0, 0.0), (Segment.line(200_000.0),))
    >>> plan = plan_recovery(RecoveryProblem((UavState(1, Pose(30_000.0, 0.0, 0.0)),), route))
    >>> plan.sequence, plan.solver.status.value, round(plan.uav(1).path.length_m / plan.uav(1).recovery_time_s)
    ((1,), 'optimal', 100)
    """
    started = time.perf_counter()
    windows = compute_windows(problem)
    rendezvous = RendezvousPlanner(problem, windows.samples)
    # solver.time_limit_s bounds the order search itself (not the windows before it); the repair of
    # separation conflicts after it gets a budget of the same length.
    params = problem.parameters
    rules = ScheduleRules(windows.table, params.service_time_s, params.alpha, params.beta)
    search = _search_order(problem, rules, rendezvous, time.perf_counter() + problem.solver.time_limit_s)
    chosen, paths, separation_note = _separate(problem, rules, search.candidates, rendezvous)
    note = _join(search.note, separation_note) if separation_note else search.note
    if not paths.separation.is_safe:
        note = _join(note, _unsafe_note(problem, paths))
    overall = paths.overall_closest
    if paths.separation.is_safe and overall and overall.distance_m < problem.parameters.safe_separation_m:
        note = _join(
            note,
            f"UAVs {overall.uav_a} and {overall.uav_b} are not recovered and, holding their "
            f"courses, come within {overall.distance_m:.0f} m of each other at "
            f"t = {overall.time_s:.0f} s",
        )
    status = _status(search, chosen, paths)
    if search.time_limited and status is SolverStatus.FEASIBLE:
        note = _join(
            note,
            f"the order search stopped at solver.time_limit_s = {problem.solver.time_limit_s:g} s "
            "with the best order found so far",
        )
    upper_bound = None if search.upper_bound is None else max(search.upper_bound, float(chosen.objective))
    report = SolverReport(
        search.method,
        status,
        time.perf_counter() - started,
        search.generations_run,
        upper_bound,
        note,
        search.time_limited,
        float(chosen.objective),
    )
    return _assemble(problem, windows, chosen, paths, report)


def _status(search: _OrderSearch, chosen: ScheduleOutcome, paths: RendezvousPaths) -> SolverStatus:
    """Optimal only for a safe plan that reaches a proven upper bound (proven without the separation
    constraint, so it bounds the constrained problem too)."""
    if chosen.recovered_count == 0:
        return SolverStatus.INFEASIBLE
    proven = search.upper_bound is not None and chosen.objective >= search.upper_bound - OPTIMALITY_TOLERANCE
    return SolverStatus.OPTIMAL if proven and paths.separation.is_safe else SolverStatus.FEASIBLE


def _unsafe_note(problem: RecoveryProblem, paths: RendezvousPaths) -> str:
    """Why the plan breaks the safe separation, and whether any plan could have kept it."""
    safe_m = problem.parameters.safe_separation_m
    pose_of = {uav.uav_id: uav.pose for uav in problem.uavs}
    already = [c for c in paths.separation.conflicts if pose_of[c.uav_a].distance_to_m(pose_of[c.uav_b]) < safe_m]
    worst = paths.separation.conflicts[0]
    note = (
        f"no candidate schedule keeps the safe separation: UAVs {worst.uav_a} and {worst.uav_b} come within "
        f"{worst.distance_m:.0f} m at t = {worst.time_s:.0f} s"
    )
    if already:
        pairs = ", ".join(
            f"{c.uav_a} and {c.uav_b} ({pose_of[c.uav_a].distance_to_m(pose_of[c.uav_b]):.0f} m)" for c in already[:5]
        )
        note += (
            f"; UAVs {pairs} are already closer than {safe_m:.0f} m at the epoch, so no plan can keep them "
            "apart: separate them before planning"
        )
    return note


def _join(first: str, second: str) -> str:
    return f"{first}; {second}" if first else second


def _search_order(
    problem: RecoveryProblem, rules: ScheduleRules, rendezvous: RendezvousPlanner, deadline: float
) -> _OrderSearch:
    solver = problem.solver
    n = len(problem.uavs)
    use_exact = solver.method == "exact" or (solver.method == "auto" and n <= solver.exact_max_uavs)
    if use_exact:
        # Raises ExactSolverLimitError (with the memory it would need) above exact_max_uavs.
        exact_result = exact.solve_exact(rules, max_uavs=solver.exact_max_uavs, alternatives=MAX_CANDIDATES)
        note = (
            ""
            if exact_result.status is not SolverStatus.FEASIBLE
            else f"optimality not proven: upper bound {exact_result.upper_bound:.6f}"
        )
        return _OrderSearch(
            exact_result.alternatives, "exact", exact_result.status, exact_result.upper_bound, 0, False, note
        )
    if solver.method == "auto":
        found = search_order(rules, solver.seed, max(deadline - time.perf_counter(), 0.0), MAX_CANDIDATES)
        return _OrderSearch(found.candidates, found.method, found.status, found.upper_bound, 0, found.time_limited)

    def is_sequence_safe(sequence: np.ndarray) -> bool:
        return rendezvous.is_safe(rules.evaluate(sequence).recovery_sample_index)

    # The paper's GA stops at Ng, or earlier once it reaches a proven optimum (here: the bound).
    settings = ga.GaSettings(
        generations=solver.generations,
        population=solver.population,
        elite=solver.elite,
        crossover_probability=solver.crossover_probability,
        mutation_probability=solver.mutation_probability,
    )
    bound = bounds.closing_upper_bound(rules)
    ga_result = ga.run_ga(
        rules, settings, np.random.default_rng(solver.seed), bound, is_sequence_safe=is_sequence_safe, deadline=deadline
    )
    outcomes = [ga_result.best_outcome, *(rules.evaluate(row) for row in ga_result.final_population)]
    return _OrderSearch(
        tuple(_rank_unique(outcomes)[:MAX_CANDIDATES]),
        "ga",
        ga_result.status,
        bound,
        ga_result.generations_run,
        ga_result.time_limited,
    )


def _rank_unique(outcomes: list[ScheduleOutcome]) -> list[ScheduleOutcome]:
    """Best objective first, one per recovered order (the order alone determines the paths)."""
    seen: set[tuple[int, ...]] = set()
    unique = []
    for outcome in sorted(outcomes, key=lambda o: -o.objective):
        if outcome.recovered_order not in seen:
            seen.add(outcome.recovered_order)
            unique.append(outcome)
    return unique


def _separate(
    problem: RecoveryProblem,
    rules: ScheduleRules,
    candidates: tuple[ScheduleOutcome, ...],
    rendezvous: RendezvousPlanner,
) -> tuple[ScheduleOutcome, RendezvousPaths, str]:
    """The best candidate that keeps the safe separation, and what it took.

    The best candidate as planned (its paths' variants searched); else the best repaired by changing the order
    near its conflicts (planner.deconflict), kept if no later candidate could beat it; else the later
    candidates in turn. If none is safe, the best one, repaired as far as it went. After the first plan,
    this gets a budget of solver.time_limit_s.
    """
    best = candidates[0]
    paths = rendezvous.plan(best.recovery_sample_index)
    if paths.separation.is_safe:
        return best, paths, ""
    deadline = time.perf_counter() + problem.solver.time_limit_s
    repaired = repair(rules, best, paths, rendezvous, deadline)
    repair_note = (
        f"the best schedule had {len(paths.separation.conflicts)} separation conflict(s) its paths' "
        f"variants could not remove; {repaired.moves} change(s) to the order near them "
        f"({repaired.trials} schedules tried) left {len(repaired.paths.separation.conflicts)}"
    )
    repaired_safe = repaired.paths.separation.is_safe
    for tried, outcome in enumerate(candidates[1:], start=2):
        if (repaired_safe and outcome.objective <= repaired.outcome.objective) or time.perf_counter() >= deadline:
            break
        candidate_paths = rendezvous.plan(outcome.recovery_sample_index, warm_start=paths)
        if candidate_paths.separation.is_safe:
            return (
                outcome,
                candidate_paths,
                (
                    f"the first {tried - 1} ranked schedule(s) could not keep the safe "
                    f"separation; candidate {tried} was used"
                ),
            )
    return repaired.outcome, repaired.paths, repair_note


def _assemble(
    problem: RecoveryProblem, windows: WindowSet, chosen: ScheduleOutcome, paths: RendezvousPaths, report: SolverReport
) -> RecoveryPlan:
    ids = problem.uav_ids
    reasons = _reasons(problem, windows, chosen)
    uav_plans = []
    for index, uav in enumerate(problem.uavs):
        uav_windows = windows.windows(index)
        if chosen.recovered[index]:
            shaped = paths.paths[index]
            sample = int(chosen.recovery_sample_index[index])
            uav_plans.append(
                UavPlan(
                    uav.uav_id,
                    True,
                    uav_windows,
                    None,
                    float(chosen.recovery_time_s[index]),
                    windows.samples.pose(sample),
                    shaped.path,
                    shaped.homotopy,
                    shaped.base_word,
                )
            )
        else:
            uav_plans.append(UavPlan(uav.uav_id, False, uav_windows, reasons[index]))
    closest = paths.overall_closest
    return RecoveryPlan(
        objective=float(chosen.objective),
        recovered_count=int(chosen.recovered_count),
        completion_time_s=float(chosen.completion_time_s),
        sequence=tuple(ids[i] for i in chosen.recovered_order),
        solver=report,
        min_separation_m=float(paths.overall_min_distance_m),
        min_separation_pair=(closest.uav_a, closest.uav_b) if closest else None,
        separation_ok=paths.separation.is_safe,
        uavs=tuple(uav_plans),
    )


def _reasons(problem: RecoveryProblem, windows: WindowSet, chosen: ScheduleOutcome) -> dict[int, str]:
    """Why each unrecovered UAV is not recovered, in words a crew can act on."""
    ids = problem.uav_ids
    table = windows.table
    route_end_s = float(windows.samples.times_s[-1])
    reasons: dict[int, str] = {}
    mother_free_s, busy_with = 0.0, None
    for index in chosen.sequence:
        if chosen.recovered[index]:
            mother_free_s = float(chosen.recovery_time_s[index]) + problem.parameters.service_time_s
            busy_with = ids[index]
            continue
        if not windows.can_reach[index]:
            reasons[index] = (
                f"no recovery window: it cannot reach any point of the mother's route before she "
                f"passes it (route flown until t = {route_end_s:.0f} s)"
            )
        elif not table.has_window[index]:
            reasons[index] = (
                "no recovery window: every route point it can reach in time needs an extra path "
                "length that no construction can fly (the coverage gap of short straight segments)"
            )
        else:
            last_s = float(table.times_s[table.last_feasible_index[index]])
            reasons[index] = (
                f"its recovery windows close at t = {last_s:.0f} s, before the mother is free again "
                f"(t = {mother_free_s:.0f} s, after recovering UAV {busy_with})"
            )
    return reasons
