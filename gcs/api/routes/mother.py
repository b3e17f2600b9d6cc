"""The mothers' routes as read from their autopilots (cached; ?refresh=true reads again): GET /mother/route is
the first mother's, GET /mothers/{system_id}/route any configured mother's; GET /mothers lists them."""

from __future__ import annotations

from collections.abc import Sequence

import anyio.to_thread
from fastapi import APIRouter

from gcs.api.errors import error_responses
from gcs.api.models import MotherOut, MotherRouteOut, MothersOut
from gcs.convert import path_to_model
from gcs.deps import Services, ServicesDep
from gcs.schemas import OriginModel, RouteModel
from gcs.services.fleet_link import VehicleView
from gcs.services.live_problem import frame_of
from gcs.services.metrics import is_stale
from gcs.services.plans import default_origin
from links.mission_encoding import without_rounding_turns

router = APIRouter(tags=["mother"])


async def _route_out(services: Services, refresh: bool, mother_system_id: int | None) -> MotherRouteOut:
    origin: OriginModel = default_origin(services.settings)
    route = await anyio.to_thread.run_sync(services.routes.route, frame_of(origin), refresh, mother_system_id)
    # Shown without the micrometre turns that only absorb coordinate rounding (planning uses the exact path).
    path = path_to_model(without_rounding_turns(route.path))
    return MotherRouteOut(
        system_id=route.system_id,
        origin=origin,
        speed_m_s=route.speed_m_s,
        item_count=route.item_count,
        length_m=route.path.length_m,
        # model_validate checks the path's start and segments as a route's.
        route=RouteModel.model_validate({"start": path.start, "segments": path.segments}),
    )


@router.get("/mother/route", responses=error_responses(502, 503))
async def mother_route(services: ServicesDep, refresh: bool = False) -> MotherRouteOut:
    return await _route_out(services, refresh, None)


def mother_states(
    vehicles: dict[int, VehicleView], mother_system_ids: Sequence[int], stale_after_s: float
) -> list[MotherOut]:
    """Every configured mother, the first first: heard, and stale (no live plan uses her)."""
    return [
        MotherOut(
            system_id=sid,
            heard=sid in vehicles,
            stale=sid not in vehicles or is_stale(vehicles[sid], stale_after_s),
        )
        for sid in mother_system_ids
    ]


@router.get("/mothers")
async def mothers(services: ServicesDep) -> MothersOut:
    mothers = mother_states(services.link.vehicles(), services.link.mother_system_ids, services.settings.stale_after_s)
    return MothersOut(mothers=mothers)


@router.get("/mothers/{system_id}/route", responses=error_responses(404, 502, 503))
async def a_mother_route(system_id: int, services: ServicesDep, refresh: bool = False) -> MotherRouteOut:
    return await _route_out(services, refresh, system_id)
