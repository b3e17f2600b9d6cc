"""GET /metrics: the service's metrics in the Prometheus text format, or OpenMetrics when the scraper asks
for it in `Accept` (as Prometheus does); gcs.services.metrics lists them.

With RECOVERY_API_TOKEN set it needs the token, as every route but /health does: the metrics name the
vehicles and the link URLs. Prometheus sends one with `authorization: {credentials_file: ...}` in its scrape
config; on the default loopback address without a token it is open, as the rest of the API is.
"""

from __future__ import annotations

from fastapi import APIRouter, Request, Response

from gcs.deps import ServicesDep

router = APIRouter(tags=["metrics"])


@router.get(
    "/metrics",
    response_class=Response,
    responses={
        200: {
            "description": "Prometheus text format",
            "content": {
                "text/plain": {"schema": {"type": "string"}},
                "application/openmetrics-text": {"schema": {"type": "string"}},
            },
        }
    },
)
def metrics(request: Request, services: ServicesDep) -> Response:
    # A plain def: FastAPI runs it on a worker thread, and catching up with the event log may read the store.
    exposition = services.metrics.render(request.headers.get("accept"))
    return Response(exposition.body, media_type=exposition.content_type)
