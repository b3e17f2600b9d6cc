"""A live plan on the mother's route predicted from her track (RECOVERY_MOTHER_ROUTE_SOURCE=predicted), over real
MAVLink on the simulator: the predicted route lies on her true one over the prediction horizon, and the plan
says it was made on a prediction."""

from __future__ import annotations

import time
from pathlib import Path as FilePath

import numpy as np
import pytest

from gcs.convert import path_from_model
from gcs.core.config import Settings
from gcs.schemas import RouteModel
from sim.config import SimConfig
from sim.scenario import load_scenario
from sim.simulator import SimulatorProcess
from tests.gcs.service_helpers import client_for

# Her true route: north along east = 100 km, for 300 km.
SCENARIO = FilePath(__file__).resolve().parents[2] / "examples" / "swarm10_straight.json"
TRUE_ROUTE_EAST_M = 100_000.0
START_UTC_S = 1_700_000_000.0
MOTHER_SYSTEM_ID = 250
SPEEDUP = 20.0
HORIZON_S = 600.0
# What the README states for a straight leg: off her true line by less than this over the whole horizon.
STATED_ERROR_M = 50.0


def _wait_for(what: str, timeout_s: float, check):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if check():
            return
        time.sleep(0.1)
    pytest.fail(f"timed out after {timeout_s} s waiting for {what}")


@pytest.mark.sitl
@pytest.mark.timeout(120)
def test_a_plan_on_her_predicted_route_follows_her_true_line(tmp_path):
    scenario = load_scenario(SCENARIO)
    config = SimConfig(
        scenario,
        link_urls=("udpin:127.0.0.1:0",),
        speedup=SPEEDUP,
        start_utc_s=START_UTC_S,
        mother_system_id=MOTHER_SYSTEM_ID,
    )
    uav_ids = {start.uav_id for start in scenario.uavs}
    with SimulatorProcess(config) as simulator:
        settings = Settings(
            database_path=str(tmp_path / "predicted.sqlite3"),
            planning_executor="thread",
            mavlink_urls=f"udpout:127.0.0.1:{simulator.addresses()[0].port}",
            mother_system_id=MOTHER_SYSTEM_ID,
            api_token=None,
            position_rate_hz=SPEEDUP,
            mother_route_source="predicted",
            mother_prediction_horizon_s=HORIZON_S,
        )
        with client_for(settings) as client:
            heard = lambda: {v["system_id"] for v in client.get("/vehicles").json() if not v["stale"]}  # noqa: E731
            _wait_for("telemetry from every vehicle", 30, lambda: heard() >= uav_ids | {MOTHER_SYSTEM_ID})
            # 30 s of her track (the fit window) at 20x: a second and a half.
            _wait_for("40 s of her track", 30, lambda: simulator.sim_time_s > 40.0)
            made = client.post(
                "/plans",
                json={"source": "live", "lead_time_s": 30, "origin": {"lat_deg": 0.0, "lon_deg": 0.0, "alt_m": 0.0}},
            )
            assert made.status_code == 201, made.text
            record = made.json()
    assert "mother route predicted from her track (straight at 150.0 m/s" in record["scenario"]["description"]
    route = path_from_model(RouteModel.model_validate(record["scenario"]["mother"]["route"]))
    samples = route.sample(np.linspace(0.0, route.length_m, 200))
    off_line_m = float(np.max(np.abs(samples.east_m - TRUE_ROUTE_EAST_M)))
    print(f"\npredicted route over {route.length_m / 1000:.0f} km: at most {off_line_m:.1f} m off her true line")
    assert off_line_m < STATED_ERROR_M
    assert record["plan"]["recovered"] >= 1
