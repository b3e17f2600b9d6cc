"""Several mothers, assembled: windows per (UAV, mother) -> assignment and orders -> exact-length paths, kept apart.

plan_fleet(problem) is the entry point for M >= 1 mothers. With one mother it is plan_recovery, bit for bit (the
plan is only re-labelled as a FleetPlan). With several:

* Windows: planner.fleet_windows, per (UAV, mother), in bounded memory.
* Assignment and orders: "exact" (planner.fleet_exact, the proven optimum, up to exact_max_uavs(M) UAVs) or
  "auto" (exact up to that limit and solver.exact_max_uavs, else planner.fleet_search: local search within and
  between the mothers, stopped at the proven bound planner.fleet_bounds or solver.time_limit_s). "ga" is the
  paper's single-mother GA and is refused for several mothers.
* Paths and separation: one rendezvous planner over every mother's route samples, with the mothers as fixed
  flights (planner.rendezvous): every recovered UAV keeps the safe separation from every other airborne UAV,
  whichever mother it joins, and from every mother but its own. The best candidate schedule is planned first,
  then the others in turn (a second budget of solver.time_limit_s); a plan that keeps none says so.
* The mothers' routes themselves: a warning for every pair that comes within the safe separation.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from planner.errors import ProblemError
from planner.fleet_deconflict import repair_fleet
from planner.fleet_exact import exact_max_uavs, solve_fleet_exact
from planner.fleet_problem import FleetProblem
from planner.fleet_result import FleetPlan, FleetUavPlan, MotherApproach, MotherPlan, RouteProximity
from planner.fleet_schedule import FleetOutcome, FleetRules
from planner.fleet_search import search_fleet
from planner.fleet_windows import FleetWindows, compute_fleet_windows
from planner.rendezvous import NOT_RECOVERED, RendezvousPaths, RendezvousPlanner
from planner.result import RecoveryPlan, SolverReport, SolverStatus
from planner.route import RouteSamples
from planner.separation import DEFAULT_GRID, Flight, closest_pair, find_conflicts, flight_boxes
from planner.solve import plan_recovery

# How many ranked candidate schedules are tried for separation (as planner.solve).
MAX_CANDIDATES = 40
OPTIMALITY_TOLERANCE = 1e-12


@dataclass(frozen=True)
class _Search:
    candidates: tuple[FleetOutcome, ...]  # ranked best first
    method: str
    status: SolverStatus
    upper_bound: float
    time_limited: bool


def plan_fleet(problem: FleetProblem) -> FleetPlan:
    """Plan the recovery of a swarm by several mothers: who recovers each UAV, when, where, and on which path.

    Parameters
    ----------
    problem : FleetProblem
        The UAVs' poses at the epoch, the mothers (routes, and their own speed and service time where given), the
        shared parameters and solver settings (validated on construction, work caps included).

    Returns
    -------
    FleetPlan
        J, per mother her sequence and completion, per UAV the mother recovering it (index and system id), its
        windows on every route, recovery time, pose and path (or why it is not recovered), the solver's status
        with its proven bound and gap, and the separation achieved. With one mother, plan_recovery's plan.

    Raises
    ------
    FleetExactLimitError
        For method "exact" beyond exact_max_uavs(M) UAVs (several mothers).
    ExactSolverLimitError
        For method "exact" beyond solver.exact_max_uavs with one mother.
    ProblemError
        For method "ga" with several mothers.

    Examples
    --------
    >>> from planner.fleet_problem import Mother
    >>> from planner.path import Path, Pose, Segment
    >>> from planner.problem import UavState
    >>> south = Mother(21, Path(Pose(0.0, 0.0, 0.0), (Segment.line(200_000.0),)))
    >>> north = Mother(22, Path(Pose(0.0, 60_000.0, 0.0), (Segment.line(200_000.0),)))
    >>> uavs = (UavState(1, Pose(30_000.0, 0.0, 0.0)), UavState(2, Pose(30_000.0, 60_000.0, 0.0)))
    >>> plan = plan_fleet(FleetProblem(uavs, (south, north)))
    >>> [(m.system_id, m.sequence) for m in plan.mothers], plan.solver.status.value, plan.uav(2).mother_id
    ([(21, (1,)), (22, (2,))], 'optimal', 22)
    """
    if problem.mother_count == 1:
        return _from_single(problem, plan_recovery(problem.mother_problem(0)))
    if problem.solver.method == "ga":
        raise ProblemError(
            "solver.method",
            "'ga' is the paper's GA for one mother; for several mothers use 'auto' (local search with a proven "
            "bound) or 'exact'",
        )
    started = time.perf_counter()
    windows = compute_fleet_windows(problem)
    rules = windows.rules(problem)
    search = _search(problem, rules)
    samples, offsets = _combined_samples(windows)
    mother_flights = _mother_flights(problem)
    owner = np.repeat(np.arange(problem.mother_count), [len(w.samples) for w in windows.by_mother])
    rendezvous = RendezvousPlanner(problem.mother_problem(0), samples, mother_flights, owner)
    chosen, paths, separation_note = _separate(problem, rules, search.candidates, rendezvous, offsets)

    note = separation_note
    if not paths.separation.is_safe:
        worst = paths.separation.conflicts[0]
        note = _join(
            note,
            f"no candidate schedule keeps the safe separation: {len(paths.separation.conflicts)} conflict(s), the "
            f"closest {_conflict_words(problem, paths.conflict_flights[0])} within {worst.distance_m:.0f} m at "
            f"t = {worst.time_s:.0f} s",
        )
    status = _status(search, chosen, paths)
    if search.time_limited and status is SolverStatus.FEASIBLE:
        note = _join(
            note,
            f"the search stopped at solver.time_limit_s = {problem.solver.time_limit_s:g} s with the best "
            "schedule found so far",
        )
    route_warnings = _route_warnings(problem, mother_flights)
    for warning in route_warnings:
        note = _join(
            note,
            f"the routes of mothers {warning.mother_a_id} and {warning.mother_b_id} come within "
            f"{warning.distance_m:.0f} m of each other at t = {warning.time_s:.0f} s",
        )
    report = SolverReport(
        search.method,
        status,
        time.perf_counter() - started,
        0,
        max(search.upper_bound, chosen.objective),
        note,
        search.time_limited,
        chosen.objective,
    )
    return _assemble(problem, windows, rules, chosen, paths, report, route_warnings, mother_flights, offsets)


def _conflict_words(problem: FleetProblem, flights: tuple[int, int]) -> str:
    """Who a conflict is between: two UAVs, or a UAV and a mother it does not join (flight N + m is mother m)."""
    n = len(problem.uavs)
    uav, other = min(flights), max(flights)
    if other >= n:
        return (
            f"UAV {problem.uavs[uav].uav_id} and mother {problem.mothers[other - n].system_id} (whom it does not join)"
        )
    return f"UAVs {problem.uavs[uav].uav_id} and {problem.uavs[other].uav_id}"


def _join(first: str, second: str) -> str:
    return f"{first}; {second}" if first else second


def _search(problem: FleetProblem, rules: FleetRules) -> _Search:
    solver = problem.solver
    n, m_count = len(problem.uavs), problem.mother_count
    use_exact = solver.method == "exact" or (
        solver.method == "auto" and n <= min(exact_max_uavs(m_count), solver.exact_max_uavs)
    )
    if use_exact:
        # Raises FleetExactLimitError (naming the limit) beyond exact_max_uavs(M).
        result = solve_fleet_exact(rules, alternatives=MAX_CANDIDATES)
        return _Search(result.alternatives, "exact", result.status, result.upper_bound, False)
    found = search_fleet(rules, solver.seed, solver.time_limit_s, MAX_CANDIDATES)
    return _Search(found.candidates, found.method, found.status, found.upper_bound, found.time_limited)


def _status(search: _Search, chosen: FleetOutcome, paths: RendezvousPaths) -> SolverStatus:
    """Optimal only for a safe plan that reaches the proven bound (proven without separation, so it bounds the
    separated problem too)."""
    if chosen.recovered_count == 0:
        return SolverStatus.INFEASIBLE
    proven = chosen.objective >= search.upper_bound - OPTIMALITY_TOLERANCE
    return SolverStatus.OPTIMAL if proven and paths.separation.is_safe else SolverStatus.FEASIBLE


def _combined_samples(windows: FleetWindows) -> tuple[RouteSamples, np.ndarray]:
    """Every mother's route samples end to end (the rendezvous planner's recovery points), and each mother's
    offset into them."""
    parts = [w.samples for w in windows.by_mother]
    offsets = np.concatenate(([0], np.cumsum([len(p) for p in parts])[:-1])).astype(np.int64)
    samples = RouteSamples(
        arc_length_m=np.concatenate([p.arc_length_m for p in parts]),
        east_m=np.concatenate([p.east_m for p in parts]),
        north_m=np.concatenate([p.north_m for p in parts]),
        heading_rad=np.concatenate([p.heading_rad for p in parts]),
        times_s=np.concatenate([p.times_s for p in parts]),
    )
    return samples, offsets


def _mother_flights(problem: FleetProblem) -> list[Flight]:
    flights = []
    for index, mother in enumerate(problem.mothers):
        speed = problem.mother_speed_m_s(index)
        flights.append(Flight(mother.system_id, mother.route, speed, mother.route.length_m / speed))
    return flights


def _recovery_samples(outcome: FleetOutcome, uav_count: int, offsets: np.ndarray) -> np.ndarray:
    """Each UAV's recovery point as an index into the combined samples (NOT_RECOVERED for none)."""
    samples = np.full(uav_count, NOT_RECOVERED, dtype=np.int64)
    for mother, schedule in enumerate(outcome.mothers):
        for uav, sample in zip(schedule.recovered_order, schedule.recovery_sample_index, strict=True):
            samples[uav] = offsets[mother] + sample
    return samples


def _separate(
    problem: FleetProblem,
    rules: FleetRules,
    candidates: tuple[FleetOutcome, ...],
    rendezvous: RendezvousPlanner,
    offsets: np.ndarray,
) -> tuple[FleetOutcome, RendezvousPaths, str]:
    """The best candidate that keeps the safe separation, and what it took (as planner.solve for one mother).

    The best candidate as planned (its paths' variants searched); else the best repaired by changing the
    assignment and orders near its conflicts (planner.fleet_deconflict), kept if no later candidate could beat
    it; else the later candidates in turn. If none is safe, the best one, repaired as far as it went. After the
    first plan, this gets a budget of solver.time_limit_s.
    """
    n = len(problem.uavs)

    def samples_of(outcome: FleetOutcome) -> np.ndarray:
        return _recovery_samples(outcome, n, offsets)

    best = candidates[0]
    paths = rendezvous.plan(samples_of(best))
    if paths.separation.is_safe:
        return best, paths, ""
    deadline = time.perf_counter() + problem.solver.time_limit_s
    repaired = repair_fleet(rules, best, paths, rendezvous, samples_of, deadline)
    repair_note = (
        f"the best schedule had {len(paths.separation.conflicts)} separation conflict(s) its paths' variants "
        f"could not remove; {repaired.moves} change(s) to the assignment and orders near them ({repaired.trials} "
        f"schedules tried) left {len(repaired.paths.separation.conflicts)}"
    )
    repaired_safe = repaired.paths.separation.is_safe
    for tried, outcome in enumerate(candidates[1:], start=2):
        if (repaired_safe and outcome.objective <= repaired.outcome.objective) or time.perf_counter() >= deadline:
            break
        candidate_paths = rendezvous.plan(samples_of(outcome), warm_start=paths)
        if candidate_paths.separation.is_safe:
            note = (
                f"the first {tried - 1} ranked schedule(s) could not keep the safe separation; candidate {tried} "
                "was used"
            )
            return outcome, candidate_paths, note
    return repaired.outcome, repaired.paths, repair_note


def _route_warnings(problem: FleetProblem, flights: list[Flight]) -> tuple[RouteProximity, ...]:
    """Every pair of mothers whose routes, flown as planned, come within the safe separation."""
    safe_m = problem.parameters.safe_separation_m
    boxes = [flight_boxes(flight) for flight in flights]
    found = find_conflicts(flights, boxes, safe_m)
    ids = problem.mother_ids
    warnings = []
    for approach in found:
        a, b = sorted((approach.flight_a, approach.flight_b))
        warnings.append(RouteProximity(a, b, ids[a], ids[b], approach.distance_m, approach.time_s))
    return tuple(sorted(warnings, key=lambda w: (w.mother_a, w.mother_b)))


def _uav_flights(
    problem: FleetProblem, outcome: FleetOutcome, paths: RendezvousPaths, horizon_s: float
) -> list[Flight]:
    speed = problem.parameters.uav_speed_m_s
    flights = []
    recovered_time: dict[int, float] = {}
    for schedule in outcome.mothers:
        recovered_time.update(zip(schedule.recovered_order, schedule.recovery_time_s, strict=True))
    for index, uav in enumerate(problem.uavs):
        if index in paths.paths:
            flights.append(Flight(uav.uav_id, paths.paths[index].path, speed, recovered_time[index]))
        else:
            flights.append(Flight.holding(uav.uav_id, uav.pose, speed, horizon_s))
    return flights


def _closest_to_other_mothers(
    problem: FleetProblem, outcome: FleetOutcome, paths: RendezvousPaths, mother_flights: list[Flight]
) -> float:
    """The closest approach of any UAV to a mother it does not join (inf when there is none to compare)."""
    horizon_s = max(flight.airborne_until_s for flight in mother_flights)
    uav_flights = _uav_flights(problem, outcome, paths, horizon_s)
    uav_boxes = [flight_boxes(flight) for flight in uav_flights]
    owner = outcome.recovered_by(len(problem.uavs))
    closest = math.inf
    for mother, flight in enumerate(mother_flights):
        others = [i for i in range(len(uav_flights)) if owner[i] != mother]
        if not others:
            continue
        flights = [flight, *(uav_flights[i] for i in others)]
        boxes = [flight_boxes(flight), *(uav_boxes[i] for i in others)]
        eligible = np.zeros(len(flights), dtype=bool)
        eligible[0] = True
        found = closest_pair(
            flights, boxes, problem.parameters.safe_separation_m, eligible, max_extent_m=_extent(flights)
        )
        closest = min(closest, found.distance_m)
    return closest


def _extent(flights: list[Flight]) -> float:
    """No box of these flights is wider than this (the box index's cells must hold the largest)."""
    return DEFAULT_GRID.box_extent_bound_m(max(flight.speed_m_s for flight in flights))


def _assemble(
    problem: FleetProblem,
    windows: FleetWindows,
    rules: FleetRules,
    chosen: FleetOutcome,
    paths: RendezvousPaths,
    report: SolverReport,
    route_warnings: tuple[RouteProximity, ...],
    mother_flights: list[Flight],
    offsets: np.ndarray,
) -> FleetPlan:
    ids, mother_ids = problem.uav_ids, problem.mother_ids
    owner = chosen.recovered_by(len(problem.uavs))
    reasons = _reasons(problem, windows, rules, chosen)
    recovery: dict[int, tuple[int, float]] = {}
    for schedule in chosen.mothers:
        for row, sample, time_s in zip(
            schedule.recovered_order, schedule.recovery_sample_index, schedule.recovery_time_s, strict=True
        ):
            recovery[row] = (sample, time_s)
    uav_plans = []
    for index, uav in enumerate(problem.uavs):
        uav_windows = tuple(w.windows(index) for w in windows.by_mother)
        mother = int(owner[index])
        if mother >= 0:
            sample, time_s = recovery[index]
            shaped = paths.paths[index]
            uav_plans.append(
                FleetUavPlan(
                    uav.uav_id,
                    True,
                    uav_windows,
                    mother,
                    mother_ids[mother],
                    None,
                    float(time_s),
                    windows.by_mother[mother].samples.pose(sample),
                    shaped.path,
                    shaped.homotopy,
                    shaped.base_word,
                )
            )
        else:
            uav_plans.append(FleetUavPlan(uav.uav_id, False, uav_windows, reason=reasons[index]))
    mothers = tuple(
        MotherPlan(
            index,
            mother_ids[index],
            tuple(ids[u] for u in schedule.recovered_order),
            tuple(float(t) for t in schedule.recovery_time_s),
            float(schedule.completion_time_s),
            problem.service_time_s(index),
            problem.mother_speed_m_s(index),
        )
        for index, schedule in enumerate(chosen.mothers)
    )
    mother_conflicts = tuple(
        MotherApproach(ids[c.uav_index], c.fixed_index, mother_ids[c.fixed_index], c.distance_m, c.time_s)
        for c in paths.fixed_conflicts
    )
    closest = paths.overall_closest
    return FleetPlan(
        objective=float(chosen.objective),
        recovered_count=int(chosen.recovered_count),
        completion_time_s=float(chosen.completion_time_s),
        mothers=mothers,
        solver=report,
        min_separation_m=float(paths.overall_min_distance_m),
        min_separation_pair=(closest.uav_a, closest.uav_b) if closest else None,
        separation_ok=paths.separation.is_safe,
        mother_conflicts=mother_conflicts,
        min_mother_separation_m=_closest_to_other_mothers(problem, chosen, paths, mother_flights),
        route_warnings=route_warnings,
        uavs=tuple(uav_plans),
    )


def _reasons(problem: FleetProblem, windows: FleetWindows, rules: FleetRules, chosen: FleetOutcome) -> dict[int, str]:
    """Why each unrecovered UAV is not recovered, in words a crew can act on."""
    owner = chosen.recovered_by(len(problem.uavs))
    ids = problem.mother_ids
    reasons: dict[int, str] = {}
    for index in np.flatnonzero(owner < 0).tolist():
        reachable = [m for m, w in enumerate(windows.by_mother) if w.can_reach[index]]
        with_window = [m for m, w in enumerate(windows.by_mother) if w.table.has_window[index]]
        if not reachable:
            reasons[index] = (
                "no recovery window: it cannot reach any mother's route before she passes it (routes flown until "
                + ", ".join(
                    f"t = {float(w.samples.times_s[-1]):.0f} s by mother {ids[m]}"
                    for m, w in enumerate(windows.by_mother)
                )
                + ")"
            )
        elif not with_window:
            reasons[index] = (
                "no recovery window: every route point it can reach in time needs an extra path length that no "
                "construction can fly (the coverage gap of short straight segments)"
            )
        else:
            parts = []
            for m in with_window:
                table = windows.by_mother[m].table
                last_s = float(table.times_s[table.last_feasible_index[index]])
                free_s = chosen.mothers[m].completion_time_s
                parts.append(
                    f"on mother {ids[m]}'s route at t = {last_s:.0f} s, before she is free again (t = {free_s:.0f} s)"
                )
            reasons[index] = "its recovery windows close " + "; ".join(parts)
    return reasons


def _from_single(problem: FleetProblem, plan: RecoveryPlan) -> FleetPlan:
    """plan_recovery's plan of a one-mother fleet, as a FleetPlan (the same values, re-labelled)."""
    mother = problem.mothers[0]
    by_id = {uav.uav_id: uav for uav in plan.uavs}
    times = tuple(float(by_id[uav_id].recovery_time_s or 0.0) for uav_id in plan.sequence)
    mother_plan = MotherPlan(
        0,
        mother.system_id,
        plan.sequence,
        times,
        plan.completion_time_s,
        problem.service_time_s(0),
        problem.mother_speed_m_s(0),
    )
    uavs = tuple(
        FleetUavPlan(
            u.uav_id,
            u.recovered,
            (u.windows,),
            0 if u.recovered else None,
            mother.system_id if u.recovered else None,
            u.reason,
            u.recovery_time_s,
            u.recovery_pose,
            u.path,
            u.homotopy,
            u.base_word,
        )
        for u in plan.uavs
    )
    return FleetPlan(
        objective=plan.objective,
        recovered_count=plan.recovered_count,
        completion_time_s=plan.completion_time_s,
        mothers=(mother_plan,),
        solver=plan.solver,
        min_separation_m=plan.min_separation_m,
        min_separation_pair=plan.min_separation_pair,
        separation_ok=plan.separation_ok,
        mother_conflicts=(),
        min_mother_separation_m=math.inf,
        route_warnings=(),
        uavs=uavs,
    )
