"""Plans: make one (live or from an explicit scenario), list, read, plots and per-UAV mission files."""

from __future__ import annotations

from typing import Annotated, Literal

import anyio.to_thread
from fastapi import APIRouter, Body, Path, Query, Response, status
from pydantic import Discriminator, Tag

from gcs.api.errors import error_responses
from gcs.api.models import (
    ChordToleranceM,
    LivePlanRequest,
    LoiterRadiusStepM,
    MissionAltitudeM,
    PlanRecord,
    PlanSource,
    PlanSummary,
    SpeedType,
)
from gcs.deps import ServicesDep
from gcs.schemas import MAX_UAV_ID, ScenarioModel
from gcs.services.missions import FORMATS, MissionSettings
from gcs.services.plans import PLOT_NAMES, render_plot
from links.mission_encoding import MissionProfile

router = APIRouter(prefix="/plans", tags=["plans"])


def _body_kind(value: object) -> PlanSource:
    source = value.get("source") if isinstance(value, dict) else getattr(value, "source", None)
    return "live" if source == "live" else "scenario"


PlanRequest = Annotated[
    Annotated[LivePlanRequest, Tag("live")] | Annotated[ScenarioModel, Tag("scenario")],
    Discriminator(_body_kind),
]

_EXAMPLES = {
    "live": {
        "summary": "plan from live telemetry",
        "value": {"source": "live", "lead_time_s": 60, "solver": {"method": "auto"}},
    },
    "scenario": {
        "summary": "an explicit scenario (the planner's format)",
        "value": {
            "mother": {
                "route": {
                    "start": {"east_m": 100000, "north_m": 0, "heading_deg": 0},
                    "segments": [{"kind": "line", "length_m": 300000}],
                }
            },
            "uavs": [{"id": 1, "east_m": 112140, "north_m": 8810, "heading_deg": 216.32}],
        },
    },
}


@router.post("", status_code=status.HTTP_201_CREATED, responses=error_responses(404, 409, 502, 503, 504))
async def create_plan(
    services: ServicesDep, body: Annotated[PlanRequest, Body(openapi_examples=_EXAMPLES)]
) -> PlanRecord:
    """Plan from live telemetry (`{"source": "live", ...}`) or from an explicit scenario."""
    if isinstance(body, LivePlanRequest):
        return await services.plans.create_live(body)
    return await services.plans.create_from_scenario(body)


@router.get("", responses=error_responses(503))
async def list_plans(services: ServicesDep) -> list[PlanSummary]:
    """Every plan's summary, oldest first (from the store's columns: no plan document is read)."""
    return await services.plans.summaries()


@router.get("/{plan_id}", responses=error_responses(404, 409, 503))
async def get_plan(services: ServicesDep, plan_id: str) -> PlanRecord:
    return await services.plans.get(plan_id)


@router.get(
    "/{plan_id}/plot/{name}.png",
    response_class=Response,
    responses={200: {"content": {"image/png": {}}}, **error_responses(404, 409, 503)},
)
async def get_plot(services: ServicesDep, plan_id: str, name: Literal["paths", "timeline", "distance"]) -> Response:
    record = await services.plans.get(plan_id)
    assert name in PLOT_NAMES
    png = await anyio.to_thread.run_sync(render_plot, record.plan, name)
    return Response(png, media_type="image/png")


_MISSION_CONTENT = {"application/json": {"schema": {"type": "object"}}, "text/plain": {"schema": {"type": "string"}}}


@router.get(
    "/{plan_id}/missions/{uav_id}",
    response_class=Response,
    responses={
        200: {"content": _MISSION_CONTENT, "description": "the mission file"},
        **error_responses(404, 409, 503, 504),
    },
)
async def get_mission(
    services: ServicesDep,
    plan_id: str,
    uav_id: Annotated[int, Path(ge=1, le=MAX_UAV_ID)],
    profile: Annotated[MissionProfile, Query()] = MissionProfile.ARC,
    format: Annotated[Literal["json", "plan", "wpl"], Query()] = "json",
    altitude_m: Annotated[MissionAltitudeM | None, Query()] = None,
    leading_home_item: bool = False,
    chord_tolerance_m: Annotated[ChordToleranceM, Query()] = 1.0,
    loiter_radius_step_m: Annotated[LoiterRadiusStepM | None, Query()] = None,
    speed_type: Annotated[SpeedType, Query()] = "airspeed",
) -> Response:
    """The UAV's mission: `json` (items), `plan` (QGroundControl .plan) or `wpl` (QGC WPL 110), built with the
    same options as an upload (ArduPlane: `profile=loiter&leading_home_item=true&loiter_radius_step_m=10`)."""
    record = await services.plans.get(plan_id)
    altitude = altitude_m if altitude_m is not None else services.settings.mission_altitude_m
    settings = MissionSettings(
        profile=profile,
        altitude_m=altitude,
        leading_home_item=leading_home_item,
        chord_tolerance_m=chord_tolerance_m,
        loiter_radius_step_m=loiter_radius_step_m,
        speed_type=speed_type,
    )
    _mission, text = await services.missions.text(record.plan, uav_id, settings, format)
    suffix = {"json": "json", "plan": "plan", "wpl": "waypoints"}[format]
    return Response(
        text,
        media_type=FORMATS[format],
        headers={"Content-Disposition": f'inline; filename="plan-{plan_id}-uav-{uav_id}.{suffix}"'},
    )
