"""GET /health: liveness, open to everyone (no token)."""

from __future__ import annotations

from fastapi import APIRouter

from gcs.deps import ServicesDep

router = APIRouter(tags=["health"])


@router.get("/health")
def health(services: ServicesDep) -> dict:
    return {"status": "ok", "mavlink": services.link.is_open, "vehicles": len(services.link.vehicles())}
