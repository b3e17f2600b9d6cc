"""A live plan on the mother's route predicted from her track (RECOVERY_MOTHER_ROUTE_SOURCE=predicted), over real
MAVLink on the simulator: the predicted route lies on her true one over the prediction horizon, and the plan
says it was made on a prediction."""

from __future__ import annotations

import numpy as np
import pytest

from gcs.convert import path_from_model
from gcs.schemas import RouteModel
from tests.gcs.sitl_service import service_on_simulator, wait_for

# Her true route: north along east = 100 km, for 300 km.
TRUE_ROUTE_EAST_M = 100_000.0
SPEEDUP = 20.0
HORIZON_S = 600.0
# What the README states for a straight leg: off her true line by less than this over the whole horizon.
STATED_ERROR_M = 50.0


@pytest.mark.sitl
@pytest.mark.timeout(120)
def test_a_plan_on_her_predicted_route_follows_her_true_line(tmp_path):
    with service_on_simulator(
        tmp_path,
        "swarm10_straight.json",
        SPEEDUP,
        mother_route_source="predicted",
        mother_prediction_horizon_s=HORIZON_S,
    ) as (simulator, client, _scenario, _ports):
        # 30 s of her track (the fit window) at 20x: a second and a half.
        wait_for("40 s of her track", 30, lambda: simulator.sim_time_s > 40.0)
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
