"""The closed loop in wind, over real MAVLink on the simulator (kinematic model): the planner plans in calm air,
a steady 10 m/s wind takes the swarm and the mother off their schedules, and the service's deviation detection
and auto-replan (RECOVERY_AUTO_REPLAN) are to keep the capture rate at >= 90 % of the recoverable UAVs (issue 15).

examples/swarm10_straight.json (the mother north on a straight line; 5 of its 10 UAVs recoverable in calm air) in
a 10 m/s wind from the north, her headwind. Flown two ways:

- `ground_speed`: the missions' DO_CHANGE_SPEED is of the ground-speed type (upload speed_type) and the mother
  holds her route speed over the ground too (wind.mother_speed_type), so the plan's timing, which is over the
  ground, holds in the wind: the target is asserted.
- `airspeed` (ArduPlane's way: it reads a ground-speed type as a minimum only): every aircraft holds its airspeed,
  the mother makes good 140 m/s, not the 150 the first plan assumes. The loop acts (deviations detected, replans
  made and uploaded, asserted), but the 90 % is not reached: a strict xfail (CaptureRateBelowTarget; measured 3/5;
  README "Fidelity" says why: replans of a UAV behind its slot keep the others' recoveries, packed a service time
  apart, and find it no slot, and each replan is timed in calm air again). A real failure of anything else still
  fails the test; reaching the target makes it XPASS, which fails too, so that this file is updated.
"""

from __future__ import annotations

import contextlib
import json
from collections.abc import Iterator
from pathlib import Path as FilePath
from typing import Any

import pytest
from fastapi.testclient import TestClient

from gcs.core.config import Settings
from sim.config import SimConfig
from sim.scenario import parse_scenario
from sim.simulator import SimulatorProcess
from tests.gcs.service_helpers import client_for
from tests.gcs.sitl_service import (
    EXAMPLES,
    MOTHER_SYSTEM_ID,
    START_UTC_S,
    fly_live_plan,
    stream_events,
    wait_for,
)

SPEEDUP = 25.0
LEAD_TIME_S = 60.0
WIND = {"speed_m_s": 10.0, "from_deg": 0.0}
TARGET_RATE = 0.9
# Vehicle seconds flown after the first plan's last recovery before the flight is judged (replans may move
# recoveries later).
MARGIN_S = 600.0


@contextlib.contextmanager
def service_on_windy_simulator(
    tmp_path: FilePath, mother_speed_type: str
) -> Iterator[tuple[SimulatorProcess, TestClient]]:
    """swarm10_straight in WIND at SPEEDUP (the mother holding her speed as mother_speed_type says), and a service
    with auto-replan on that has heard every vehicle."""
    document = json.loads((EXAMPLES / "swarm10_straight.json").read_text())
    document["wind"] = {**WIND, "mother_speed_type": mother_speed_type}
    scenario = parse_scenario(document)
    config = SimConfig(
        scenario,
        link_urls=("udpin:127.0.0.1:0",),
        speedup=SPEEDUP,
        start_utc_s=START_UTC_S,
        mother_system_id=MOTHER_SYSTEM_ID,
    )
    with SimulatorProcess(config) as simulator:
        settings = Settings(
            database_path=str(tmp_path / "service.sqlite3"),
            planning_executor="thread",
            mavlink_urls=f"udpout:127.0.0.1:{simulator.addresses()[0].port}",
            mother_system_id=MOTHER_SYSTEM_ID,
            api_token=None,
            position_rate_hz=SPEEDUP,
            auto_replan=True,
            auto_replan_lead_time_s=60.0,
            auto_replan_min_interval_s=0.5,
            # A failed capture is a miss 3 s after its planned time (captures come about 2 s early).
            monitor_missed_after_s=3.0,
        )
        with client_for(settings) as client:
            expected = {start.uav_id for start in scenario.uavs} | {MOTHER_SYSTEM_ID}

            def heard_all() -> bool:
                return {v["system_id"] for v in client.get("/vehicles").json() if not v["stale"]} >= expected

            wait_for("telemetry from every vehicle", 30, heard_all)
            yield simulator, client


def plans_in_force(client: TestClient) -> list[dict[str, Any]]:
    """The newest plan and those it replaced, newest first."""
    summaries = client.get("/plans").json()
    newest = max(summaries, key=lambda s: s["created_utc_s"])
    records = [client.get(f"/plans/{newest['id']}").json()]
    while records[-1].get("replaces"):
        records.append(client.get(f"/plans/{records[-1]['replaces']}").json())
    return records


class CaptureRateBelowTarget(AssertionError):
    """The closed loop captured fewer than TARGET_RATE of the recoverable UAVs."""


def recoverable(lineage: list[dict[str, Any]]) -> set[int]:
    """UAVs whose newest plan recovers them."""
    found: set[int] = set()
    covered: set[int] = set()
    for record in lineage:
        for entry in record["plan"]["uavs"]:
            if entry["id"] not in covered and entry["recovered"]:
                found.add(entry["id"])
            covered.add(entry["id"])
    return found


@pytest.mark.sitl
@pytest.mark.slow
@pytest.mark.timeout(240)
@pytest.mark.parametrize(
    "speed_type",
    [
        "ground_speed",
        pytest.param(
            "airspeed",
            marks=pytest.mark.xfail(
                raises=CaptureRateBelowTarget,
                strict=True,
                reason="issue 15: holding airspeeds in a 10 m/s wind the closed loop captures about 60 % (README "
                "Fidelity), not 90 %",
            ),
        ),
    ],
)
def test_auto_replan_keeps_90_percent_captured_in_a_10_m_s_wind(tmp_path, speed_type):
    with service_on_windy_simulator(tmp_path, speed_type) as (simulator, client):
        first, epoch_sim_s = fly_live_plan(client, LEAD_TIME_S, {"speed_type": speed_type})
        first_planned = {u["id"] for u in first["plan"]["uavs"] if u["recovered"]}
        assert len(first_planned) >= 4, first["plan"]["uavs"]
        end_s = epoch_sim_s + first["plan"]["completion_time_s"] + MARGIN_S

        def captured() -> set[int]:
            return {event.uav_id for event in simulator.events() if event.kind == "capture"}

        def done() -> bool:
            # Replans move recoveries, and a UAV a replan gave up on may be planned again: the first plan's UAVs
            # all captured, or the flight's end.
            return simulator.sim_time_s >= end_s or first_planned <= captured()

        wait_for("the swarm to fly its plans", (end_s - simulator.sim_time_s) / SPEEDUP * 2 + 60, done, 0.5)
        lineage = plans_in_force(client)
        events = stream_events(client)
        got = captured()
    if speed_type == "airspeed":
        # The loop acted: the wind made deviations, and replans were made and uploaded.
        deviations = [e for e in events if e["kind"] == "deviation" and e["data"].get("state") == "deviating"]
        replans = [e for e in events if e["kind"] == "replan" and "outcome" not in e["data"]]
        uploads = [e for e in events if e["kind"] == "upload" and e["data"]["plan_id"] != first["id"]]
        assert deviations, "no deviation detected in a 10 m/s wind"
        assert replans and uploads and len(lineage) > 1
    # The rate, of the UAVs recoverable when the flight started (a replan that gives up on one counts as a loss).
    rate = len(first_planned & got) / len(first_planned)
    if rate < TARGET_RATE:
        raise CaptureRateBelowTarget(
            f"captured {sorted(first_planned & got)} of the recoverable {sorted(first_planned)} ({rate:.0%}); the "
            f"plans in force at the end recover {sorted(recoverable(lineage))}"
        )
