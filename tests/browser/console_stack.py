"""The console's stack for the browser tests: the simulator flying an example over MAVLink, and the service
under a real uvicorn server on 127.0.0.1 (the browser needs a real HTTP server), once it has heard every
vehicle. A scenario with `mothers` flies each as her own system id, and the service is told them all
(RECOVERY_MOTHER_SYSTEM_IDS), as tests.gcs.sitl_service.service_on_simulator does."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path as FilePath
from typing import Any

import httpx
from fastapi import FastAPI

from gcs.core.config import Settings
from sim.config import SimConfig
from sim.scenario import SimScenario, load_scenario
from sim.simulator import SimulatorProcess
from tests.gcs.sitl_service import EXAMPLES, MOTHER_SYSTEM_ID, START_UTC_S, wait_for
from tests.robustness.service_helpers import served


@dataclass(frozen=True)
class ConsoleStack:
    simulator: SimulatorProcess
    scenario: SimScenario
    base_url: str
    app: FastAPI
    api: httpx.Client
    mother_ids: tuple[int, ...] = (MOTHER_SYSTEM_ID,)

    @property
    def system_ids(self) -> set[int]:
        return {start.uav_id for start in self.scenario.uavs} | set(self.mother_ids)


@contextlib.contextmanager
def console_on_simulator(tmp_path: FilePath, example: str, speedup: float, **settings: Any) -> Iterator[ConsoleStack]:
    scenario = load_scenario(EXAMPLES / example)  # an absolute path is read as it is
    mother_ids = (
        tuple(mother.system_id for mother in scenario.mothers if mother.system_id is not None)
        if scenario.mothers_listed
        else (MOTHER_SYSTEM_ID,)
    )
    if scenario.mothers_listed:
        settings.setdefault("mother_system_ids", ",".join(map(str, mother_ids)))
    config = SimConfig(
        scenario,
        link_urls=("udpin:127.0.0.1:0",),
        speedup=speedup,
        start_utc_s=START_UTC_S,
        # Several mothers fly as their own ids: SimConfig's is the single `mother` block's.
        **({} if scenario.mothers_listed else {"mother_system_id": MOTHER_SYSTEM_ID}),
    )
    with SimulatorProcess(config) as simulator:
        service_settings = Settings(
            database_path=str(tmp_path / "service.sqlite3"),
            planning_executor="thread",
            mavlink_urls=f"udpout:127.0.0.1:{simulator.addresses()[0].port}",
            mother_system_id=mother_ids[0],
            api_token=None,
            position_rate_hz=speedup,
            **settings,
        )
        with served(service_settings) as (base_url, app), httpx.Client(base_url=base_url, timeout=60.0) as api:
            stack = ConsoleStack(simulator, scenario, base_url, app, api, mother_ids)

            def heard_all() -> bool:
                fresh = {v["system_id"] for v in api.get("/vehicles").json() if not v["stale"]}
                return fresh >= stack.system_ids

            wait_for("telemetry from every vehicle", 30, heard_all)
            yield stack
