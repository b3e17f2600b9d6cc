"""GET /metrics read with prometheus_client's own parsers, and /health: the families and their types, plans and
uploads moving the counters by the known amounts, the token, and a link fed by a pymavlink peer whose
frames, sequence gaps, bad checksums and silences are counted exactly as sent."""

from __future__ import annotations

import dataclasses
import socket
import time

import pytest
from prometheus_client.openmetrics.parser import text_string_to_metric_families as openmetrics_families
from prometheus_client.parser import text_string_to_metric_families

import gcs.services.fleet_link as fleet_link
from links.mavlink_dialect import get_dialect
from links.mission_upload import UploadStep, VehicleUploadResult
from tests.gcs.service_helpers import client_for, free_udp_port, settings_for, verified_upload
from tests.gcs.sitl_service import wait_for

pytestmark = pytest.mark.timeout(60)

EXPECTED_TYPES = {
    "recovery_events": "counter",
    "recovery_plans": "counter",
    "recovery_plan_duration_seconds": "histogram",
    "recovery_uploads": "counter",
    "recovery_vehicle_uploads": "counter",
    "recovery_vehicle_upload_retries": "counter",
    "recovery_vehicle_upload_failures": "counter",
    "recovery_captures": "counter",
    "recovery_misses": "counter",
    "recovery_mavlink_open": "gauge",
    "recovery_vehicles": "gauge",
    "recovery_vehicles_stale": "gauge",
    "recovery_vehicle_age_seconds": "gauge",
    "recovery_vehicle_messages": "counter",
    "recovery_vehicle_messages_lost": "counter",
    "recovery_link_datagrams": "counter",
    "recovery_link_messages": "counter",
    "recovery_link_dropped": "counter",
    "recovery_link_bad_crc": "counter",
    "recovery_link_last_message_age_seconds": "gauge",
    "process_resident_memory_bytes": "gauge",
}


def scrape(client) -> dict[str, dict[tuple, float]]:
    """The metrics as prometheus_client.parser reads them: sample name -> {sorted labels: value}."""
    response = client.get("/metrics")
    assert response.status_code == 200, response.text
    assert response.headers["content-type"].startswith("text/plain; version=0.0.4")
    samples: dict[str, dict[tuple, float]] = {}
    for family in text_string_to_metric_families(response.text):
        for sample in family.samples:
            samples.setdefault(sample.name, {})[tuple(sorted(sample.labels.items()))] = sample.value
    return samples


def value(samples, name: str, **labels) -> float:
    """One sample's value; 0 for a labelled child not created yet (a counter that has not counted)."""
    return samples.get(name, {}).get(tuple(sorted(labels.items())), 0.0)


def test_metrics_parse_and_every_family_has_its_type(tmp_path):
    with client_for(settings_for(tmp_path)) as client:
        text = client.get("/metrics").text
        types = {family.name: family.type for family in text_string_to_metric_families(text)}
        assert {name: types.get(name) for name in EXPECTED_TYPES} == EXPECTED_TYPES
        samples = scrape(client)
        assert value(samples, "recovery_mavlink_open") == 0.0
        assert (
            value(samples, "recovery_vehicles", role="uav") == value(samples, "recovery_vehicles", role="mother") == 0
        )
        # Prometheus asks for OpenMetrics: the same families, in that format, ending with # EOF.
        asked = client.get("/metrics", headers={"Accept": "application/openmetrics-text; version=1.0.0"})
        assert asked.headers["content-type"].startswith("application/openmetrics-text")
        assert asked.text.endswith("# EOF\n")
        open_types = {family.name: family.type for family in openmetrics_families(asked.text)}
        assert {name: open_types.get(name) for name in EXPECTED_TYPES} == EXPECTED_TYPES


def test_a_plan_counts_once_with_its_solver_status_and_its_latency(tmp_path, scenario_data):
    with client_for(settings_for(tmp_path)) as client:
        before = scrape(client)
        started_s = time.monotonic()
        made = client.post("/plans", json=scenario_data)
        request_s = time.monotonic() - started_s
        assert made.status_code == 201, made.text
        status = made.json()["plan"]["solver"]["status"]
        after = scrape(client)
        labels = dict(kind="plan", source="scenario", solver_status=status)
        assert value(before, "recovery_plans_total", **labels) == 0
        assert value(after, "recovery_plans_total", **labels) == 1
        assert (
            value(after, "recovery_events_total", kind="plan")
            == value(before, "recovery_events_total", kind="plan") + 1
        )
        count = value(after, "recovery_plan_duration_seconds_count", source="scenario")
        assert count == value(before, "recovery_plan_duration_seconds_count", source="scenario") + 1 == 1
        # The histogram holds the duration the plan's event carries, which the request itself bounds.
        (event,) = [e for e in client.app.state.services.events.after(0) if e.kind == "plan"]
        assert value(after, "recovery_plan_duration_seconds_sum", source="scenario") == pytest.approx(
            event.data["duration_s"]
        )
        assert 0 < event.data["duration_s"] <= request_s and event.data["solver_status"] == status
        # Buckets are cumulative: the +Inf one holds the plan, and so does every bucket above its duration.
        assert value(after, "recovery_plan_duration_seconds_bucket", source="scenario", le="+Inf") == 1
        assert value(after, "recovery_plan_duration_seconds_bucket", source="scenario", le="300.0") == 1


def test_an_upload_counts_each_vehicles_transfer_retries_and_failure(tmp_path, monkeypatch, scenario_data):
    def fake_upload_missions(connection, missions, options, monitor=None):
        retried = dataclasses.replace(verified_upload(11, len(missions[11])), attempts=3)
        failed = VehicleUploadResult.failed(12, UploadStep.UPLOAD, "no answer from vehicle 12", len(missions[12]))
        return {11: retried, 12: dataclasses.replace(failed, attempts=2)}

    monkeypatch.setattr(fleet_link, "upload_missions", fake_upload_missions)
    with client_for(settings_for(tmp_path)) as client:
        monkeypatch.setattr(client.app.state.services.link, "require_connection", lambda: object())
        plan_id = client.post("/plans", json=scenario_data).json()["id"]
        uploaded = client.post(f"/plans/{plan_id}/upload", json={"start": False})
        assert uploaded.status_code == 200 and uploaded.json()["state"] == "partial", uploaded.text
        samples = scrape(client)
        assert value(samples, "recovery_uploads_total", state="partial") == 1
        assert value(samples, "recovery_vehicle_uploads_total", system_id="11") == 1
        assert value(samples, "recovery_vehicle_uploads_total", system_id="12") == 1
        assert value(samples, "recovery_vehicle_upload_retries_total", system_id="11") == 2
        assert value(samples, "recovery_vehicle_upload_retries_total", system_id="12") == 1
        assert value(samples, "recovery_vehicle_upload_failures_total", system_id="11") == 0
        assert value(samples, "recovery_vehicle_upload_failures_total", system_id="12") == 1
        # A second upload of the same plan counts again, not twice the first.
        assert client.post(f"/plans/{plan_id}/upload", json={"start": False}).status_code == 200
        again = scrape(client)
        assert value(again, "recovery_vehicle_uploads_total", system_id="11") == 2
        assert value(again, "recovery_vehicle_upload_retries_total", system_id="11") == 4


def test_captures_and_misses_are_counted_by_the_mother_each_event_names(tmp_path):
    with client_for(settings_for(tmp_path, mother_system_ids="250,251")) as client:
        before = scrape(client)
        # Every configured mother is there from the start, at 0.
        assert before["recovery_captures_total"] == {
            (("mother_system_id", "250"),): 0,
            (("mother_system_id", "251"),): 0,
        }
        events = client.app.state.services.events
        for uav_id, mother_system_id in ((1, 251), (2, 251), (3, 250)):
            events.publish("capture", {"uav_id": uav_id, "mother_system_id": mother_system_id})
        events.publish("miss", {"uav_id": 4, "mother_system_id": 251})
        samples = scrape(client)
        assert value(samples, "recovery_captures_total", mother_system_id="250") == 1
        assert value(samples, "recovery_captures_total", mother_system_id="251") == 2
        assert value(samples, "recovery_misses_total", mother_system_id="250") == 0
        assert value(samples, "recovery_misses_total", mother_system_id="251") == 1


def test_captures_misses_and_every_event_kind_are_counted_from_the_event_log(tmp_path):
    with client_for(settings_for(tmp_path)) as client:
        events = client.app.state.services.events
        for kind in ("capture", "capture", "miss", "deviation", "vehicle_seen"):
            events.publish(kind, {"uav_id": 1})
        # Auto-replan's report of a replan that made no plan: an event, but no plan.
        events.publish("replan", {"replaces": "abc", "reason": "UAV 1 missed", "outcome": "nothing to replan"})
        samples = scrape(client)
        # One mother: every capture and miss is hers (the events name no mother).
        assert value(samples, "recovery_captures_total", mother_system_id="250") == 2
        assert value(samples, "recovery_misses_total", mother_system_id="250") == 1
        counted = {labels[0][1]: count for labels, count in samples["recovery_events_total"].items()}
        assert counted == {"capture": 2, "miss": 1, "deviation": 1, "vehicle_seen": 1, "replan": 1}
        assert samples.get("recovery_plans_total", {}) == {}


def test_metrics_need_the_token_when_one_is_set_and_health_does_not(tmp_path):
    with client_for(settings_for(tmp_path, api_token="s3cret")) as client:
        assert client.get("/metrics").status_code == 401
        assert client.get("/metrics", headers={"Authorization": "Bearer s3cret"}).status_code == 200
        assert client.get("/health").status_code == 200


class _Peer:
    """Vehicles as a pymavlink peer sends them: HEARTBEAT and GLOBAL_POSITION_INT from a UDP socket, with
    each vehicle's own sequence numbers, counting what it sent."""

    def __init__(self, port: int):
        self._target = ("127.0.0.1", port)
        self._socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._socket.bind(("127.0.0.1", 0))
        self._dialect = get_dialect()
        self._encoders = {}
        self.sent: dict[int, int] = {}

    def close(self) -> None:
        self._socket.close()

    def _encoder(self, system_id: int):
        if system_id not in self._encoders:
            self._encoders[system_id] = self._dialect.MAVLink(None, srcSystem=system_id, srcComponent=1)
        return self._encoders[system_id]

    def _frame(self, system_id: int, message) -> bytes:
        encoder = self._encoder(system_id)
        frame = message.pack(encoder)
        encoder.seq = (encoder.seq + 1) % 256
        return frame

    def skip(self, system_id: int, frames: int) -> None:
        """Leave `frames` sequence numbers out, as a lossy radio would."""
        encoder = self._encoder(system_id)
        encoder.seq = (encoder.seq + frames) % 256

    def send(self, system_ids) -> None:
        d = self._dialect
        for system_id in system_ids:
            heartbeat = d.MAVLink_heartbeat_message(d.MAV_TYPE_FIXED_WING, d.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 10, 4, 3)
            position = d.MAVLink_global_position_int_message(
                1000, 0, 10_000 * system_id, 100_000, 100_000, 1000, 0, 0, 9000
            )
            for message in (heartbeat, position):
                self._socket.sendto(self._frame(system_id, message), self._target)
                self.sent[system_id] = self.sent.get(system_id, 0) + 1

    def send_bad_crc(self, system_id: int) -> None:
        d = self._dialect
        frame = bytearray(self._frame(system_id, d.MAVLink_heartbeat_message(1, 3, 0, 10, 4, 3)))
        frame[-1] ^= 0xFF  # an unsigned MAVLink 2 frame ends with its checksum
        self._socket.sendto(bytes(frame), self._target)


def _feed(peer: _Peer, system_ids, what: str, check, timeout_s: float = 10.0):
    """Send the vehicles' telemetry at 20 Hz until check() holds (a test failure after timeout_s)."""

    def sent_and_checked():
        peer.send(system_ids)
        return check()

    return wait_for(what, timeout_s, sent_and_checked, period_s=0.05)


@pytest.mark.sitl
def test_health_and_metrics_follow_a_link_its_vehicles_staleness_and_its_bad_frames(tmp_path):
    port = free_udp_port()
    url = f"udpin:127.0.0.1:{port}"
    settings = settings_for(tmp_path, mavlink_urls=url, stale_after_s=0.5, mother_system_id=250)
    peer = _Peer(port)
    try:
        with client_for(settings) as client:
            quiet = client.get("/health").json()
            assert (
                quiet["status"] == "degraded" and f"link {url} has passed on no MAVLink message yet" in quiet["reason"]
            )
            assert quiet["links"] == [
                {"url": url, "messages": 0, "bad_crc": 0, "dropped": 0, "last_message_age_s": None}
            ]

            # Both fresh, and 5 frames of UAV 1 lost on the way.
            peer.send([1, 250])
            peer.skip(1, 5)
            fresh = _feed(peer, [1, 250], "both vehicles fresh", lambda: _health_if(client, fresh_vehicles=2))
            assert fresh["status"] == "ok" and fresh["reason"] is None and fresh["stale_system_ids"] == []
            (link,) = fresh["links"]
            assert link["url"] == url and 0 <= link["last_message_age_s"] < 0.5

            # UAV 1 goes quiet: stale, named, and the service can still plan live without it.
            one_stale = _feed(peer, [250], "UAV 1 stale", lambda: _health_if(client, stale_system_ids=[1]))
            assert one_stale["status"] == "ok" and one_stale["fresh_vehicles"] == 1 and one_stale["stale_vehicles"] == 1
            samples = scrape(client)
            assert value(samples, "recovery_vehicles", role="uav") == 1
            assert value(samples, "recovery_vehicles_stale", role="uav") == 1
            assert value(samples, "recovery_vehicles_stale", role="mother") == 0
            assert value(samples, "recovery_vehicle_age_seconds", system_id="1") > 0.5

            # The mother goes quiet instead: no live plan can be made.
            mother_stale = _feed(peer, [1], "the mother stale", lambda: _health_if(client, stale_system_ids=[250]))
            assert mother_stale["status"] == "degraded"
            assert "the mother (system 250) is stale" in mother_stale["reason"]

            # Everything quiet: every vehicle stale, and the link silent.
            silent = wait_for(
                "the link silent", 10, lambda: _health_if(client, stale_vehicles=2, links_silent=True), period_s=0.05
            )
            assert "every vehicle heard (2) is stale" in silent["reason"]
            assert f"link {url} has passed on no message for" in silent["reason"]

            # What links counted is what the peer sent: every frame, the gap, and one frame with a bad checksum.
            peer.send_bad_crc(250)
            counted = wait_for("the bad frame counted", 5, lambda: _health_if(client, bad_crc=1), period_s=0.05)
            sent = sum(peer.sent.values())
            assert counted["links"][0]["messages"] == sent and counted["links"][0]["dropped"] == 1
            samples = scrape(client)
            assert value(samples, "recovery_mavlink_open") == 1
            assert value(samples, "recovery_link_messages_total", url=url) == sent
            assert value(samples, "recovery_link_datagrams_total", url=url) == sent + 1
            assert value(samples, "recovery_link_bad_crc_total", url=url) == 1
            assert value(samples, "recovery_link_dropped_total", url=url, reason="bad_data") == 1
            assert value(samples, "recovery_link_dropped_total", url=url, reason="signature") == 0
            assert value(samples, "recovery_vehicle_messages_total", system_id="1") == peer.sent[1]
            assert value(samples, "recovery_vehicle_messages_total", system_id="250") == peer.sent[250]
            assert value(samples, "recovery_vehicle_messages_lost_total", system_id="1") == 5
            assert value(samples, "recovery_vehicle_messages_lost_total", system_id="250") == 0
    finally:
        peer.close()


def _health_if(client, links_silent: bool = False, bad_crc: int | None = None, **expected):
    """/health's answer when its fields have the expected values (and, if asked, the link is silent), else None."""
    health = client.get("/health").json()
    if any(health[name] != wanted for name, wanted in expected.items()):
        return None
    if links_silent and "has passed on no message for" not in (health["reason"] or ""):
        return None
    if bad_crc is not None and health["links"][0]["bad_crc"] != bad_crc:
        return None
    return health
