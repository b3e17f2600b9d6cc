"""The whole loop over real MAVLink: the simulator flies examples/swarm10_maneuvering.json at 25x, the
service ingests its telemetry, plans live by REST, uploads with start, and the swarm flies the plan.

Known answers: the mother's downloaded route is the scenario's; every UAV the plan recovers is captured
by the simulator's own rule (within the 100 m capture radius and 15 deg of the mother's heading) at its
planned time less the capture radius over the closing speed (100 m / 50 m/s = 2 s: the capture happens as
the mother enters the radius, the plan times the meeting itself); the service's telemetry-based figures
agree with the simulator's log.
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path as FilePath

import pytest

from gcs.core.config import Settings
from sim.config import SimConfig
from sim.recovery import DEFAULT_CAPTURE_RADIUS_M, DEFAULT_HEADING_TOLERANCE_DEG
from sim.scenario import load_scenario
from sim.simulator import SimulatorProcess
from tests.gcs.service_helpers import client_for
from tests.gcs.sitl_service import wait_for

SCENARIO = FilePath(__file__).resolve().parents[1] / "examples" / "swarm10_maneuvering.json"
SPEEDUP = 25.0
LEAD_TIME_S = 120.0
START_UTC_S = 1_700_000_000.0
MOTHER_SYSTEM_ID = 250
CLOSING_SPEED_M_S = 150.0 - 100.0
# The service asks every vehicle for this many positions per wall second: one per simulated second at 25x.
POSITION_RATE_HZ = 25.0
EXPECTED_EARLY_S = DEFAULT_CAPTURE_RADIUS_M / CLOSING_SPEED_M_S
# The capture step (0.1 s) and the guidance's small along-track errors.
CAPTURE_TIME_TOLERANCE_S = 1.0


@pytest.mark.sitl
@pytest.mark.slow
@pytest.mark.timeout(240)
def test_live_plan_upload_fly_capture(tmp_path):
    scenario = load_scenario(SCENARIO)
    config = SimConfig(
        scenario,
        link_urls=("udpin:127.0.0.1:0",),
        speedup=SPEEDUP,
        start_utc_s=START_UTC_S,
        mother_system_id=MOTHER_SYSTEM_ID,
    )
    expected_ids = {start.uav_id for start in scenario.uavs}
    with SimulatorProcess(config) as simulator:
        settings = Settings(
            database_path=str(tmp_path / "e2e.sqlite3"),
            planning_executor="process",
            mavlink_urls=f"udpout:127.0.0.1:{simulator.addresses()[0].port}",
            mother_system_id=MOTHER_SYSTEM_ID,
            api_token=None,
            position_rate_hz=POSITION_RATE_HZ,
        )
        with client_for(settings) as client:

            def fresh():
                vehicles = client.get("/vehicles").json()
                return {v["system_id"] for v in vehicles if not v["stale"] and v["vehicle_utc_s"]} >= expected_ids | {
                    MOTHER_SYSTEM_ID
                }

            wait_for("telemetry from every vehicle", 30, fresh)

            # A vehicle never heard: 409, named.
            refused = client.post("/plans", json={"source": "live", "uav_ids": [1, 99]})
            assert refused.status_code == 409 and refused.json()["detail"]["missing"] == [99]

            route = client.get("/mother/route").json()
            assert route["item_count"] > 2
            assert route["length_m"] == pytest.approx(scenario.mother_route.length_m, abs=1.0)
            assert route["speed_m_s"] == pytest.approx(150.0)

            response = client.post("/plans", json={"source": "live", "lead_time_s": LEAD_TIME_S})
            assert response.status_code == 201, response.text
            record = response.json()
            plan = record["plan"]
            epoch_sim_s = record["epoch_utc_s"] - START_UTC_S
            assert plan["recovered"] >= 8, plan["solver"]
            upload = client.post(f"/plans/{record['id']}/upload", json={"start": True})
            assert upload.status_code == 200, upload.text
            upload = upload.json()
            assert upload["state"] == "done", upload
            assert all(v["verified"] and v["started"] and v["late"] is False for v in upload["vehicles"])
            assert simulator.sim_time_s < epoch_sim_s, "the upload finished after the epoch: raise the lead time"

            planned = {u["id"]: u for u in plan["uavs"] if u["recovered"]}
            end_sim_s = epoch_sim_s + plan["completion_time_s"] + 10.0

            def captured_ids() -> set[int]:
                return {e.uav_id for e in simulator.events() if e.kind == "capture"}

            # A replan in flight, once three are aboard, leaves them out (the capture reports, the disarmed
            # and STANDBY heartbeats) and says so; it is not uploaded.
            wait_for(
                "three captures",
                (end_sim_s - simulator.sim_time_s) / SPEEDUP * 2 + 30,
                lambda: len(captured_ids()) >= 3,
                period_s=0.5,
            )
            time.sleep(0.5)  # the capture reports crossing the link
            aboard = captured_ids()
            replan = client.post(
                "/plans",
                json={"source": "live", "lead_time_s": 30, "replaces": record["id"], "reason": "three aboard"},
            )
            assert replan.status_code == 201, replan.text
            assert (replan.json()["replaces"], replan.json()["reason"]) == (record["id"], "three aboard")
            replanned_ids = {u["id"] for u in replan.json()["scenario"]["uavs"]}
            assert replanned_ids and not replanned_ids & aboard, (replanned_ids, aboard)
            description = replan.json()["scenario"]["description"]
            assert "already recovered" in description
            assert all(f"UAV {sid} (" in description for sid in aboard)
            # UAVs within a minute of their slot keep it; the replan keeps the service time from each of them.
            replanned = replan.json()
            committed_s = replanned["scenario"]["committed_recovery_times_s"]
            tau_s = replanned["scenario"]["recovery"]["service_time_s"]
            new_times = [u["recovery_time_s"] for u in replanned["plan"]["uavs"] if u["recovered"]]
            assert all(abs(t - c) >= tau_s - 1e-6 for t in new_times for c in committed_s)
            assert description.count("committed: its recovery") == len(committed_s)

            def all_captured():
                captured = {e.uav_id for e in simulator.events() if e.kind == "capture"}
                return set(planned) <= captured or simulator.sim_time_s > end_sim_s

            wait_for(
                "the swarm to fly the plan",
                (end_sim_s - simulator.sim_time_s) / SPEEDUP * 2 + 30,
                all_captured,
                period_s=0.5,
            )
            time.sleep(0.5)  # the last capture report crossing the link
            execution = {u["id"]: u for u in client.get(f"/plans/{record['id']}/execution").json()["uavs"]}
        events = {e.uav_id: e for e in simulator.events() if e.kind == "capture"}

    misses, time_errors, service_misses, laterals = [], [], [], []
    for uav_id, uav in planned.items():
        assert uav_id in events, (
            f"UAV {uav_id} was planned for recovery at {uav['recovery_time_s']:.1f} s "
            f"but not captured; simulator log: {simulator.events()}"
        )
        event = events[uav_id]
        time_error_s = event.time_s - epoch_sim_s - uav["recovery_time_s"]
        assert event.miss_distance_m <= DEFAULT_CAPTURE_RADIUS_M
        assert event.heading_error_deg <= DEFAULT_HEADING_TOLERANCE_DEG
        assert time_error_s == pytest.approx(-EXPECTED_EARLY_S, abs=CAPTURE_TIME_TOLERANCE_S)
        seen = execution[uav_id]
        assert seen["captured"] and seen["status"] == "captured"
        assert seen["time_error_s"] == pytest.approx(time_error_s, abs=0.5)
        assert seen["miss_distance_m"] == pytest.approx(event.miss_distance_m, abs=20.0)
        # Lined up behind her: well inside the capture radius across her track.
        assert seen["lateral_offset_m"] <= DEFAULT_CAPTURE_RADIUS_M / 2
        misses.append(event.miss_distance_m)
        time_errors.append(time_error_s)
        service_misses.append(seen["miss_distance_m"])
        laterals.append(seen["lateral_offset_m"])
    print(
        f"\n{len(planned)}/{plan['uav_count']} planned, all captured; simulator: median miss "
        f"{statistics.median(misses):.1f} m, worst {max(misses):.1f} m, time error "
        f"{min(time_errors):.2f}..{max(time_errors):.2f} s (worst |error| {max(map(abs, time_errors)):.2f} s); "
        f"service from telemetry: median miss {statistics.median(service_misses):.1f} m, worst "
        f"{max(service_misses):.1f} m, lateral offset median {statistics.median(laterals):.1f} m, worst "
        f"{max(laterals):.1f} m"
    )

    # The plan and its upload results are still there after a restart (no MAVLink this time).
    with client_for(
        Settings(database_path=str(tmp_path / "e2e.sqlite3"), planning_executor="thread", api_token=None)
    ) as client:
        assert client.get(f"/plans/{record['id']}").json()["plan"] == plan
        assert client.get(f"/plans/{record['id']}/upload").json() == upload
