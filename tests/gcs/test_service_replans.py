"""A live plan may name the plan it replaces and why it was made; a replaced plan that does not exist is 404."""

from __future__ import annotations

from tests.gcs.service_helpers import client_for, settings_for


def test_replacing_a_plan_that_does_not_exist_is_404_before_any_telemetry_is_read(tmp_path):
    with client_for(settings_for(tmp_path)) as client:
        answer = client.post("/plans", json={"source": "live", "replaces": "0123456789ab", "reason": "UAV 3 missed"})
    assert answer.status_code == 404, answer.text
    assert "0123456789ab" in answer.json()["error"]


def test_a_reason_longer_than_500_characters_is_refused_naming_the_field(tmp_path):
    with client_for(settings_for(tmp_path)) as client:
        answer = client.post("/plans", json={"source": "live", "reason": "x" * 501})
    assert answer.status_code == 422
    assert answer.json()["detail"][0]["field"] == "reason"
