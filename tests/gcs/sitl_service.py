"""The service on the simulator over real MAVLink, for the closed-loop tests: a simulator process flying an
example scenario, a service client whose link reaches it, and a bounded wait."""

from __future__ import annotations

import contextlib
import json
import time
from collections.abc import Callable, Iterator
from pathlib import Path as FilePath
from typing import Any

import pytest
from fastapi.testclient import TestClient

from gcs.core.config import Settings
from sim.config import SimConfig
from sim.scenario import SimScenario, parse_scenario
from sim.simulator import SimulatorProcess
from tests.gcs.service_helpers import client_for

EXAMPLES = FilePath(__file__).resolve().parents[2] / "examples"
START_UTC_S = 1_700_000_000.0
MOTHER_SYSTEM_ID = 250


def wait_for(what: str, timeout_s: float, check: Callable[[], Any], period_s: float = 0.1) -> Any:
    """check()'s first truthy value, or a test failure naming what was waited for after timeout_s."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = check()
        if value:
            return value
        time.sleep(period_s)
    pytest.fail(f"timed out after {timeout_s} s waiting for {what}")


@contextlib.contextmanager
def service_on_simulator(
    tmp_path: FilePath,
    example: str,
    speedup: float,
    extra_links: int = 0,
    faults: list[dict[str, Any]] | None = None,
    wind: dict[str, Any] | None = None,
    **settings: Any,
) -> Iterator[tuple[SimulatorProcess, TestClient, SimScenario, tuple[int, ...]]]:
    """The simulator flying examples/<example> at `speedup`, with `faults` (the scenario's events, sim.faults)
    injected and in `wind` (the scenario's, sim.wind), and a service client once it has heard every vehicle.
    Yields (simulator, client, scenario, the ports of `extra_links` more simulator links, for other ground
    stations).

    One `mother` flies as MOTHER_SYSTEM_ID. A scenario with `mothers` brings their system ids: the service is
    told them all (RECOVERY_MOTHER_SYSTEM_IDS, unless `settings` says otherwise)."""
    document = json.loads((EXAMPLES / example).read_text())
    document["events"] = faults or []
    if wind is not None:
        document["wind"] = wind
    scenario = parse_scenario(document)
    mother_ids = (
        tuple(mother.system_id for mother in scenario.mothers if mother.system_id is not None)
        if scenario.mothers_listed
        else (MOTHER_SYSTEM_ID,)
    )
    if scenario.mothers_listed:
        settings.setdefault("mother_system_ids", ",".join(map(str, mother_ids)))
    config = SimConfig(
        scenario,
        link_urls=("udpin:127.0.0.1:0",) * (1 + extra_links),
        speedup=speedup,
        start_utc_s=START_UTC_S,
        # Several mothers fly as their own ids: SimConfig's is the single `mother` block's.
        **({} if scenario.mothers_listed else {"mother_system_id": MOTHER_SYSTEM_ID}),
    )
    with SimulatorProcess(config) as simulator:
        ports = tuple(address.port for address in simulator.addresses())
        service_settings = Settings(
            database_path=str(tmp_path / "service.sqlite3"),
            planning_executor="thread",
            mavlink_urls=f"udpout:127.0.0.1:{ports[0]}",
            mother_system_id=mother_ids[0],
            api_token=None,
            position_rate_hz=speedup,
            **settings,
        )
        with client_for(service_settings) as client:
            expected = {start.uav_id for start in scenario.uavs} | set(mother_ids)

            def heard_all() -> bool:
                return {v["system_id"] for v in client.get("/vehicles").json() if not v["stale"]} >= expected

            wait_for("telemetry from every vehicle", 30, heard_all)
            yield simulator, client, scenario, ports[1:]


def stream_events(client: TestClient) -> list[dict[str, Any]]:
    """Every stored event so far, from the service's event stream (GET /events, not following)."""
    answer = client.get("/events", params={"follow": "false"})
    assert answer.status_code == 200, answer.text
    return [json.loads(line[len("data: ") :]) for line in answer.text.splitlines() if line.startswith("data: ")]


def fly_live_plan(
    client: TestClient, lead_time_s: float, upload_options: dict[str, Any] | None = None
) -> tuple[dict[str, Any], float]:
    """A live plan made and uploaded with start (and upload_options): (its record, its epoch in simulated seconds)."""
    made = client.post("/plans", json={"source": "live", "lead_time_s": lead_time_s})
    assert made.status_code == 201, made.text
    record: dict[str, Any] = made.json()
    upload = client.post(f"/plans/{record['id']}/upload", json={"start": True, **(upload_options or {})})
    assert upload.status_code == 200 and upload.json()["state"] == "done", upload.text
    return record, record["epoch_utc_s"] - START_UTC_S
