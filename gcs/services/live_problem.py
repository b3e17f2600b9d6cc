"""Live vehicle states -> a scenario for an epoch a lead time ahead (DESIGN.md section 4).

Plans are made for an epoch, not for "now": the vehicles keep flying while the service plans and uploads.
The epoch is the newest vehicle time seen (vehicle UTC, never the service's clock) plus the lead time.
Each UAV is predicted there by holding its course at its ground speed; the mother is placed on her route (on
the leg of her current mission item when her route is her mission and she reports one, since a route can run
over itself: links.mother_route.locate_on_mission_route), moved along it at her speed, and the route is cut at
that point. The result is an ordinary ScenarioModel, so live and explicit plans share one pipeline, and a live
plan stays reproducible from what it stores.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from gcs.api.models import LivePlanRequest, PlanRecord
from gcs.convert import path_to_model, system_id_of
from gcs.errors import ServiceError
from gcs.schemas import (
    FleetMotherModel,
    MotherModel,
    MotherRouteModel,
    OriginModel,
    PathModel,
    ScenarioModel,
    UavStateModel,
)
from gcs.services.fleet_link import ROLE_UAV, VehicleView
from links.geodesy import GeodesyError, GeodeticPoint, LocalFrame
from links.mission_encoding import ItemLeg
from links.mother_route import locate_on_mission_route
from links.telemetry import MAV_STATE_STANDBY
from planner.angles import compass_deg_to_math_rad
from planner.path import Path
from planner.route import RouteError, route_ahead

# The mother must be this close to her downloaded route for a live plan: farther off, the route she
# reported is not the one she flies.
MAX_ROUTE_OFFSET_M = 2000.0


class RouteTrackingError(ServiceError, ValueError):
    """The mother is not on her route (too far off it, flying against it, or past its end): 409."""

    http_status = 409


class FarFromOriginError(ServiceError, ValueError):
    """A vehicle is outside the local plane of the plan's origin (links.geodesy's 500 km): 422."""

    http_status = 422


class LiveStateError(ServiceError, RuntimeError):
    """Telemetry is missing or stale for some vehicles; `missing` and `stale` name their system ids: 409."""

    http_status = 409

    def __init__(self, message: str, missing: tuple[int, ...] = (), stale: tuple[int, ...] = ()):
        super().__init__(message)
        self.missing = missing
        self.stale = stale

    def detail(self) -> object:
        return {"missing": list(self.missing), "stale": list(self.stale)}


@dataclass(frozen=True)
class LiveScenario:
    scenario: ScenarioModel
    epoch_utc_s: float
    lead_time_s: float


@dataclass(frozen=True)
class LiveMotherRoute:
    """One more mother of a live plan for several: her system id, and the route she is planned on."""

    system_id: int
    path: Path
    speed_m_s: float | None  # the route's; None: her reported ground speed
    # Her mission's items' legs, to place her on the one she flies (MISSION_CURRENT); (): a route without items.
    item_legs: tuple[ItemLeg, ...] = ()


def plannable_mother_ids(
    mother_ids: Sequence[int], vehicles: Mapping[int, VehicleView], stale_after_s: float
) -> tuple[tuple[int, ...], dict[int, str]]:
    """Of the configured mothers, those a live plan can use (a fresh position with vehicle time), and why each
    other one is left out (by system id). LiveStateError (409) naming every mother when none can be used."""
    fresh = tuple(sid for sid in mother_ids if sid in vehicles and is_plannable(vehicles[sid], stale_after_s))
    left_out = {
        sid: "not heard" if sid not in vehicles else f"no fresh position, {vehicles[sid].age_s:.1f} s since heard"
        for sid in mother_ids
        if sid not in fresh
    }
    if not fresh:
        raise LiveStateError(
            "cannot plan from live telemetry: no mother has a fresh position ("
            + ", ".join(f"mother {sid}: {why}" for sid, why in left_out.items())
            + ")",
            missing=tuple(sid for sid in mother_ids if sid not in vehicles),
            stale=tuple(sid for sid in mother_ids if sid in vehicles),
        )
    return fresh, left_out


def frame_of(origin: OriginModel) -> LocalFrame:
    return LocalFrame(GeodeticPoint(origin.lat_deg, origin.lon_deg, origin.alt_m))


@dataclass(frozen=True)
class _Fix:
    """What a live plan reads of a vehicle: where it is, where it is going and when (vehicle UTC)."""

    lat_deg: float
    lon_deg: float
    track_deg: float
    pose_utc_s: float


def _fix_of(view: VehicleView) -> _Fix:
    """The view's fix. _check_fresh has refused vehicles without a position or vehicle time, and a position
    always comes with a heading: the LiveStateError is for a view that breaks that."""
    track_deg = view.track_deg
    if view.lat_deg is None or view.lon_deg is None or track_deg is None or view.pose_utc_s is None:
        raise LiveStateError(
            f"cannot plan from live telemetry: no position with vehicle time from vehicle {view.system_id}",
            missing=(view.system_id,),
        )
    return _Fix(view.lat_deg, view.lon_deg, track_deg, view.pose_utc_s)


def _local_position(frame: LocalFrame, fix: _Fix, label: str) -> tuple[float, float]:
    try:
        local = frame.point_to_local(GeodeticPoint(fix.lat_deg, fix.lon_deg))
    except GeodesyError as error:
        raise FarFromOriginError(f"{label}: {error} (pass `origin` in the request or set RECOVERY_ORIGIN_*)") from error
    return float(local.east_m), float(local.north_m)


def _check_fresh(
    system_ids: list[int], vehicles: Mapping[int, VehicleView], stale_after_s: float, labels: Mapping[int, str]
) -> None:
    missing = tuple(
        sid
        for sid in system_ids
        if sid not in vehicles or not vehicles[sid].has_pose or vehicles[sid].pose_utc_s is None
    )
    stale = tuple(sid for sid in system_ids if sid not in missing and vehicles[sid].age_s > stale_after_s)
    if not missing and not stale:
        return
    parts = []
    if missing:
        parts.append(
            "no position with vehicle time (GLOBAL_POSITION_INT and SYSTEM_TIME) from "
            + ", ".join(labels.get(sid, f"UAV {sid}") for sid in missing)
        )
    if stale:
        parts.append(
            f"telemetry older than {stale_after_s:g} s from "
            + ", ".join(f"{labels.get(sid, f'UAV {sid}')} ({vehicles[sid].age_s:.1f} s)" for sid in stale)
        )
    raise LiveStateError("cannot plan from live telemetry: " + "; ".join(parts), missing, stale)


def predict_straight(
    east_m: float, north_m: float, heading_deg: float, speed_m_s: float, dt_s: float
) -> tuple[float, float]:
    """Position after holding the course for dt_s."""
    heading_rad = compass_deg_to_math_rad(heading_deg)
    return (east_m + speed_m_s * dt_s * math.cos(heading_rad), north_m + speed_m_s * dt_s * math.sin(heading_rad))


def recovered_uav_reasons(
    vehicles: Mapping[int, VehicleView], captured_system_ids: Iterable[int] = ()
) -> dict[int, str]:
    """UAVs already recovered, each with how we know: a capture was reported (the simulator's, or the mother's
    capture system), or the UAV is disarmed or in MAV_STATE_STANDBY (aboard, or on the ground)."""
    captured = set(captured_system_ids)
    reasons: dict[int, str] = {}
    for sid, view in vehicles.items():
        if view.role != ROLE_UAV:
            continue
        if sid in captured:
            reasons[sid] = "capture reported"
        elif not view.armed:
            reasons[sid] = "disarmed"
        elif view.system_status == MAV_STATE_STANDBY:
            reasons[sid] = "in STANDBY"
    return reasons


def committed_recoveries(
    replaced: PlanRecord,
    vehicles: Mapping[int, VehicleView],
    recovered: Mapping[int, str],
    commit_window_s: float,
    keep_ids: Iterable[int] = (),
) -> dict[int, float]:
    """The replaced plan's recoveries that are committed: UAVs not yet recovered whose planned recovery is at most
    commit_window_s ahead of the vehicles' clock now (on final approach), and those in keep_ids whose recovery is
    still ahead. System id -> planned vehicle time."""
    kept = set(keep_ids)
    if replaced.epoch_utc_s is None:
        return {}
    clocks = [view.pose_utc_s for view in vehicles.values() if view.pose_utc_s is not None and not view.stale]
    if not clocks:
        return {}
    now_utc_s = max(clocks)
    committed = {}
    for entry in replaced.plan.uavs:
        sid = system_id_of(entry)
        if not entry.recovered or entry.recovery_time_s is None or sid in recovered:
            continue
        planned_utc_s = replaced.epoch_utc_s + entry.recovery_time_s
        ahead_s = planned_utc_s - now_utc_s
        if ahead_s >= 0.0 and (ahead_s <= commit_window_s or sid in kept):
            committed[sid] = planned_utc_s
    return committed


@dataclass(frozen=True)
class CommittedRecovery:
    """A recovery of a replaced plan that a replan keeps as planned: when (vehicle UTC), and by which mother (the
    one its plan named; None: a plan for one mother that gave her no system id)."""

    planned_utc_s: float
    mother_system_id: int | None
    planned_for_mothers: bool  # its plan was for `mothers` (each UAV's entry named its mother)


@dataclass(frozen=True)
class CommitmentSplit:
    """A replan's commitments once its mothers are known: those kept on a mother it plans for, each with her
    system id, and those planned again (by system id, why: their mother is not in this plan)."""

    kept: dict[int, CommittedRecovery]
    displaced: dict[int, str]


def split_commitments(
    commitments: Mapping[int, CommittedRecovery],
    mother_ids: Sequence[int],
    mothers_left_out: Mapping[int, str],
    several_mothers: bool,
) -> CommitmentSplit:
    """Keep each commitment on its mother when this replan plans for her (`mother_ids`, the first the default for
    a plan for one mother that named none); the others are displaced, with why (`mothers_left_out`: the configured
    mothers left out of this plan, and why). With one mother configured (not several_mothers), the commitments of a
    plan for one mother are hers whatever her system id, as they always were."""
    kept: dict[int, CommittedRecovery] = {}
    displaced: dict[int, str] = {}
    for sid, commitment in commitments.items():
        if not several_mothers and not commitment.planned_for_mothers:
            kept[sid] = commitment
            continue
        mother_id = mother_ids[0] if commitment.mother_system_id is None else commitment.mother_system_id
        if mother_id in mother_ids:
            kept[sid] = dataclasses.replace(commitment, mother_system_id=mother_id)
        else:
            why = mothers_left_out.get(mother_id, "not configured now")
            displaced[sid] = f"committed to mother {mother_id}: {why}"
    return CommitmentSplit(kept, displaced)


def _mother_of_entries(record: PlanRecord) -> dict[int, int | None]:
    """Each planned UAV's mother (by system id) in a plan: its own entry's for a plan for `mothers`, else the plan's
    one mother's."""
    one_mother = None if record.plan.mother is None else record.plan.mother.system_id
    return {
        system_id_of(entry): entry.mother_system_id if record.plan.mothers_listed else one_mother
        for entry in record.plan.uavs
    }


def lineage_commitments(
    lineage: Sequence[PlanRecord],
    vehicles: Mapping[int, VehicleView],
    recovered: Mapping[int, str],
    commit_window_s: float,
    keep_ids: Iterable[int] = (),
) -> dict[int, CommittedRecovery]:
    """committed_recoveries over a plan and the plans it replaced (newest first): each UAV by the newest plan
    that holds it, so a UAV kept by one replan stays committed through the next, with the mother that plan gave it."""
    committed: dict[int, CommittedRecovery] = {}
    covered: set[int] = set()
    keep = list(keep_ids)
    for record in lineage:
        mothers = _mother_of_entries(record)
        for sid, planned_utc_s in committed_recoveries(record, vehicles, recovered, commit_window_s, keep).items():
            if sid not in covered:
                committed[sid] = CommittedRecovery(planned_utc_s, mothers[sid], record.plan.mothers_listed)
        covered |= set(mothers)
    return committed


def checked_uav_ids(
    request: LivePlanRequest,
    vehicles: Mapping[int, VehicleView],
    mother_system_id: int,
    stale_after_s: float,
    recovered: Mapping[int, str] | None = None,
) -> list[int]:
    """The UAVs to plan for, once their and the mother's telemetry is known fresh (else LiveStateError).

    Named UAVs must all be fresh, and are planned as named (a UAV relaunched after a capture is planned when
    named). Without names, every UAV heard, not stale and not recovered (`recovered`, from
    recovered_uav_reasons) is planned: a stale vehicle (a lost link, or a one-off spoofed HEARTBEAT until it
    expires) blocks only plans that name it, and a recovered one is not scheduled again; the plan's
    description lists those left out."""
    recovered = recovered or {}
    if request.uav_ids is not None:
        uav_ids = sorted(set(request.uav_ids))
    else:
        uav_ids = sorted(
            sid
            for sid, view in vehicles.items()
            if view.role == ROLE_UAV and sid not in recovered and is_plannable(view, stale_after_s)
        )
    if not uav_ids:
        stale = tuple(sid for sid in stale_uav_ids(vehicles, stale_after_s) if sid not in recovered)
        if stale:
            heard = f"every UAV heard is stale ({', '.join(f'UAV {sid}' for sid in stale)})"
        elif recovered:
            heard = f"every UAV heard is already recovered ({_recovered_text(recovered)})"
        else:
            heard = "no UAV has been heard (no HEARTBEAT yet)"
        raise LiveStateError(f"cannot plan from live telemetry: {heard}", stale=stale)
    labels = {mother_system_id: f"mother {mother_system_id}"}
    _check_fresh([*uav_ids, mother_system_id], vehicles, stale_after_s, labels)
    return uav_ids


def _recovered_text(recovered: Mapping[int, str]) -> str:
    return ", ".join(f"UAV {sid} ({reason})" for sid, reason in sorted(recovered.items())[:50])


def is_plannable(view: VehicleView, stale_after_s: float) -> bool:
    """A position with vehicle time, fresh: what a live plan needs of a vehicle."""
    return view.has_pose and view.pose_utc_s is not None and not view.stale and view.age_s <= stale_after_s


def stale_uav_ids(vehicles: Mapping[int, VehicleView], stale_after_s: float) -> tuple[int, ...]:
    """UAVs heard and not yet expired, but stale or without a position: left out of plans that do not name
    them."""
    return tuple(
        sorted(sid for sid, view in vehicles.items() if view.role == ROLE_UAV and not is_plannable(view, stale_after_s))
    )


def build_live_scenario(
    request: LivePlanRequest,
    vehicles: Mapping[int, VehicleView],
    mother_system_id: int,
    mother_route: Path,
    route_speed_m_s: float | None,
    default_origin: OriginModel,
    default_lead_time_s: float,
    stale_after_s: float,
    recovered: Mapping[int, str] | None = None,
    more_mothers: Sequence[LiveMotherRoute] = (),
    several_mothers: bool = False,
    mother_item_legs: tuple[ItemLeg, ...] = (),
) -> LiveScenario:
    """The scenario at the epoch. Raises LiveStateError (409: which vehicles) or RouteTrackingError.

    `recovered` (recovered_uav_reasons) are left out unless named, and listed in the description. With
    `more_mothers`, or `several_mothers` (the service is configured for several, of which only the first may be
    there), the scenario gives `mothers`, the first being mother_system_id on mother_route; otherwise `mother`.
    mother_item_legs are mother_route's mission items' legs (PlanningRoute.item_legs): with them and her reported
    MISSION_CURRENT she is placed on the leg she flies, where her route runs over itself.
    """
    recovered = recovered or {}
    uav_ids = checked_uav_ids(request, vehicles, mother_system_id, stale_after_s, recovered)
    more_ids = [m.system_id for m in more_mothers]
    _check_fresh(more_ids, vehicles, stale_after_s, {sid: f"mother {sid}" for sid in more_ids})
    origin = request.origin or default_origin
    frame = frame_of(origin)
    lead_time_s = request.lead_time_s or default_lead_time_s
    fixes = {sid: _fix_of(vehicles[sid]) for sid in [*uav_ids, mother_system_id, *more_ids]}
    epoch_utc_s = max(fix.pose_utc_s for fix in fixes.values()) + lead_time_s

    mother_routes = [LiveMotherRoute(mother_system_id, mother_route, route_speed_m_s, mother_item_legs), *more_mothers]
    ahead = [
        _mother_ahead(frame, vehicles[m.system_id], fixes[m.system_id], m, request.mother_speed_m_s, epoch_utc_s)
        for m in mother_routes
    ]
    mother_speed_m_s, route_model = ahead[0]

    uavs = []
    for sid in uav_ids:
        fix = fixes[sid]
        east_m, north_m = _local_position(frame, fix, f"UAV {sid}")
        reported_m_s = vehicles[sid].ground_speed_m_s or 0.0
        speed_m_s = reported_m_s if reported_m_s > 1 else request.uav.speed_m_s
        east_m, north_m = predict_straight(east_m, north_m, fix.track_deg, speed_m_s, epoch_utc_s - fix.pose_utc_s)
        uavs.append(
            UavStateModel(id=sid, east_m=east_m, north_m=north_m, heading_deg=fix.track_deg % 360.0, system_id=sid)
        )
    left_out = [sid for sid in stale_uav_ids(vehicles, stale_after_s) if sid not in uav_ids and sid not in recovered]
    description = f"from live telemetry, {lead_time_s:g} s lead time"
    recovered_left_out = {sid: reason for sid, reason in recovered.items() if sid not in uav_ids}
    if recovered_left_out:
        description += "; left out, already recovered or committed: " + _recovered_text(recovered_left_out)
    if left_out:
        description += "; left out, no fresh position: " + ", ".join(
            f"UAV {sid} ({vehicles[sid].age_s:.1f} s since heard)" for sid in left_out[:50]
        )
    # model_validate checks the path's start and segments as a route's (LocalPoseModel, RouteSegmentModel).
    # One of `mother` or `mothers`, the other left unset (so that a one-mother scenario is written as before).
    mothers: dict[str, Any]
    if more_mothers or several_mothers:
        mothers = {
            "mothers": [
                FleetMotherModel(
                    system_id=m.system_id,
                    speed_m_s=speed_m_s,
                    route=MotherRouteModel.model_validate({"start": model.start, "segments": model.segments}),
                )
                for m, (speed_m_s, model) in zip(mother_routes, ahead, strict=True)
            ]
        }
    else:
        mothers = {
            "mother": MotherModel(
                speed_m_s=mother_speed_m_s,
                system_id=mother_system_id,
                route=MotherRouteModel.model_validate({"start": route_model.start, "segments": route_model.segments}),
            )
        }
    scenario = ScenarioModel(
        name=request.name or f"live plan, epoch {epoch_utc_s:.1f} s UTC",
        description=description,
        origin=origin,
        uav=request.uav,
        **mothers,
        recovery=request.recovery,
        uavs=uavs,
        solver=request.solver,
    )
    return LiveScenario(scenario, epoch_utc_s, lead_time_s)


def _mother_ahead(
    frame: LocalFrame,
    mother: VehicleView,
    mother_fix: _Fix,
    route: LiveMotherRoute,
    requested_speed_m_s: float | None,
    epoch_utc_s: float,
) -> tuple[float, PathModel]:
    """A mother's speed and her route ahead of where she will be at the epoch. LiveStateError without a speed,
    RouteTrackingError when she is not on her route."""
    mother_system_id = route.system_id
    mother_east, mother_north = _local_position(frame, mother_fix, f"mother {mother_system_id}")
    mother_speed_m_s = requested_speed_m_s or route.speed_m_s or mother.ground_speed_m_s
    if not mother_speed_m_s or mother_speed_m_s <= 0:
        raise LiveStateError(
            f"mother {mother_system_id} reports no speed and her route gives none: pass mother_speed_m_s",
            stale=(mother_system_id,),
        )
    try:
        position = locate_on_mission_route(
            route.path,
            route.item_legs,
            mother.mission_current_seq,
            float(mother_east),
            float(mother_north),
            compass_deg_to_math_rad(mother_fix.track_deg),
            max_leg_offset_m=MAX_ROUTE_OFFSET_M,
        )
        if position.distance_m > MAX_ROUTE_OFFSET_M:
            raise RouteTrackingError(
                f"mother {mother_system_id} is {position.distance_m:.0f} m from her route; is the downloaded "
                "route the one she flies?"
            )
        along_epoch_m = position.along_track_m + mother_speed_m_s * (epoch_utc_s - mother_fix.pose_utc_s)
        return mother_speed_m_s, path_to_model(route_ahead(route.path, along_epoch_m))
    except RouteError as error:
        raise RouteTrackingError(f"mother {mother_system_id}: {error}") from error


__all__ = [
    "CommittedRecovery",
    "CommitmentSplit",
    "FarFromOriginError",
    "LiveScenario",
    "LiveStateError",
    "RouteTrackingError",
    "build_live_scenario",
    "checked_uav_ids",
    "committed_recoveries",
    "frame_of",
    "is_plannable",
    "lineage_commitments",
    "predict_straight",
    "recovered_uav_reasons",
    "split_commitments",
]
