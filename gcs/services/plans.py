"""Making, storing and reading plans: explicit scenarios and live plans share one pipeline
(scenario -> planner in a worker -> PlanRecord in the store).

A plan the store refuses (locked, read-only, full) is not lost: the 503 says it was computed but not
stored, and carries the whole record, so the crew can fly it or plan again once the database is back.
"""

from __future__ import annotations

import tempfile
import time
import uuid
from collections.abc import Mapping
from pathlib import Path as FilePath

import anyio.to_thread
from pydantic import ValidationError

from gcs.api.models import LivePlanRequest, PlanRecord, PlanSource, PlanSummary, WindOut
from gcs.core.config import Settings
from gcs.errors import ServiceError
from gcs.scenario_io import FieldIssue, validation_issues
from gcs.schemas import OriginModel, PlanModel, ScenarioModel, SolverModel
from gcs.services.events import EventLog
from gcs.services.fleet_link import VehicleLink
from gcs.services.live_problem import (
    CommittedRecovery,
    LiveMotherRoute,
    LiveStateError,
    build_live_scenario,
    checked_uav_ids,
    frame_of,
    is_plannable,
    lineage_commitments,
    plannable_mother_ids,
    recovered_uav_reasons,
    split_commitments,
)
from gcs.services.mother_route import MotherRouteService, RouteSource
from gcs.services.planning import PlanningError, PlanningService, check_solver_limits
from gcs.services.wind_estimate import NoWindEstimateError, estimate_wind, wind_out
from gcs.store import Store, StoreError

PLOT_NAMES = ("paths", "timeline", "distance")


class PlanNotFoundError(ServiceError, LookupError):
    """No plan has this id: 404."""

    http_status = 404


class PlanNotStoredError(StoreError):
    """The plan was computed, but the store refused it: 503, with the record in the answer."""

    def __init__(self, record: PlanRecord, cause: StoreError):
        super().__init__(
            f"plan {record.id} was computed but could not be stored, so it is not kept: {cause}. "
            "The whole plan record is in detail.record; retry once the database is writable"
        )
        self.record = record

    def message(self) -> str:
        return str(self)

    def detail(self) -> object:
        return {"kind": self.kind, "record": self.record.model_dump(mode="json")}


class StoredRecordError(ServiceError, ValueError):
    """A stored plan that this version's rules refuse (stored before they existed): 409."""

    http_status = 409

    def __init__(self, plan_id: str, issues: list[FieldIssue]):
        super().__init__(
            f"plan {plan_id} was stored by an earlier version with values this version refuses ("
            + "; ".join(str(issue) for issue in issues[:5])
            + "): plan it again"
        )
        self.issues = issues

    def detail(self) -> object:
        return {
            "kind": self.kind,
            "issues": [{"field": issue.field, "message": issue.message} for issue in self.issues],
        }


def _refuse_unconfigured_mothers(lineage: list[PlanRecord], configured_ids: tuple[int, ...]) -> None:
    """A replan keeps the replaced plan's recoveries on those of its mothers still configured, and plans the others'
    UAVs on the mothers there are (an operator who reconfigured to one mother, say). When none of a plan for
    several mothers' mothers is configured any more, it is another operation, not a replan: refused (422)."""
    if not lineage or not lineage[0].plan.mothers_listed:
        return
    record = lineage[0]
    planned_ids = [mother.system_id for mother in record.plan.mothers or ()]
    if set(planned_ids) & set(configured_ids):
        return
    raise PlanningError(
        "a live plan cannot replace a plan for mothers none of which is configured",
        (
            FieldIssue(
                "replaces",
                f"plan {record.id} was planned for the mothers {', '.join(map(str, planned_ids))}, and the mothers "
                f"configured are {', '.join(map(str, configured_ids))} (RECOVERY_MOTHER_SYSTEM_ID, "
                "RECOVERY_MOTHER_SYSTEM_IDS): plan afresh (no `replaces`), or configure one of its mothers",
            ),
        ),
    )


def _with_commitments(
    scenario: ScenarioModel, committed: dict[int, CommittedRecovery], epoch_utc_s: float
) -> ScenarioModel:
    """The scenario with the recoveries kept outside it, in s from its epoch: the one mother's, or each mother's."""
    if not committed:
        return scenario
    if scenario.mothers is None:
        times = [c.planned_utc_s - epoch_utc_s for c in sorted(committed.values(), key=lambda c: c.planned_utc_s)]
        return scenario.model_copy(update={"committed_recovery_times_s": times})
    mothers = [
        mother.model_copy(
            update={
                "committed_recovery_times_s": sorted(
                    c.planned_utc_s - epoch_utc_s for c in committed.values() if c.mother_system_id == mother.system_id
                )
            }
        )
        for mother in scenario.mothers
    ]
    return scenario.model_copy(update={"mothers": mothers})


def default_origin(settings: Settings) -> OriginModel:
    return OriginModel(lat_deg=settings.origin_lat_deg, lon_deg=settings.origin_lon_deg, alt_m=settings.origin_alt_m)


class PlanService:
    def __init__(
        self,
        settings: Settings,
        store: Store,
        planning: PlanningService,
        link: VehicleLink,
        routes: MotherRouteService,
        events: EventLog | None = None,
    ):
        self._events = events
        self._settings = settings
        self._store = store
        self._planning = planning
        self._link = link
        self._routes = routes

    def _told_wind(self) -> WindOut | None:
        """The wind the vehicles tell now (GET /wind's), kept with a live plan; None when none tells one."""
        try:
            return wind_out(estimate_wind(self._link.vehicles().values()))
        except NoWindEstimateError:
            return None

    async def _save(
        self,
        source: PlanSource,
        scenario: ScenarioModel,
        plan: PlanModel,
        epoch_utc_s: float | None,
        lead_time_s: float | None,
        replaces: str | None = None,
        reason: str | None = None,
        auto_replan: bool | None = None,
        started_s: float | None = None,
    ) -> PlanRecord:
        record = PlanRecord(
            id=uuid.uuid4().hex[:12],
            wind=self._told_wind() if source == "live" else None,
            source=source,
            created_utc_s=time.time(),
            epoch_utc_s=epoch_utc_s,
            lead_time_s=lead_time_s,
            replaces=replaces,
            reason=reason,
            auto_replan=auto_replan,
            scenario=scenario,
            plan=plan,
        )
        try:
            await anyio.to_thread.run_sync(
                self._store.save_plan, record.id, record.created_utc_s, record.model_dump(mode="json")
            )
        except StoreError as error:
            raise PlanNotStoredError(record, error) from error
        if self._events is not None:
            self._events.publish(
                "replan" if replaces is not None else "plan",
                {
                    "plan_id": record.id,
                    "source": source,
                    "replaces": replaces,
                    "reason": reason,
                    "recovered": plan.recovered,
                    "uav_count": plan.uav_count,
                    "solver_status": plan.solver.status,
                    # From the request's start to the stored plan (monotonic), for the plan latency metric.
                    "duration_s": None if started_s is None else round(time.monotonic() - started_s, 6),
                },
            )
        return record

    def _check_solver(self, scenario_solver: SolverModel) -> None:
        settings = self._settings
        check_solver_limits(
            scenario_solver,
            {
                "generations": settings.max_generations,
                "population": settings.max_population,
                "time_limit_s": settings.max_solver_time_limit_s,
            },
        )

    async def create_from_scenario(self, scenario: ScenarioModel) -> PlanRecord:
        started_s = time.monotonic()
        self._check_solver(scenario.solver)
        plan = await self._planning.plan(scenario)
        return await self._save("scenario", scenario, plan, None, None, started_s=started_s)

    async def create_live(
        self, request: LivePlanRequest, route_sources: Mapping[int, RouteSource] | None = None
    ) -> PlanRecord:
        """A live plan (a replan with `replaces`). route_sources: where some mothers' routes come from (by system
        id), instead of request.mother_route_source (auto-replan predicts the route of a mother off hers alone)."""
        started_s = time.monotonic()
        settings = self._settings
        self._check_solver(request.solver)
        lineage = [] if request.replaces is None else await self.lineage(request.replaces)  # 404 if there is none
        several = len(settings.mother_system_id_list) > 1
        _refuse_unconfigured_mothers(lineage, settings.mother_system_id_list)
        self._link.require_connection()
        origin = request.origin or default_origin(settings)
        # Check the telemetry first (cheap, and the 409 a crew needs), then read the route.
        vehicles = self._link.vehicles()
        recovered = recovered_uav_reasons(vehicles, (capture.system_id for capture in self._link.recorder.captures()))
        # Several mothers: the plan is for those that are there (409 when none is), and says which are not.
        mother_ids: tuple[int, ...] = (settings.mother_system_id,)
        mothers_left_out: dict[int, str] = {}
        if several:
            mother_ids, mothers_left_out = plannable_mother_ids(
                settings.mother_system_id_list, vehicles, settings.stale_after_s
            )
        # A replan keeps the replaced plan's UAVs on final approach as they fly, each on her mother if she is in
        # this plan, and plans around them; those whose mother is not are planned again, on the mothers there are.
        split = split_commitments(
            lineage_commitments(lineage, vehicles, recovered, settings.commit_window_s, request.keep_uav_ids or ()),
            mother_ids,
            mothers_left_out,
            several,
        )
        committed = split.kept
        for sid, commitment in committed.items():
            with_mother = f" with mother {commitment.mother_system_id}" if several else ""
            planned_utc_s = commitment.planned_utc_s
            kept = f"its recovery at vehicle time {planned_utc_s:.1f} s stays as planned{with_mother}"
            recovered[sid] = f"committed: {kept}"
        if request.uav_ids is not None and (committed or split.displaced):
            # Named or not, a UAV whose mother is not in this plan is planned again (if its telemetry is fresh).
            again = [
                sid
                for sid in sorted(split.displaced)
                if sid not in request.uav_ids
                and sid in vehicles
                and is_plannable(vehicles[sid], settings.stale_after_s)
            ]
            named = [uav_id for uav_id in request.uav_ids if uav_id not in committed] + again
            if not named:
                raise LiveStateError(f"every UAV named is committed to its recovery in plan {request.replaces}")
            request = request.model_copy(update={"uav_ids": named})
        checked_uav_ids(request, self._link.vehicles(), mother_ids[0], settings.stale_after_s, recovered)
        fallback_origin = default_origin(settings)
        routes = [
            await anyio.to_thread.run_sync(
                self._routes.planning_route,
                frame_of(origin),
                request.refresh_route,
                (route_sources or {}).get(mother_id, request.mother_route_source),
                mother_id,
            )
            for mother_id in mother_ids
        ]
        route = routes[0]
        try:
            live = build_live_scenario(
                request=request,
                vehicles=self._link.vehicles(),
                mother_system_id=mother_ids[0],
                mother_route=route.path,
                route_speed_m_s=route.speed_m_s,
                default_origin=fallback_origin,
                default_lead_time_s=settings.lead_time_s,
                stale_after_s=settings.stale_after_s,
                recovered=recovered,
                more_mothers=[
                    LiveMotherRoute(mother_id, other.path, other.speed_m_s, other.item_legs)
                    for mother_id, other in zip(mother_ids[1:], routes[1:], strict=True)
                ],
                several_mothers=several,
                mother_item_legs=route.item_legs,
            )
        except ValidationError as error:
            # Telemetry the scenario format refuses (a mother parked at 0.5 m/s, a UAV beyond the local plane):
            # the fields are named as in a scenario.
            raise PlanningError("the live state is not a plannable scenario", tuple(validation_issues(error))) from None
        scenario = _with_commitments(live.scenario, committed, live.epoch_utc_s)
        notes = [
            f"mother {mother_id}: {other.note}" if several else other.note
            for mother_id, other in zip(mother_ids, routes, strict=True)
            if other.note
        ]
        if split.displaced:
            notes.append(
                "planned again, their mother not in this plan: "
                + ", ".join(f"UAV {sid} ({why})" for sid, why in sorted(split.displaced.items())[:50])
            )
        if mothers_left_out:
            notes.append(
                "left out, mothers: " + ", ".join(f"mother {sid} ({why})" for sid, why in mothers_left_out.items())
            )
        if notes:
            scenario = scenario.model_copy(update={"description": "; ".join([scenario.description, *notes])})
        plan = await self._planning.plan(scenario)
        auto_replan = request.auto_replan
        if auto_replan is None and lineage:
            auto_replan = lineage[0].auto_replan
        return await self._save(
            "live",
            scenario,
            plan,
            live.epoch_utc_s,
            live.lead_time_s,
            request.replaces,
            request.reason,
            auto_replan,
            started_s=started_s,
        )

    async def lineage(self, plan_id: str, depth: int = 10) -> list[PlanRecord]:
        """The plan and the plans it replaced, newest first, at most `depth` of them. PlanNotFoundError (404)
        for the first; an older one that is gone ends the list."""
        records = [await self.get(plan_id)]
        while len(records) < depth and records[-1].replaces is not None:
            try:
                records.append(await self.get(records[-1].replaces))
            except PlanNotFoundError:
                break
        return records

    async def get(self, plan_id: str) -> PlanRecord:
        document = await anyio.to_thread.run_sync(self._store.plan, plan_id)
        if document is None:
            raise PlanNotFoundError(f"no plan with id {plan_id!r}: see GET /plans")
        try:
            return PlanRecord.model_validate(document)
        except ValidationError as error:
            raise StoredRecordError(plan_id, validation_issues(error)) from None

    async def summaries(self) -> list[PlanSummary]:
        """From the store's summary columns: no plan document is read."""
        rows = await anyio.to_thread.run_sync(self._store.plan_summaries)
        return [PlanSummary.model_validate(row) for row in rows]


def render_plot(plan: PlanModel, name: str) -> bytes:
    """One of the plan's plots as PNG bytes (blocking: call from a worker thread)."""
    from gcs import plots  # matplotlib only when a plot is asked for

    makers = {"paths": plots.plot_paths, "timeline": plots.plot_timeline, "distance": plots.plot_distance}
    with tempfile.TemporaryDirectory() as directory:
        file = makers[name](plan, FilePath(directory) / f"{name}.png")
        return FilePath(file).read_bytes()
