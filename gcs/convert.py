"""Translation between the JSON formats (gcs.schemas) and the planner's value objects.

The only place where compass degrees become planner radians (through planner.angles) and where a
segment's {"kind", "radius_m", "turn"} becomes a signed curvature (+ = left) and back.
"""

from __future__ import annotations

import math
import re

from gcs.schemas import (
    FleetMotherModel,
    MotherApproachModel,
    PathModel,
    PlanModel,
    PlanMotherModel,
    PoseModel,
    RouteModel,
    RouteProximityModel,
    ScenarioModel,
    SegmentModel,
    SolverReportModel,
    UavPlanModel,
    UavStateModel,
)
from planner.angles import compass_deg_to_math_rad, math_rad_to_compass_deg
from planner.fleet_problem import FleetProblem, Mother
from planner.fleet_result import FleetPlan, FleetUavPlan
from planner.homotopy import Homotopy
from planner.limits import PlannerLimits
from planner.path import Path, Pose, Segment
from planner.problem import RecoveryParameters, RecoveryProblem, SolverSettings, UavState
from planner.result import RecoveryPlan, SolverReport, UavPlan

# Planner parameter names -> the scenario field that sets them.
_PARAMETER_FIELDS = {
    "uav_speed_m_s": "uav.speed_m_s",
    "uav_turn_radius_m": "uav.turn_radius_m",
    "mother_speed_m_s": "mother.speed_m_s",
    "service_time_s": "recovery.service_time_s",
    "sample_spacing_m": "recovery.sample_spacing_m",
    "alpha": "recovery.alpha",
    "beta": "recovery.beta",
    "safe_separation_m": "recovery.safe_separation_m",
}
_UAV_FIELDS = {"uav_id": "id", "heading_rad": "heading_deg", "east_m": "east_m", "north_m": "north_m"}


# ---------------------------------------------------------------- values


def pose_from_model(pose: PoseModel) -> Pose:
    return Pose(float(pose.east_m), float(pose.north_m), compass_deg_to_math_rad(pose.heading_deg))


def pose_to_model(pose: Pose) -> PoseModel:
    heading_deg = math_rad_to_compass_deg(pose.heading_rad)
    return PoseModel(east_m=pose.east_m, north_m=pose.north_m, heading_deg=heading_deg)


def segment_from_model(segment: SegmentModel) -> Segment:
    if segment.kind == "line":
        return Segment.line(segment.length_m)
    assert segment.radius_m is not None  # SegmentModel's validator: an arc has a radius
    sign = 1.0 if segment.turn == "left" else -1.0
    return Segment(sign / segment.radius_m, float(segment.length_m))


def segment_to_model(segment: Segment) -> SegmentModel:
    if segment.is_line:
        return SegmentModel(kind="line", length_m=segment.length_m)
    return SegmentModel(
        kind="arc",
        length_m=segment.length_m,
        radius_m=segment.radius_m,
        turn="left" if segment.curvature_per_m > 0 else "right",
    )


def uav_start_pose(uav: UavStateModel) -> Pose:
    return Pose(float(uav.east_m), float(uav.north_m), compass_deg_to_math_rad(uav.heading_deg))


def path_from_model(route: RouteModel | PathModel) -> Path:
    """A route or a planned path as a planner Path (for sampling, plotting, mission encoding)."""
    return Path(pose_from_model(route.start), tuple(segment_from_model(s) for s in route.segments))


def path_to_model(path: Path, homotopy: Homotopy | None = None, base_word: str | None = None) -> PathModel:
    return PathModel(
        start=pose_to_model(path.start),
        segments=[segment_to_model(segment) for segment in path.segments],
        length_m=path.length_m,
        homotopy=homotopy,
        base_word=base_word,
    )


# ---------------------------------------------------------------- scenario -> problem


def scenario_field(planner_field: str) -> str:
    """The scenario field a planner ProblemError.field refers to, e.g. 'uavs[3].uav_id' -> 'uavs[3].id'."""
    head, _, name = planner_field.partition(".")
    if head == "parameters" and name in _PARAMETER_FIELDS:
        return _PARAMETER_FIELDS[name]
    match = re.fullmatch(r"uavs\[(\d+)\]\.(\w+)", planner_field)
    if match and match.group(2) in _UAV_FIELDS:
        return f"uavs[{match.group(1)}].{_UAV_FIELDS[match.group(2)]}"
    if planner_field == "mother.route":
        return "mother.route.segments"
    if re.fullmatch(r"mothers\[\d+\]\.route", planner_field):
        return f"{planner_field}.segments"
    return planner_field


def _parameters(scenario: ScenarioModel, mother_speed_m_s: float) -> RecoveryParameters:
    return RecoveryParameters(
        uav_speed_m_s=scenario.uav.speed_m_s,
        uav_turn_radius_m=scenario.uav.turn_radius_m,
        mother_speed_m_s=mother_speed_m_s,
        service_time_s=scenario.recovery.service_time_s,
        sample_spacing_m=scenario.recovery.sample_spacing_m,
        alpha=scenario.recovery.alpha,
        beta=scenario.recovery.beta,
        safe_separation_m=scenario.recovery.safe_separation_m,
    )


def _uav_states(scenario: ScenarioModel) -> tuple[UavState, ...]:
    return tuple(UavState(uav.id, uav_start_pose(uav)) for uav in scenario.uavs)


def scenario_to_problem(scenario: ScenarioModel, limits: PlannerLimits | None = None) -> RecoveryProblem:
    """The problem of a scenario with a `mother` block. Raises planner.errors.ProblemError (its field in planner
    terms: see scenario_field); a problem beyond `limits` (default PlannerLimits()) raises its WorkLimitError
    subclass."""
    if scenario.mother is None:
        raise ValueError("this scenario gives `mothers`: plan it as a FleetProblem (scenario_to_fleet_problem)")
    return RecoveryProblem(
        uavs=_uav_states(scenario),
        mother_route=path_from_model(scenario.mother.route),
        parameters=_parameters(scenario, scenario.mother.speed_m_s),
        solver=SolverSettings(**scenario.solver.model_dump()),
        limits=limits or PlannerLimits(),
        committed_recovery_times_s=tuple(scenario.committed_recovery_times_s),
    )


def _mother(entry: FleetMotherModel) -> Mother:
    return Mother(
        entry.system_id,
        path_from_model(entry.route),
        entry.speed_m_s,
        entry.service_time_s,
        tuple(entry.committed_recovery_times_s),
    )


def scenario_to_fleet_problem(scenario: ScenarioModel, limits: PlannerLimits | None = None) -> FleetProblem:
    """The problem of a scenario with `mothers` (one or more). Raises ProblemError and WorkLimitError as
    scenario_to_problem does, their fields naming mothers[i] where they are one mother's."""
    if scenario.mothers is None:
        raise ValueError("this scenario gives one `mother`: plan it as a RecoveryProblem (scenario_to_problem)")
    return FleetProblem(
        uavs=_uav_states(scenario),
        mothers=tuple(_mother(entry) for entry in scenario.mothers),
        # Every mother has her own speed: the shared parameter is the first mother's.
        parameters=_parameters(scenario, scenario.mothers[0].speed_m_s),
        solver=SolverSettings(**scenario.solver.model_dump()),
        limits=limits or PlannerLimits(),
    )


def system_id_of(entry: UavPlanModel) -> int:
    """The MAVLink system id of a planned UAV: its own, or its UAV id when the scenario gave none."""
    return entry.system_id if entry.system_id is not None else entry.id


# ---------------------------------------------------------------- plan -> model


def _uav_plan_to_model(uav_plan: UavPlan, scenario: ScenarioModel) -> UavPlanModel:
    state = next(uav for uav in scenario.uavs if uav.id == uav_plan.uav_id)
    path = None
    if uav_plan.path is not None:
        path = path_to_model(uav_plan.path, uav_plan.homotopy, uav_plan.base_word)
    return UavPlanModel(
        id=uav_plan.uav_id,
        system_id=state.system_id,
        recovered=uav_plan.recovered,
        reason=uav_plan.reason,
        windows_s=[(window.start_s, window.end_s) for window in uav_plan.windows],
        start=PoseModel(east_m=state.east_m, north_m=state.north_m, heading_deg=state.heading_deg),
        recovery_time_s=uav_plan.recovery_time_s,
        recovery_pose=None if uav_plan.recovery_pose is None else pose_to_model(uav_plan.recovery_pose),
        path=path,
    )


def _solver_report_model(solver: SolverReport) -> SolverReportModel:
    return SolverReportModel(
        method=solver.method,
        status=solver.status.value,
        runtime_s=solver.runtime_s,
        generations_run=solver.generations_run,
        upper_bound=solver.upper_bound,
        gap=solver.gap,
        relative_gap=solver.relative_gap,
        time_limited=solver.time_limited,
        note=solver.note,
    )


def _finite_or_none(value_m: float) -> float | None:
    # JSON has no infinity: "nobody else airborne" is written as null.
    return value_m if math.isfinite(value_m) else None


def plan_to_model(plan: RecoveryPlan, scenario: ScenarioModel) -> PlanModel:
    """The plan as its JSON model, carrying the scenario parameters needed to build missions."""
    return PlanModel(
        name=scenario.name,
        objective=plan.objective,
        recovered=plan.recovered_count,
        uav_count=len(plan.uavs),
        completion_time_s=plan.completion_time_s,
        sequence=list(plan.sequence),
        solver=_solver_report_model(plan.solver),
        min_separation_m=_finite_or_none(plan.min_separation_m),
        min_separation_pair=plan.min_separation_pair,
        separation_ok=plan.separation_ok,
        uavs=[_uav_plan_to_model(uav_plan, scenario) for uav_plan in plan.uavs],
        origin=scenario.origin,
        uav=scenario.uav,
        mother=scenario.mother,
        recovery=scenario.recovery,
    )


# ---------------------------------------------------------------- fleet plan -> model


def _fleet_uav_plan_to_model(uav_plan: FleetUavPlan, state: UavStateModel) -> UavPlanModel:
    by_mother = [[(window.start_s, window.end_s) for window in windows] for windows in uav_plan.windows]
    if uav_plan.mother_index is not None:
        windows = by_mother[uav_plan.mother_index]
    else:
        windows = sorted(window for mother_windows in by_mother for window in mother_windows)
    path = None
    if uav_plan.path is not None:
        path = path_to_model(uav_plan.path, uav_plan.homotopy, uav_plan.base_word)
    return UavPlanModel(
        id=uav_plan.uav_id,
        system_id=state.system_id,
        mother_system_id=uav_plan.mother_id,
        recovered=uav_plan.recovered,
        reason=uav_plan.reason,
        windows_s=windows,
        windows_by_mother_s=by_mother,
        start=PoseModel(east_m=state.east_m, north_m=state.north_m, heading_deg=state.heading_deg),
        recovery_time_s=uav_plan.recovery_time_s,
        recovery_pose=None if uav_plan.recovery_pose is None else pose_to_model(uav_plan.recovery_pose),
        path=path,
    )


def fleet_plan_to_model(plan: FleetPlan, scenario: ScenarioModel) -> PlanModel:
    """The plan of a scenario with `mothers` as its JSON model: per UAV its mother, per mother her route, sequence
    and completion; `sequence` is every recovery in time order."""
    if scenario.mothers is None:
        raise ValueError("this scenario gives one `mother`: its plan is a RecoveryPlan (plan_to_model)")
    states = {uav.id: uav for uav in scenario.uavs}
    recovered = sorted(
        (u.recovery_time_s, u.mother_index, u.uav_id)
        for u in plan.uavs
        if u.recovery_time_s is not None and u.mother_index is not None
    )
    return PlanModel(
        name=scenario.name,
        objective=plan.objective,
        recovered=plan.recovered_count,
        uav_count=len(plan.uavs),
        completion_time_s=plan.completion_time_s,
        sequence=[uav_id for _, _, uav_id in recovered],
        solver=_solver_report_model(plan.solver),
        min_separation_m=_finite_or_none(plan.min_separation_m),
        min_separation_pair=plan.min_separation_pair,
        separation_ok=plan.separation_ok,
        mother_conflicts=[
            MotherApproachModel(uav_id=c.uav_id, mother_system_id=c.mother_id, distance_m=c.distance_m, time_s=c.time_s)
            for c in plan.mother_conflicts
        ],
        min_mother_separation_m=_finite_or_none(plan.min_mother_separation_m),
        route_warnings=[
            RouteProximityModel(
                mother_system_ids=(w.mother_a_id, w.mother_b_id), distance_m=w.distance_m, time_s=w.time_s
            )
            for w in plan.route_warnings
        ],
        uavs=[_fleet_uav_plan_to_model(uav_plan, states[uav_plan.uav_id]) for uav_plan in plan.uavs],
        origin=scenario.origin,
        uav=scenario.uav,
        mothers=[
            PlanMotherModel(
                system_id=mother_plan.system_id,
                speed_m_s=mother_plan.speed_m_s,
                route=scenario.mothers[mother_plan.index].route,
                service_time_s=mother_plan.service_time_s,
                recovered=mother_plan.recovered_count,
                sequence=list(mother_plan.sequence),
                recovery_times_s=list(mother_plan.recovery_times_s),
                completion_time_s=mother_plan.completion_time_s,
            )
            for mother_plan in plan.mothers
        ],
        recovery=scenario.recovery,
    )
