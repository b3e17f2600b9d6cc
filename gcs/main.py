"""The ground-control service: create_app() assembles the FastAPI app.

The SQLite store, the MAVLink links and the planner workers are created in the app's lifespan and
reach the routes through gcs.deps; routes call services and hold no algorithm. Every error is JSON,
{"error": message, "detail": ...}: 422 for bad bodies, unplannable scenarios, paths that cannot be
encoded as missions and positions outside the origin's local plane (500 km), 404 for unknown ids,
409 for live plans without fresh telemetry (naming the vehicles) or a busy upload, 401 without the token,
502 when a vehicle does not answer a mission transfer, 503 when no MAVLink link is configured or the
planner workers had to be restarted, 504 when a plan exceeds RECOVERY_PLAN_TIMEOUT_S. Anything
else is a 500 with the same JSON shape, its traceback in the service log.
"""

from __future__ import annotations

import contextlib
import logging

from fastapi import FastAPI, Request, status
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from gcs.api.routes import execution, health, mother, plans, uploads, vehicles
from gcs.core.config import Settings
from gcs.deps import Authorized, Services
from gcs.scenario_io import validation_issues
from gcs.services.live_problem import FarFromOriginError, LiveStateError, RouteTrackingError
from gcs.services.missions import MissionBuildError, MissionEncodingError
from gcs.services.mother_route import MotherRouteService, RouteUnavailableError
from gcs.services.planning import PlannerUnavailableError, PlanningError, PlanningService, PlanTimeoutError
from gcs.services.plans import PlanNotFoundError, PlanService
from gcs.services.uploads import UploadConflictError, UploadService
from gcs.services.vehicle_link import LinkUnavailableError, MissionTransferError, VehicleLink
from gcs.store import Store
from links.geodesy import GeodesyError
from links.mission_encoding import EncodingError

log = logging.getLogger(__name__)

DESCRIPTION = """Plans the aerial recovery of a UAV swarm by a mother aircraft from live MAVLink telemetry
(or an explicit scenario), uploads each UAV's path as a mission, and tracks the captures.
Units: metres, seconds; headings in compass degrees (0 = north, clockwise)."""


def _error(status_code: int, message: str, detail=None) -> JSONResponse:
    body = {"error": message}
    if detail is not None:
        body["detail"] = detail
    return JSONResponse(body, status_code=status_code)


class _BodyErrors:
    """A RequestValidationError with the 'body' prefix and the body-kind tag taken off each location,
    so fields read 'uavs[3].id' exactly as in a scenario file."""

    def __init__(self, error: RequestValidationError):
        self._error = error

    def errors(self) -> list[dict]:
        cleaned = []
        for detail in self._error.errors():
            location = list(detail.get("loc", ()))
            if location[:1] == ["body"]:
                location = location[1:]
                if location[:1] in (["live"], ["scenario"]):
                    location = location[1:]
            cleaned.append({**detail, "loc": tuple(location)})
        return cleaned


def _install_error_handlers(app: FastAPI) -> None:
    @app.exception_handler(RequestValidationError)
    async def invalid_request(_request: Request, error: RequestValidationError):
        issues = validation_issues(_BodyErrors(error))
        return _error(422, "invalid request: " + "; ".join(str(issue) for issue in issues),
                      [{"field": issue.field, "message": issue.message} for issue in issues])

    @app.exception_handler(StarletteHTTPException)
    async def http_error(_request: Request, error: StarletteHTTPException):
        response = _error(error.status_code, str(error.detail))
        for name, value in (error.headers or {}).items():
            response.headers[name] = value
        return response

    @app.exception_handler(PlanningError)
    async def unplannable(_request: Request, error: PlanningError):
        detail = [{"field": issue.field, "message": issue.message} for issue in error.issues] or None
        message = str(error) + (": " + "; ".join(str(i) for i in error.issues) if error.issues else "")
        return _error(422, message, detail)

    @app.exception_handler(LiveStateError)
    async def stale(_request: Request, error: LiveStateError):
        return _error(409, str(error), {"missing": list(error.missing), "stale": list(error.stale)})

    @app.exception_handler(Exception)
    async def unexpected(request: Request, error: Exception):
        # The last resort, so that errors are always JSON; the traceback goes to the log, not the client.
        log.error("unhandled error on %s %s", request.method, request.url.path, exc_info=error)
        return _error(500, "internal error: the service log has the traceback",
                      {"exception": type(error).__name__, "path": request.url.path})

    # GeodesyError and EncodingError are mapped where they arise, with context; these are the backstop.
    simple = {PlanNotFoundError: 404, MissionBuildError: 404, MissionEncodingError: 422, FarFromOriginError: 422,
              GeodesyError: 422, EncodingError: 422, RouteTrackingError: 409, UploadConflictError: 409,
              MissionTransferError: 502, RouteUnavailableError: 502, LinkUnavailableError: 503,
              PlannerUnavailableError: 503, PlanTimeoutError: 504}
    for error_type, status_code in simple.items():
        async def handler(_request: Request, error: Exception, status_code=status_code):
            return _error(status_code, str(error))

        app.add_exception_handler(error_type, handler)


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or Settings()

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI):
        # The exit stack is the finally block: whatever was opened is closed in reverse order, even when
        # start-up fails half-way or one close raises. Uploads are waited for before the links close.
        async with contextlib.AsyncExitStack() as opened:
            store = Store(settings.database_path)
            opened.callback(store.close)
            planning = PlanningService(settings.planning_executor, settings.planning_workers, settings.plan_timeout_s,
                                       limits=settings.planner_limits)
            opened.callback(planning.close)
            link = VehicleLink(settings)
            opened.callback(link.close)
            link.open()
            routes = MotherRouteService(link, settings.mother_route_skip_items)
            uploads_service = UploadService(link, store, settings.mission_altitude_m,
                                            settings.upload_shutdown_timeout_s)
            opened.push_async_callback(uploads_service.close)
            app.state.services = Services(settings, store, link, routes,
                                          PlanService(settings, store, planning, link, routes), uploads_service)
            log.info("service ready: MAVLink %s, database %s", settings.mavlink_url_list or "off",
                     settings.database_path)
            yield

    app = FastAPI(title="swarm-recovery ground control", description=DESCRIPTION, version="0.1.0",
                  lifespan=lifespan)
    app.state.settings = settings
    _install_error_handlers(app)
    app.include_router(health.router)
    for router in (vehicles.router, mother.router, plans.router, uploads.router, execution.router):
        app.include_router(router, dependencies=[Authorized])
    return app


__all__ = ["create_app", "status"]
