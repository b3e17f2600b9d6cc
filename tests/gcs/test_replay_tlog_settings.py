"""RECOVERY_TLOG_DIR and its rotation settings reach the service's links; a directory that cannot be written is
in /health (tlog_error) while the service keeps answering."""

from __future__ import annotations

import time

import pytest

from gcs.core.config import Settings
from links.tlog import read_tlog
from tests.gcs.service_helpers import client_for, free_udp_port, settings_for

pytestmark = pytest.mark.timeout(60)


def test_the_settings_come_from_the_environment_and_a_blank_directory_means_no_logs(monkeypatch):
    monkeypatch.setenv("RECOVERY_TLOG_DIR", "/var/log/recovery")
    monkeypatch.setenv("RECOVERY_TLOG_ROTATE_MB", "0.5")
    monkeypatch.setenv("RECOVERY_TLOG_ROTATE_S", "600")
    settings = Settings()
    assert (settings.tlog_dir, settings.tlog_rotate_bytes, settings.tlog_rotate_s) == ("/var/log/recovery", 2**19, 600)
    monkeypatch.setenv("RECOVERY_TLOG_DIR", "  ")
    assert Settings().tlog_dir is None
    monkeypatch.delenv("RECOVERY_TLOG_DIR")
    assert Settings().tlog_dir is None
    for name, value in (("RECOVERY_TLOG_ROTATE_MB", "0"), ("RECOVERY_TLOG_ROTATE_S", "-1")):
        monkeypatch.setenv(name, value)
        with pytest.raises(ValueError, match=name.removeprefix("RECOVERY_").lower()):
            Settings()
        monkeypatch.delenv(name)


def test_the_service_logs_each_link_in_its_own_rotated_files(tmp_path):
    port = free_udp_port()  # nobody listens: the service's HEARTBEATs still leave its socket, and are logged
    tlog_dir = tmp_path / "tlogs"
    settings = settings_for(
        tmp_path,
        mavlink_urls=f"udpout:127.0.0.1:{port}",
        tlog_dir=str(tlog_dir),
        tlog_rotate_mb=100 / 2**20,  # 100 bytes: a new file every three HEARTBEATs
    )
    with client_for(settings) as client:
        assert client.get("/health").json()["tlog_error"] is None
        time.sleep(3.5)  # HEARTBEAT at 1 Hz
    files = sorted(tlog_dir.glob("*.tlog"))
    assert len(files) >= 2
    assert all(f"-link0-udpout_127.0.0.1_{port}-" in path.name for path in files)
    records = [record for path in files for record in read_tlog(path)]
    assert len(records) >= 3 and {(r.source_system, r.message_id) for r in records} == {(255, 0)}
    assert all(path.stat().st_size <= 100 for path in files)


def test_a_directory_that_cannot_be_written_is_in_health_and_the_service_flies_on(tmp_path):
    blocker = tmp_path / "not-a-directory"
    blocker.write_text("")
    settings = settings_for(tmp_path, mavlink_urls=f"udpout:127.0.0.1:{free_udp_port()}", tlog_dir=str(blocker / "t"))
    with client_for(settings) as client:
        health = client.get("/health").json()
        # Degraded (no flight is recorded, and this link has heard nothing yet), but the links are open.
        assert health["status"] == "degraded" and health["mavlink"] is True
        assert "telemetry logs stopped: cannot create the telemetry log directory" in health["reason"]
        assert f"cannot create the telemetry log directory {blocker / 't'}" in health["tlog_error"]
        assert client.get("/vehicles").status_code == 200
