"""GET /vehicles: every vehicle heard, with pose, mode, link health and staleness; GET /wind: the wind they fly in."""

from __future__ import annotations

from fastapi import APIRouter

from gcs.api.errors import error_responses
from gcs.api.models import VehicleOut, WindOut
from gcs.deps import ServicesDep
from gcs.services.live_problem import frame_of
from gcs.services.plans import default_origin
from gcs.services.wind_estimate import estimate_wind, wind_out
from links.geodesy import GeodesyError, GeodeticPoint

router = APIRouter(tags=["vehicles"])


@router.get("/vehicles")
def list_vehicles(services: ServicesDep) -> list[VehicleOut]:
    frame = frame_of(default_origin(services.settings))
    stale_after_s = services.settings.stale_after_s
    result = []
    for view in services.link.vehicles().values():
        east = north = note = None
        if view.lat_deg is not None and view.lon_deg is not None:  # view.has_pose, spelt out for the types
            try:
                local = frame.point_to_local(GeodeticPoint(view.lat_deg, view.lon_deg))
                east, north = local.east_m, local.north_m
            except GeodesyError as error:  # one far vehicle must not hide the others
                note = f"no local coordinates: {error} (RECOVERY_ORIGIN_*)"
        result.append(
            VehicleOut(
                system_id=view.system_id,
                role=view.role,
                mode=view.mode,
                armed=view.armed,
                lat_deg=view.lat_deg,
                lon_deg=view.lon_deg,
                alt_m=view.alt_m,
                east_m=east,
                north_m=north,
                heading_deg=view.heading_deg,
                course_deg=view.course_deg,
                ground_speed_m_s=view.ground_speed_m_s,
                airspeed_m_s=view.airspeed_m_s,
                wind_east_m_s=view.wind_east_m_s,
                wind_north_m_s=view.wind_north_m_s,
                vehicle_utc_s=view.pose_utc_s,
                age_s=view.age_s,
                stale=view.age_s > stale_after_s or not view.has_pose,
                packets_received=view.received,
                packets_lost=view.lost,
                loss_fraction=view.loss_fraction,
                mission_current_seq=view.mission_current_seq,
                mission_total_items=view.mission_total_items,
                note=note,
            )
        )
    return result


@router.get("/wind", responses=error_responses(409))
def get_wind(services: ServicesDep) -> WindOut:
    """The median of the fresh vehicles' wind triangles (ground velocity less airspeed along the heading); 409 when
    no vehicle reports heading, airspeed and a ground speed."""
    return wind_out(estimate_wind(services.link.vehicles().values()))
