"""GET /health: liveness, open to everyone (no token). `degraded`, with the reason, when every vehicle heard
is stale: the service answers, but no live plan can be made."""

from __future__ import annotations

from fastapi import APIRouter

from gcs.api.models import HealthOut
from gcs.deps import ServicesDep

router = APIRouter(tags=["health"])


@router.get("/health")
async def health(services: ServicesDep) -> HealthOut:
    # async and cheap (a copy of the registry under its lock): it must answer while the worker threads are
    # busy building missions or waiting for the database.
    stale_after_s = services.settings.stale_after_s
    vehicles = services.link.vehicles()
    stale = sum(view.age_s > stale_after_s or not view.has_pose for view in vehicles.values())
    reason = None
    if vehicles and stale == len(vehicles):
        reason = (
            f"every vehicle heard ({len(vehicles)}) is stale: none reported a position within "
            f"{stale_after_s:g} s (RECOVERY_STALE_AFTER_S); check the MAVLink links"
        )
    tlog = services.link.tlog_status()
    return HealthOut(
        status="degraded" if reason else "ok",
        mavlink=services.link.is_open,
        vehicles=len(vehicles),
        stale_vehicles=stale,
        reason=reason,
        tlog_error=tlog.error if tlog is not None else None,
    )
