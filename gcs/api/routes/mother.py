"""GET /mother/route: the mother's route as read from her autopilot (cached; ?refresh=true reads again)."""

from __future__ import annotations

import anyio.to_thread
from fastapi import APIRouter

from gcs.api.errors import error_responses
from gcs.api.models import MotherRouteOut
from gcs.convert import path_to_model
from gcs.deps import ServicesDep
from gcs.schemas import OriginModel, RouteModel
from gcs.services.live_problem import frame_of
from gcs.services.plans import default_origin
from links.mission_encoding import without_rounding_turns

router = APIRouter(tags=["mother"])


@router.get("/mother/route", responses=error_responses(502, 503))
async def mother_route(services: ServicesDep, refresh: bool = False) -> MotherRouteOut:
    origin: OriginModel = default_origin(services.settings)
    route = await anyio.to_thread.run_sync(services.routes.route, frame_of(origin), refresh)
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
