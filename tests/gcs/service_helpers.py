"""Shared pieces of the service tests: settings for a temporary database, a client, vehicle views."""

from __future__ import annotations

import contextlib
import socket

from fastapi.testclient import TestClient

from gcs.core.config import Settings
from gcs.main import create_app
from gcs.services.fleet_link import ROLE_MOTHER, ROLE_UAV, VehicleView
from links.mission_upload import UploadStep, VehicleUploadResult


def settings_for(tmp_path, **overrides) -> Settings:
    values = dict(
        database_path=str(tmp_path / "recovery.sqlite3"), planning_executor="thread", mavlink_urls="", api_token=None
    )
    values.update(overrides)
    return Settings(**values)


@contextlib.contextmanager
def client_for(settings: Settings, headers: dict | None = None, raise_server_exceptions: bool = True):
    with TestClient(
        create_app(settings), headers=headers or {}, raise_server_exceptions=raise_server_exceptions
    ) as client:
        yield client


def verified_upload(system_id: int, items: int, started: bool = False) -> VehicleUploadResult:
    """What links reports for a vehicle that took its mission at the first attempt and verified it."""
    return VehicleUploadResult(
        system_id=system_id,
        ok=True,
        step=UploadStep.DONE,
        reason="",
        result_name=None,
        items=items,
        attempts=1,
        verified=True,
        acknowledged=True,
        started=started,
        requests=items,
        re_requests=0,
        resends=0,
        legacy_requests=0,
        duration_s=0.1,
    )


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def view(
    system_id: int,
    role: str = ROLE_UAV,
    age_s: float = 0.1,
    has_pose: bool = True,
    lat_deg: float = 0.0,
    lon_deg: float = 0.0,
    heading_deg: float = 90.0,
    speed_m_s: float = 100.0,
    pose_utc_s: float | None = 1000.0,
    course_deg: float | None = None,
    armed: bool = True,
    system_status: int = 4,  # MAV_STATE_ACTIVE
) -> VehicleView:
    return VehicleView(
        system_id=system_id,
        role=role,
        mode="AUTO",
        armed=armed,
        lat_deg=lat_deg if has_pose else None,
        lon_deg=lon_deg if has_pose else None,
        alt_m=100.0 if has_pose else None,
        heading_deg=heading_deg if has_pose else None,
        ground_speed_m_s=speed_m_s if has_pose else None,
        pose_utc_s=pose_utc_s if has_pose else None,
        age_s=age_s,
        received=10,
        lost=0,
        loss_fraction=0.0,
        mission_current_seq=None,
        mission_total_items=None,
        course_deg=course_deg if has_pose else None,
        system_status=system_status,
    )


__all__ = ["ROLE_MOTHER", "ROLE_UAV", "client_for", "free_udp_port", "settings_for", "verified_upload", "view"]
