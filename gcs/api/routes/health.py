"""GET /health: liveness, open to everyone (no token), with each link's traffic and the vehicles' freshness.

`degraded`, with every reason, when the service answers but no live plan can be made or a link has gone
quiet: every vehicle heard is stale, the mother is stale (or unheard while UAVs are heard; with several
mothers, none of them is fresh), or a link has passed no message on within RECOVERY_STALE_AFTER_S (or none at
all yet). `mothers` gives each configured mother's state, as GET /mothers does. Some UAVs stale while others are
fresh is `ok`: plans that do not name them can still be made; stale_system_ids names them.
"""

from __future__ import annotations

from collections.abc import Sequence

from fastapi import APIRouter

from gcs.api.models import HealthOut, LinkHealthOut
from gcs.api.routes.mother import mother_states
from gcs.deps import ServicesDep
from gcs.services.fleet_link import ROLE_UAV, VehicleView
from gcs.services.metrics import LinkReport, is_stale, link_reports

router = APIRouter(tags=["health"])


def _vehicle_problems(
    vehicles: dict[int, VehicleView], mother_system_ids: Sequence[int], stale_after_s: float
) -> list[str]:
    stale = [sid for sid, view in vehicles.items() if is_stale(view, stale_after_s)]
    if vehicles and len(stale) == len(vehicles):
        return [
            f"every vehicle heard ({len(vehicles)}) is stale: none reported a position within "
            f"{stale_after_s:g} s (RECOVERY_STALE_AFTER_S); check the MAVLink links"
        ]
    if len(mother_system_ids) > 1:
        return _mothers_problems(vehicles, mother_system_ids, stale_after_s)
    mother_system_id = mother_system_ids[0]
    mother = vehicles.get(mother_system_id)
    if mother is not None and is_stale(mother, stale_after_s):
        return [
            f"the mother (system {mother_system_id}) is stale: no position from her within {stale_after_s:g} s "
            "(RECOVERY_STALE_AFTER_S), and every live plan needs her"
        ]
    if mother is None and any(view.role == ROLE_UAV for view in vehicles.values()):
        return [
            f"the mother (system {mother_system_id}, RECOVERY_MOTHER_SYSTEM_ID) has not been heard, and every live "
            "plan needs her"
        ]
    return []


def _mothers_problems(
    vehicles: dict[int, VehicleView], mother_system_ids: Sequence[int], stale_after_s: float
) -> list[str]:
    """Several mothers: a live plan needs one of them fresh (it plans across those that are, naming the others),
    so the service is degraded only when none is, while a mother or a UAV is heard."""
    states = {sid: _mother_state(vehicles.get(sid), stale_after_s) for sid in mother_system_ids}
    if "fresh" in states.values():
        return []
    if all(state == "unheard" for state in states.values()) and not any(
        view.role == ROLE_UAV for view in vehicles.values()
    ):
        return []
    named = ", ".join(f"{sid} {state}" for sid, state in states.items())
    return [
        f"no mother is fresh (RECOVERY_MOTHER_SYSTEM_IDS: {named}; stale: no position within {stale_after_s:g} s, "
        "RECOVERY_STALE_AFTER_S), and every live plan needs one"
    ]


def _mother_state(view: VehicleView | None, stale_after_s: float) -> str:
    if view is None:
        return "unheard"
    return "stale" if is_stale(view, stale_after_s) else "fresh"


def _link_problem(report: LinkReport, stale_after_s: float) -> str | None:
    if report.last_message_age_s is None:
        return f"link {report.url} has passed on no MAVLink message yet"
    if report.last_message_age_s > stale_after_s:
        return (
            f"link {report.url} has passed on no message for {report.last_message_age_s:.1f} s "
            f"(more than RECOVERY_STALE_AFTER_S, {stale_after_s:g} s)"
        )
    return None


def _link_out(report: LinkReport) -> LinkHealthOut:
    counts = report.statistics
    return LinkHealthOut(
        url=report.url,
        messages=counts.messages,
        bad_crc=counts.bad_crc,
        dropped=counts.bad_data + counts.rejected_signature + counts.foreign_system + counts.address_conflicts,
        last_message_age_s=None if report.last_message_age_s is None else round(report.last_message_age_s, 3),
    )


@router.get("/health")
async def health(services: ServicesDep) -> HealthOut:
    # async and cheap (a copy of the registry under its lock, the links' counters): it must answer while the
    # worker threads are busy building missions or waiting for the database.
    settings = services.settings
    stale_after_s = settings.stale_after_s
    vehicles = services.link.vehicles()
    stale_ids = sorted(sid for sid, view in vehicles.items() if is_stale(view, stale_after_s))
    links = link_reports(services.link)
    problems = _vehicle_problems(vehicles, services.link.mother_system_ids, stale_after_s)
    problems += [problem for report in links if (problem := _link_problem(report, stale_after_s)) is not None]
    tlog = services.link.tlog_status()
    if tlog is not None and tlog.error is not None:
        problems.append(f"telemetry logs stopped: {tlog.error}")
    return HealthOut(
        status="degraded" if problems else "ok",
        mavlink=services.link.is_open,
        vehicles=len(vehicles),
        stale_vehicles=len(stale_ids),
        reason="; ".join(problems) or None,
        fresh_vehicles=len(vehicles) - len(stale_ids),
        stale_system_ids=stale_ids,
        links=[_link_out(report) for report in links],
        tlog_error=tlog.error if tlog is not None else None,
        mothers=mother_states(vehicles, services.link.mother_system_ids, stale_after_s),
    )
