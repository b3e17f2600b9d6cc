"""The execution monitor over real MAVLink on the simulator: a swarm flying its uploaded plan is on_track with
small errors; a UAV switched to LOITER by another ground station is off_plan at once, with its mode named."""

from __future__ import annotations

import time
from pathlib import Path as FilePath

import pytest

from gcs.core.config import Settings
from links.mavlink_dialect import get_mavutil
from sim.aircraft import MODE_LOITER
from sim.config import SimConfig
from sim.scenario import load_scenario
from sim.simulator import SimulatorProcess
from tests.gcs.service_helpers import client_for

SCENARIO = FilePath(__file__).resolve().parents[2] / "examples" / "swarm10_straight.json"
START_UTC_S = 1_700_000_000.0
MOTHER_SYSTEM_ID = 250
SPEEDUP = 20.0
LEAD_TIME_S = 60.0
LOITERING_UAV = 3


def _wait_for(what: str, timeout_s: float, check):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = check()
        if value:
            return value
        time.sleep(0.1)
    pytest.fail(f"timed out after {timeout_s} s waiting for {what}")


@pytest.mark.sitl
@pytest.mark.timeout(180)
def test_on_track_while_flying_the_plan_and_off_plan_once_switched_to_loiter(tmp_path):
    scenario = load_scenario(SCENARIO)
    # Two links: the service's, and one for the other ground station that switches a UAV's mode.
    config = SimConfig(
        scenario,
        link_urls=("udpin:127.0.0.1:0", "udpin:127.0.0.1:0"),
        speedup=SPEEDUP,
        start_utc_s=START_UTC_S,
        mother_system_id=MOTHER_SYSTEM_ID,
    )
    uav_ids = {start.uav_id for start in scenario.uavs}
    with SimulatorProcess(config) as simulator:
        service_port, other_port = (address.port for address in simulator.addresses())
        settings = Settings(
            database_path=str(tmp_path / "monitor.sqlite3"),
            planning_executor="thread",
            mavlink_urls=f"udpout:127.0.0.1:{service_port}",
            mother_system_id=MOTHER_SYSTEM_ID,
            api_token=None,
            position_rate_hz=SPEEDUP,
        )
        with client_for(settings) as client:
            heard = lambda: {v["system_id"] for v in client.get("/vehicles").json() if not v["stale"]}  # noqa: E731
            _wait_for("telemetry from every vehicle", 30, lambda: heard() >= uav_ids | {MOTHER_SYSTEM_ID})
            made = client.post("/plans", json={"source": "live", "lead_time_s": LEAD_TIME_S})
            assert made.status_code == 201, made.text
            record = made.json()
            upload = client.post(f"/plans/{record['id']}/upload", json={"start": True})
            assert upload.status_code == 200 and upload.json()["state"] == "done", upload.text
            epoch_sim_s = record["epoch_utc_s"] - START_UTC_S
            _wait_for("a minute of the plan flown", 60, lambda: simulator.sim_time_s > epoch_sim_s + 60.0)

            def execution() -> dict[int, dict]:
                return {u["id"]: u for u in client.get(f"/plans/{record['id']}/execution").json()["uavs"]}

            flying = {uid: u for uid, u in execution().items() if u["planned_recovered"]}
            assert flying, "the plan recovers no UAV"
            for uav in flying.values():
                assert uav["state"] == "on_track", uav
                assert uav["mode"] == "AUTO"
                # The simulator's guidance follows the path closely: well inside the deviating thresholds.
                assert abs(uav["along_track_time_error_s"]) < 2.0, uav
                assert abs(uav["cross_track_now_m"]) < 30.0, uav
            assert LOITERING_UAV in flying

            other = get_mavutil().mavlink_connection(
                f"udpout:127.0.0.1:{other_port}", source_system=254, source_component=190
            )
            try:
                mavlink = get_mavutil().mavlink
                deadline = time.monotonic() + 15.0
                seen: dict = {}
                while time.monotonic() < deadline:
                    # Sent again until it shows: a datagram may be lost on a loaded machine.
                    other.mav.set_mode_send(LOITERING_UAV, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MODE_LOITER)
                    time.sleep(0.5)
                    seen = execution()[LOITERING_UAV]
                    if seen["mode"] == "LOITER":
                        break
                assert seen["mode"] == "LOITER" and seen["state"] == "off_plan", seen
            finally:
                other.close()
            now = execution()
            others = [u for uid, u in now.items() if uid != LOITERING_UAV and uid in flying]
            assert all(u["state"] in ("on_track", "captured") for u in others), others
