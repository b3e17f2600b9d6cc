"""The error statuses the API answers, as OpenAPI documents them: every one has the ErrorOut body."""

from __future__ import annotations

from typing import Any

from gcs.api.models import ErrorOut

ERROR_DESCRIPTIONS = {
    401: "missing or wrong bearer token (RECOVERY_API_TOKEN); checked before the body is read",
    404: "unknown plan, UAV or mother id, a UAV without a path, or a plan never uploaded",
    409: "a live plan without fresh telemetry ({missing, stale} system ids), a mother off or against her route, "
    "an upload while one of the same plan or to one of its UAVs runs, or a stored plan this version refuses",
    413: "a body larger than RECOVERY_MAX_BODY_BYTES (5 MiB by default), refused before it is read",
    422: "a bad body or query (each problem names its field), work beyond the planner's caps (RECOVERY_MAX_*), a "
    "plan beyond RECOVERY_PLANNER_MEMORY_MB, a mission over RECOVERY_MAX_MISSION_ITEMS or that cannot be "
    "encoded",
    500: "an error nobody foresaw; the traceback is in the service log",
    502: "a vehicle did not answer a mission transfer (the mother's route)",
    503: "no MAVLink link, shutting down, the planner workers were restarted (retry), or the database is locked, "
    "read-only or full (a plan computed meanwhile is in detail.record)",
    504: "a plan took longer than RECOVERY_PLAN_TIMEOUT_S, or mission building longer than "
    "RECOVERY_MISSION_BUILD_TIMEOUT_S",
}


def error_responses(*status_codes: int) -> dict[int | str, dict[str, Any]]:
    """FastAPI `responses` for these statuses, each with its description and the ErrorOut model."""
    return {code: {"model": ErrorOut, "description": ERROR_DESCRIPTIONS[code]} for code in status_codes}
