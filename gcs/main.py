"""The ground-control service: create_app() assembles the FastAPI app.

The SQLite store, the MAVLink links, the planner workers, the mission builder and the telemetry archive are
created in the app's lifespan and reach the routes through gcs.deps; routes call services and hold no
algorithm.

Every error is JSON, {"error": message, "detail": ...} (gcs.api.models.ErrorOut), and documented in OpenAPI
(gcs.api.errors): 401 without the token (before the body is read), 404 for unknown ids, 409 for live plans
without fresh telemetry (naming the vehicles) or a busy upload, 413 for a body over RECOVERY_MAX_BODY_BYTES,
422 for bad bodies and queries, work beyond the caps and missions over RECOVERY_MAX_MISSION_ITEMS, 502 when
a vehicle does not answer a mission transfer, 503 when no MAVLink link is configured, the planner workers
had to be restarted or the database refuses (a computed plan is then returned in the 503), 504 when a plan
or a mission build runs past its timeout. Anything else is a 500 with the same JSON shape, its traceback in
the service log, and the client's connection stays open.
"""

from __future__ import annotations

import contextlib
import logging
import threading
from collections.abc import AsyncIterator, Callable
from typing import Any

from fastapi import Depends, FastAPI, Request, status
from fastapi.dependencies.models import Dependant
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from gcs import package_version
from gcs.api.errors import error_responses
from gcs.api.middleware import BearerToken, BodyLimit, ErrorBoundary
from gcs.api.models import PlanRecord
from gcs.api.routes import console, execution, health, mother, plans, uploads, vehicles
from gcs.api.routes import events as events_route
from gcs.api.routes import metrics as metrics_route
from gcs.core.config import Settings
from gcs.deps import Authorized, Services
from gcs.errors import ServiceError, error_kind
from gcs.scenario_io import FieldIssue, validation_issues
from gcs.services.auto_replan import AutoReplanner
from gcs.services.events import EventLog
from gcs.services.fleet_link import VehicleLink
from gcs.services.live_problem import frame_of
from gcs.services.live_stream import LiveFeed
from gcs.services.metrics import ServiceMetrics
from gcs.services.missions import MissionBuilder
from gcs.services.mother_route import MotherRouteService
from gcs.services.planning import PlanningService
from gcs.services.plans import PlanService, default_origin
from gcs.services.track_archive import TrackArchive
from gcs.services.uploads import UploadService
from gcs.services.watcher import ExecutionWatcher
from gcs.store import Store
from links.geodesy import GeodesyError
from links.mission_encoding import EncodingError

log = logging.getLogger(__name__)

DESCRIPTION = """Plans the aerial recovery of a UAV swarm by a mother aircraft from live MAVLink telemetry
(or an explicit scenario), uploads each UAV's path as a mission, and tracks the captures.
Units: metres, seconds; headings in compass degrees (0 = north, clockwise).
Every error is JSON, `{"error": message, "detail": ...}`."""

# Python refuses to read integers longer than this from text (sys.get_int_max_str_digits()).
_INT_DIGITS_LIMIT = 4300


def _error(status_code: int, message: str, detail: object) -> JSONResponse:
    return JSONResponse({"error": message, "detail": detail}, status_code=status_code)


def _issues_detail(issues: list[FieldIssue]) -> list[dict[str, str]]:
    return [{"field": issue.field, "message": issue.message} for issue in issues]


class _RequestErrors:
    """A RequestValidationError with the 'body', 'query' or 'path' prefix (and the body-kind tag) taken off
    each location, so fields read 'uavs[3].id' exactly as in a scenario file, and query parameters by name."""

    def __init__(self, error: RequestValidationError):
        self._error = error

    def errors(self) -> list[dict[str, Any]]:
        cleaned = []
        for detail in self._error.errors():
            location = list(detail.get("loc", ()))
            if location[:1] == ["body"]:
                location = location[1:]
                if location[:1] in (["live"], ["scenario"]):
                    location = location[1:]
            elif location[:1] in (["query"], ["path"]):
                location = location[1:]
            cleaned.append({**detail, "loc": tuple(location)})
        return cleaned


def _json_syntax_message(error: RequestValidationError) -> str | None:
    """'not valid JSON: Expecting value at line 3 column 7 (character 25)' for a JSON syntax error."""
    for detail in error.errors():
        if detail.get("type") != "json_invalid":
            continue
        position = detail["loc"][-1] if detail.get("loc") else 0
        document = error.body if isinstance(error.body, str) else ""
        position = position if isinstance(position, int) else 0
        line = document.count("\n", 0, position) + 1
        column = position - (document.rfind("\n", 0, position) + 1) + 1
        reason = (detail.get("ctx") or {}).get("error", "JSON decode error")
        return f"the body is not valid JSON: {reason} at line {line} column {column} (character {position})"
    return None


def _unreadable_body_message(cause: BaseException | None) -> str:
    """Why a body could not be decoded as JSON at all, from the exception behind FastAPI's 400."""
    if isinstance(cause, UnicodeDecodeError):
        return (
            f"the body is not UTF-8 text: byte 0x{cause.object[cause.start]:02x} at position {cause.start} "
            "cannot be decoded; send JSON encoded as UTF-8"
        )
    if isinstance(cause, RecursionError):
        return "the body is nested too deeply to be read: no field of this API nests more than a few levels"
    if isinstance(cause, ValueError) and "integer string conversion" in str(cause):
        return (
            f"the body holds an integer with more than {_INT_DIGITS_LIMIT} digits, which cannot be read: no "
            "field of this API takes such a number"
        )
    name = type(cause).__name__ if cause is not None else "unknown"
    return f"the body could not be read as JSON ({name}); send a UTF-8 JSON document"


async def _unprocessable(_request: Request, error: Exception) -> JSONResponse:
    return _error(422, str(error), {"kind": error_kind(error)})


def _install_error_handlers(app: FastAPI) -> None:
    @app.exception_handler(RequestValidationError)
    async def invalid_request(_request: Request, error: RequestValidationError) -> JSONResponse:
        syntax = _json_syntax_message(error)
        if syntax is not None:
            return _error(422, syntax, [{"field": "", "message": syntax}])
        issues = validation_issues(_RequestErrors(error))
        return _error(422, "invalid request: " + "; ".join(str(issue) for issue in issues), _issues_detail(issues))

    @app.exception_handler(StarletteHTTPException)
    async def http_error(request: Request, error: StarletteHTTPException) -> JSONResponse:
        if error.status_code == 400 and error.detail == "There was an error parsing the body":
            # FastAPI's answer to a body json.loads cannot decode (not UTF-8, too deep, huge integers): say why.
            message = _unreadable_body_message(error.__cause__)
            return _error(422, message, [{"field": "", "message": message}])
        message = str(error.detail)
        if error.status_code == 404 and message == "Not Found":
            message = f"no such route: {request.method} {request.url.path} (see /docs)"
        response = _error(error.status_code, message, {"kind": "http", "status": error.status_code})
        for name, value in (error.headers or {}).items():
            response.headers[name] = value
        return response

    @app.exception_handler(ServiceError)
    async def service_error(_request: Request, error: ServiceError) -> JSONResponse:
        if error.http_status >= 500:
            log.error("%s: %s", type(error).__name__, error)
        return _error(error.http_status, error.message(), error.detail())

    # GeodesyError and EncodingError (links' own) are mapped where they arise, with context; this is the backstop.
    for error_type in (GeodesyError, EncodingError):
        app.add_exception_handler(error_type, _unprocessable)


def _query_names(dependant: Dependant) -> set[str]:
    """The query parameters a route (FastAPI's Dependant) and its dependencies take."""
    names = {param.alias for param in dependant.query_params}
    for sub in dependant.dependencies:
        names |= _query_names(sub)
    return names


def _reject_unknown_query(request: Request) -> None:
    """422 for a query parameter the route does not take: a misspelt option must not be silently ignored."""
    route = request.scope.get("route")
    dependant = getattr(route, "dependant", None)
    if dependant is None:
        return
    allowed = _query_names(dependant)
    unknown = [name for name in request.query_params if name not in allowed]
    if unknown:
        raise RequestValidationError(
            [
                {
                    "type": "extra_forbidden",
                    "loc": ("query", name),
                    "msg": "unknown query parameter",
                    "input": request.query_params[name],
                }
                for name in unknown
            ]
        )


def _active_lineage(store: Store, uploads: UploadService, depth: int = 10) -> Callable[[], list[PlanRecord]]:
    """The plan last started on its UAVs and the plans it replaced, newest first, for the execution watcher
    (each record read once)."""
    cached: dict[str, PlanRecord] = {}

    def record(plan_id: str) -> PlanRecord | None:
        if plan_id not in cached:
            document = store.plan(plan_id)
            if document is None:
                return None
            cached[plan_id] = PlanRecord.model_validate(document)
        return cached[plan_id]

    lock = threading.Lock()  # called from the watcher's thread and from auto-replan's worker threads

    def lineage() -> list[PlanRecord]:
        with lock:
            records: list[PlanRecord] = []
            plan_id = uploads.active_plan_id
            while plan_id is not None and len(records) < depth:
                found = record(plan_id)
                if found is None:
                    break
                records.append(found)
                plan_id = found.replaces
            for stale in set(cached) - {r.id for r in records}:  # records are immutable; keep only the lineage's
                del cached[stale]
            return records

    return lineage


def create_app(settings: Settings | None = None) -> FastAPI:
    """The service's FastAPI app, assembled from its settings; nothing opens until uvicorn starts it.

    The store, the MAVLink links, the planner workers, the mission builder and the track archive are opened in
    the app's lifespan (so importing or creating the app has no side effect) and closed in reverse order when
    it stops, uploads first.

    Parameters
    ----------
    settings
        The service's settings; by default read from the ``RECOVERY_*`` environment variables.

    Returns
    -------
    FastAPI
        The app, with its routes, its error handlers (one for the ServiceError family) and its middleware
        (error boundary, body limit, bearer token).

    Examples
    --------
    >>> app = create_app(Settings(mavlink_urls=""))
    >>> [path for path in app.openapi()["paths"] if path.startswith("/plans")][:2]
    ['/plans', '/plans/{plan_id}']
    """
    settings = settings or Settings()

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        # The exit stack is the finally block: whatever was opened is closed in reverse order, even when
        # start-up fails half-way or one close raises. Uploads are waited for before the links close.
        async with contextlib.AsyncExitStack() as opened:
            store = Store(settings.database_path, timeout_s=settings.database_timeout_s)
            opened.callback(store.close)
            events = EventLog(store, settings.event_retention_s)
            planning = PlanningService(
                settings.planning_executor,
                settings.planning_workers,
                settings.plan_timeout_s,
                limits=settings.planner_limits,
                memory_limit_mb=settings.planner_memory_mb,
                dask_scheduler=settings.dask_scheduler,
            )
            opened.push_async_callback(planning.aclose)
            await planning.start()
            link = VehicleLink(settings, vehicle_expiry_s=settings.vehicle_expiry_s)
            opened.callback(link.close)
            link.open()
            # Before anything publishes: the metrics count every event from here on.
            metrics = ServiceMetrics(link, events, store).start()
            opened.callback(metrics.close)
            tracks = TrackArchive(link.recorder, store, lambda: link.vehicles().keys(), settings.track_retention_s)
            opened.callback(tracks.close)
            tracks.start()
            routes = MotherRouteService(
                link,
                settings.mother_route_skip_items,
                settings.mother_route_source,
                settings.mother_prediction_horizon_s,
            )
            missions = MissionBuilder(settings.max_mission_items, settings.mission_build_timeout_s)
            opened.callback(missions.close)
            uploads_service = UploadService(
                link, store, settings.mission_altitude_m, settings.upload_shutdown_timeout_s, missions, events
            )
            uploads_service.recover_interrupted()
            opened.push_async_callback(uploads_service.close)
            active_lineage = _active_lineage(store, uploads_service)
            watcher = ExecutionWatcher(
                events,
                link.vehicles,
                tracks,
                active_lineage,
                settings.mother_system_id,
                settings.monitor_thresholds,
            )
            opened.callback(watcher.close)
            watcher.start()
            plans_service = PlanService(settings, store, planning, link, routes, events)
            replanner = AutoReplanner(settings, events, plans_service, uploads_service, link, active_lineage)
            replanner.start()
            opened.push_async_callback(replanner.close)
            live = LiveFeed(
                link.vehicles,
                frame_of(default_origin(settings)),
                settings.stale_after_s,
                watcher.current_execution,
                settings.stream_telemetry_rate_hz,
                settings.stream_execution_rate_hz,
            )
            app.state.services = Services(
                settings,
                store,
                link,
                routes,
                plans_service,
                uploads_service,
                missions,
                tracks,
                events,
                metrics,
                live,
            )
            log.info(
                "service ready: MAVLink %s, database %s", settings.mavlink_url_list or "off", settings.database_path
            )
            yield

    app = FastAPI(
        title="swarm-recovery ground control",
        description=DESCRIPTION,
        version=package_version(),
        lifespan=lifespan,
        dependencies=[Depends(_reject_unknown_query)],
    )
    app.state.settings = settings
    _install_error_handlers(app)
    app.include_router(health.router, responses=error_responses(413, 422, 500))
    console.install(app)  # GET / and its static files, open without the token (gcs.api.middleware)
    for router in (vehicles.router, mother.router, plans.router, uploads.router, execution.router, events_route.router):
        app.include_router(router, dependencies=[Authorized], responses=error_responses(401, 413, 422, 500))
    app.include_router(metrics_route.router, dependencies=[Authorized], responses=error_responses(401, 413, 422, 500))
    # Added innermost first: ErrorBoundary ends up outermost, then BodyLimit, then BearerToken.
    api_token = settings.api_token.get_secret_value() if settings.api_token is not None else None
    app.add_middleware(BearerToken, token=api_token)
    app.add_middleware(BodyLimit, max_body_bytes=settings.max_body_bytes)
    app.add_middleware(ErrorBoundary)
    return app


__all__ = ["create_app", "status"]
