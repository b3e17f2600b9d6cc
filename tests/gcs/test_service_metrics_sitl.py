"""GET /metrics on the simulator over real MAVLink: the vehicles gauge is the simulated swarm, the link's
message counter grows between two scrapes, and a live plan and its upload move the plan and per-vehicle upload
counters by what the plan and the upload record say."""

from __future__ import annotations

import time

import pytest

from tests.gcs.sitl_service import service_on_simulator, wait_for
from tests.gcs.test_service_metrics import scrape, value

SPEEDUP = 20.0


@pytest.mark.sitl
@pytest.mark.timeout(120)
def test_metrics_follow_the_simulated_swarm_a_live_plan_and_its_upload(tmp_path):
    with service_on_simulator(tmp_path, "swarm10_straight.json", SPEEDUP) as (_simulator, client, scenario, _ports):
        uav_ids = sorted(start.uav_id for start in scenario.uavs)
        url = client.app.state.services.settings.mavlink_url_list[0]
        first = scrape(client)
        assert value(first, "recovery_vehicles", role="uav") == len(uav_ids) == 10
        assert value(first, "recovery_vehicles", role="mother") == 1
        assert value(first, "recovery_vehicles_stale", role="uav") == 0
        assert {labels[0][1] for labels in first["recovery_vehicle_messages_total"]} == {
            str(sid) for sid in [*uav_ids, 250]
        }
        time.sleep(0.5)
        second = scrape(client)
        assert value(second, "recovery_link_messages_total", url=url) > value(
            first, "recovery_link_messages_total", url=url
        )
        for sid in uav_ids:
            assert value(second, "recovery_vehicle_messages_total", system_id=str(sid)) > value(
                first, "recovery_vehicle_messages_total", system_id=str(sid)
            )

        made = client.post("/plans", json={"source": "live", "lead_time_s": 60.0})
        assert made.status_code == 201, made.text
        record = made.json()
        status = record["plan"]["solver"]["status"]
        upload = client.post(f"/plans/{record['id']}/upload", json={"start": False})
        assert upload.status_code == 200, upload.text
        vehicles = upload.json()["vehicles"]
        assert vehicles and upload.json()["state"] == "done"

        def upload_counted():
            samples = scrape(client)
            return samples if value(samples, "recovery_uploads_total", state="done") == 1 else None

        # The follower thread counts the upload as its event arrives; a scrape catches up in any case.
        after = wait_for("the upload counted", 10, upload_counted)
        assert value(after, "recovery_plans_total", kind="plan", source="live", solver_status=status) == 1
        assert value(after, "recovery_plan_duration_seconds_count", source="live") == 1
        for vehicle in vehicles:
            sid = str(vehicle["system_id"])
            assert value(after, "recovery_vehicle_uploads_total", system_id=sid) == 1
            assert value(after, "recovery_vehicle_upload_retries_total", system_id=sid) == vehicle["attempts"] - 1
            assert value(after, "recovery_vehicle_upload_failures_total", system_id=sid) == 0
        assert value(after, "recovery_link_messages_total", url=url) > value(
            second, "recovery_link_messages_total", url=url
        )
