"""Settings validation and `recovery serve` start-up refusals: no silent auth-off, clean errors naming
the variable."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from gcs.cli import main
from gcs.core.config import is_loopback_host
from tests.gcs.service_helpers import client_for, settings_for


@pytest.fixture
def served(monkeypatch):
    """uvicorn.run replaced by a recorder; RECOVERY_* that would change the outcome removed."""
    import uvicorn

    calls = {}
    monkeypatch.setattr(uvicorn, "run", lambda app, host, port, **_: calls.update(app=app, host=host, port=port))
    for name in ("RECOVERY_HOST", "RECOVERY_PORT", "RECOVERY_API_TOKEN", "RECOVERY_UAV_SYSTEM_IDS"):
        monkeypatch.delenv(name, raising=False)
    return calls


@pytest.mark.parametrize("token", ["", "   "])
def test_an_empty_token_is_refused_not_auth_off(tmp_path, token):
    with pytest.raises(ValidationError, match="RECOVERY_API_TOKEN is empty"):
        settings_for(tmp_path, api_token=token)


def test_an_empty_token_from_the_environment_stops_serve(tmp_path, served, monkeypatch, capsys):
    monkeypatch.setenv("RECOVERY_API_TOKEN", "")
    assert main(["serve", "--database", str(tmp_path / "db.sqlite3")]) == 2
    error = capsys.readouterr().err
    assert "invalid settings" in error and "RECOVERY_API_TOKEN is empty" in error
    assert served == {}


def test_loopback_hosts():
    assert all(is_loopback_host(h) for h in ("127.0.0.1", "127.3.2.1", "::1", "[::1]", "localhost"))
    assert not any(is_loopback_host(h) for h in ("0.0.0.0", "::", "10.0.0.2", "example.org", ""))


def test_serve_refuses_a_public_host_without_a_token(tmp_path, served, monkeypatch, capsys):
    database = str(tmp_path / "db.sqlite3")
    assert main(["serve", "--host", "0.0.0.0", "--database", database]) == 2
    error = capsys.readouterr().err
    assert "0.0.0.0" in error and "RECOVERY_API_TOKEN" in error
    assert served == {}  # never started
    monkeypatch.setenv("RECOVERY_API_TOKEN", "s3cret")
    assert main(["serve", "--host", "0.0.0.0", "--database", database]) == 0
    assert served["host"] == "0.0.0.0"


def test_auth_is_on_with_any_real_token(tmp_path):
    with client_for(settings_for(tmp_path, api_token="t")) as client:
        assert client.get("/plans").status_code == 401
        assert client.get("/plans", headers={"Authorization": "Bearer "}).status_code == 401
        assert client.get("/plans", headers={"Authorization": "Bearer t"}).status_code == 200


@pytest.mark.parametrize("text", ["1,a", "300", "0", "1,,x"])
def test_a_malformed_uav_id_list_is_an_invalid_setting_naming_the_variable(tmp_path, served, monkeypatch, capsys, text):
    monkeypatch.setenv("RECOVERY_UAV_SYSTEM_IDS", text)
    assert main(["serve", "--database", str(tmp_path / "db.sqlite3")]) == 2
    error = capsys.readouterr().err
    assert "invalid settings" in error and "RECOVERY_UAV_SYSTEM_IDS" in error and "Traceback" not in error
    assert served == {}


def test_a_good_uav_id_list_is_read(tmp_path):
    assert settings_for(tmp_path, uav_system_ids=" 3, 1,255 ").uav_system_id_set == {1, 3, 255}
    assert settings_for(tmp_path, uav_system_ids="").uav_system_id_set == frozenset()


def test_empty_uav_id_lists_are_422(tmp_path, scenario_data):
    with client_for(settings_for(tmp_path)) as client:
        plan_id = client.post("/plans", json=scenario_data).json()["id"]
        upload = client.post(f"/plans/{plan_id}/upload", json={"uav_ids": []})
        assert upload.status_code == 422 and upload.json()["detail"][0]["field"] == "uav_ids"
        live = client.post("/plans", json={"source": "live", "uav_ids": []})
        assert live.status_code == 422 and live.json()["detail"][0]["field"] == "uav_ids"


def test_a_serial_device_keeps_its_baud_rate_among_the_links():
    from gcs.core.config import Settings

    settings = Settings(mavlink_urls="udpin:127.0.0.1:14550, /dev/ttyUSB0,57600 ,tcp:10.0.0.2:5760,/dev/ttyACM0")
    assert settings.mavlink_url_list == (
        "udpin:127.0.0.1:14550",
        "/dev/ttyUSB0,57600",
        "tcp:10.0.0.2:5760",
        "/dev/ttyACM0",
    )
