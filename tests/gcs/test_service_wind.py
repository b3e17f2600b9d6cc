"""GET /wind: the median of the vehicles' own wind triangles, against closed forms and over real MAVLink on the
simulator flying in a known wind."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import pytest

from gcs.services.fleet_link import VehicleView
from gcs.services.wind_estimate import NoWindEstimateError, estimate_wind
from tests.gcs.service_helpers import client_for, settings_for
from tests.gcs.sitl_service import EXAMPLES, service_on_simulator, wait_for

BASE = VehicleView(1, "uav", "AUTO", True, 47.0, 8.0, 500.0, 0.0, 90.0, 0.0, 0.1, 10, 0, 0.0, None, None)


def view(system_id: int, wind: tuple[float, float] | None, stale: bool = False) -> VehicleView:
    east, north = (None, None) if wind is None else wind
    return replace(BASE, system_id=system_id, wind_east_m_s=east, wind_north_m_s=north, stale=stale)


def test_the_estimate_is_the_median_of_the_fresh_vehicles_that_tell_one():
    # Three agree on 10 m/s from the west, give or take; one is far off (a bad airspeed); one stale, one untold.
    views = [
        view(1, (10.1, 0.2)),
        view(2, (9.9, -0.1)),
        view(3, (10.0, 0.0)),
        view(4, (30.0, 12.0)),
        view(5, (-50.0, 0.0), stale=True),
        view(6, None),
    ]
    estimate = estimate_wind(views)
    assert (estimate.east_m_s, estimate.north_m_s) == pytest.approx((10.05, 0.1))  # medians of 4 values
    assert estimate.speed_m_s == pytest.approx(math.hypot(10.05, 0.1))
    assert estimate.from_deg == pytest.approx(270.0 - math.degrees(math.atan2(0.1, 10.05)))
    assert estimate.system_ids == (1, 2, 3, 4)
    assert estimate.spread_m_s == pytest.approx(math.hypot(30.0 - 10.05, 12.0 - 0.1))
    assert estimate_wind([view(1, (0.0, 0.0))]).from_deg == 0.0  # calm


def test_no_vehicle_that_tells_the_wind_is_a_409_naming_what_is_missing(tmp_path):
    with pytest.raises(NoWindEstimateError, match="heading.*airspeed.*ground speed"):
        estimate_wind([view(1, None), view(2, (3.0, 4.0), stale=True)])
    with client_for(settings_for(tmp_path)) as client:
        response = client.get("/wind")
        scenario_plan = client.post("/plans", json=json.loads((EXAMPLES / "swarm10_straight.json").read_text()))
    assert response.status_code == 409 and "VFR_HUD" in response.json()["error"]
    assert scenario_plan.status_code == 201 and scenario_plan.json()["wind"] is None


@pytest.mark.sitl
@pytest.mark.timeout(90)
def test_the_service_reads_the_simulators_wind_from_its_telemetry(tmp_path):
    wind = {"speed_m_s": 10.0, "from_deg": 300.0}
    with service_on_simulator(tmp_path, "swarm10_straight.json", 20.0, wind=wind) as (_sim, client, scenario, _):

        def every_vehicle_tells() -> dict | None:
            answer = client.get("/wind")
            body = answer.json() if answer.status_code == 200 else None
            return body if body and len(body["system_ids"]) == len(scenario.uavs) + 1 else None

        body = wait_for("every vehicle's wind", 30, every_vehicle_tells)
        vehicles = client.get("/vehicles").json()
        live = client.post("/plans", json={"source": "live", "lead_time_s": 60.0})
        assert live.status_code == 201, live.text
    # From 300 deg, blowing towards 120: east 10 sin(120), north 10 cos(120).
    expected = (10.0 * math.sin(math.radians(120.0)), 10.0 * math.cos(math.radians(120.0)))
    # Telemetry's resolution: cm/s velocities and cdeg headings (0.02 m/s at 150 m/s) plus the steps between a
    # vehicle's VFR_HUD and its position while it turns.
    assert (body["east_m_s"], body["north_m_s"]) == pytest.approx(expected, abs=0.1)
    assert body["speed_m_s"] == pytest.approx(10.0, abs=0.1) and body["from_deg"] == pytest.approx(300.0, abs=0.5)
    assert body["spread_m_s"] < 0.5
    # The live plan keeps the wind told when it was made.
    kept = live.json()["wind"]
    assert (kept["east_m_s"], kept["north_m_s"]) == pytest.approx(expected, abs=0.1) and kept["system_ids"]
    per_vehicle_m_s = []
    for vehicle in vehicles:
        assert vehicle["airspeed_m_s"] is not None
        assert (vehicle["wind_east_m_s"], vehicle["wind_north_m_s"]) == pytest.approx(expected, abs=0.5)
        per_vehicle_m_s.append(math.dist((vehicle["wind_east_m_s"], vehicle["wind_north_m_s"]), expected))
    median_m_s = math.dist((body["east_m_s"], body["north_m_s"]), expected)
    print(f"\nwind from telemetry: median {median_m_s:.3f} m/s off, worst vehicle {max(per_vehicle_m_s):.3f} m/s off")
