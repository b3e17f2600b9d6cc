"""Uploading a plan's missions: POST starts it (per-vehicle results), GET shows progress or the results."""

from __future__ import annotations

from fastapi import APIRouter, Response, status

from gcs.api.errors import error_responses
from gcs.api.models import UploadRecord, UploadRequest
from gcs.deps import ServicesDep
from gcs.services.plans import PlanNotFoundError

router = APIRouter(prefix="/plans", tags=["uploads"])


@router.post(
    "/{plan_id}/upload",
    responses={
        202: {"model": UploadRecord, "description": "started (wait: false)"},
        **error_responses(404, 409, 503, 504),
    },
)
async def upload_plan(
    services: ServicesDep, plan_id: str, response: Response, request: UploadRequest | None = None
) -> UploadRecord:
    """Upload each recovered UAV's mission (optionally `start`: the first item, 1 after a leading home item,
    current and AUTO). With `wait`
    (default) the answer holds every vehicle's result; otherwise 202 and progress."""
    request = request or UploadRequest()
    record = await services.plans.get(plan_id)
    result = await services.uploads.start(record, request)
    if result.state == "running":
        response.status_code = status.HTTP_202_ACCEPTED
    return result


@router.get("/{plan_id}/upload", responses=error_responses(404, 409, 503))
async def upload_status(services: ServicesDep, plan_id: str) -> UploadRecord:
    await services.plans.get(plan_id)
    result = await services.uploads.status(plan_id)
    if result is None:
        raise PlanNotFoundError(f"plan {plan_id} has not been uploaded: POST /plans/{plan_id}/upload")
    return result
