"""FastAPI dependencies: settings, the services built in the app's lifespan, and bearer-token auth.

The token is enforced first by gcs.api.middleware.BearerToken, before any body is read; require_token checks
it again on each protected route and declares the scheme in OpenAPI.
"""

from __future__ import annotations

import hmac
from dataclasses import dataclass
from typing import Annotated

from fastapi import Depends, HTTPException, Request, status
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from gcs.core.config import Settings
from gcs.services.events import EventLog
from gcs.services.fleet_link import VehicleLink
from gcs.services.live_stream import LiveFeed
from gcs.services.metrics import ServiceMetrics
from gcs.services.missions import MissionBuilder
from gcs.services.mother_route import MotherRouteService
from gcs.services.plans import PlanService
from gcs.services.track_archive import TrackArchive
from gcs.services.uploads import UploadService
from gcs.store import Store


@dataclass(frozen=True)
class Services:
    """Everything the routes use, created in the lifespan (gcs.main) and closed with it."""

    settings: Settings
    store: Store
    link: VehicleLink
    routes: MotherRouteService
    plans: PlanService
    uploads: UploadService
    missions: MissionBuilder
    tracks: TrackArchive
    events: EventLog
    metrics: ServiceMetrics
    live: LiveFeed


def get_services(request: Request) -> Services:
    services: Services = request.app.state.services  # app.state is untyped; the lifespan (gcs.main) sets this
    return services


ServicesDep = Annotated[Services, Depends(get_services)]

_bearer = HTTPBearer(auto_error=False, description="RECOVERY_API_TOKEN, when the service is started with one")


def require_token(
    request: Request, credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)]
) -> None:
    """With RECOVERY_API_TOKEN set, every request must carry `Authorization: Bearer <token>`."""
    token = request.app.state.settings.api_token
    if token is None:
        return
    given = credentials.credentials if credentials is not None else ""
    # compare_digest: the time taken does not reveal how much of the token was right.
    if not hmac.compare_digest(given.encode(), token.get_secret_value().encode()):
        raise HTTPException(
            status.HTTP_401_UNAUTHORIZED,
            "missing or wrong bearer token: send 'Authorization: Bearer <RECOVERY_API_TOKEN>'",
            headers={"WWW-Authenticate": "Bearer"},
        )


Authorized = Depends(require_token)
