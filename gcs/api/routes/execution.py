"""GET /plans/{id}/execution: per UAV, captured or not, miss distance and time error against the plan."""

from __future__ import annotations

import anyio.to_thread
from fastapi import APIRouter

from gcs.api.errors import error_responses
from gcs.api.models import ExecutionOut
from gcs.deps import ServicesDep
from gcs.services.execution import execution_report

router = APIRouter(prefix="/plans", tags=["execution"])


@router.get("/{plan_id}/execution", responses=error_responses(404, 409, 503))
async def plan_execution(services: ServicesDep, plan_id: str) -> ExecutionOut:
    record = await services.plans.get(plan_id)
    # The tracks come from the telemetry archive, so a report still has them after a restart.
    settings = services.settings
    return await anyio.to_thread.run_sync(
        execution_report,
        record,
        services.tracks,
        settings.mother_system_id,
        services.link.vehicles(),
        settings.monitor_thresholds,
    )
