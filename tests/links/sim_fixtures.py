"""Start the project's simulator (sim/) for the links tests: n UAVs and a mother on free loopback ports."""

from __future__ import annotations

import contextlib
import math

from sim.config import SimConfig
from sim.lossy_link import LossSettings
from sim.scenario import parse_scenario
from sim.simulator import SimulatorProcess

ORIGIN = {"lat_deg": 47.4, "lon_deg": 8.5, "alt_m": 488.0}
MOTHER_SYSTEM_ID = 250


def swarm_scenario(uav_count: int) -> dict:
    """UAVs on a 5 km grid heading north-east; the mother flies a line, a left arc and a line."""
    uavs = [
        {"id": index + 1, "east_m": 5000.0 * (index % 6), "north_m": 5000.0 * (index // 6), "heading_deg": 45.0}
        for index in range(uav_count)
    ]
    route = {
        "start": {"east_m": -20000.0, "north_m": -10000.0, "heading_deg": 90.0},
        "segments": [
            {"kind": "line", "length_m": 30000.0},
            {"kind": "arc", "length_m": 0.5 * math.pi * 4000.0, "radius_m": 4000.0, "turn": "left"},
            {"kind": "line", "length_m": 40000.0},
        ],
    }
    return {
        "uav": {"speed_m_s": 100.0, "turn_radius_m": 2000.0},
        "mother": {"speed_m_s": 150.0, "route": route},
        "recovery": {"service_time_s": 60.0},
        "uavs": uavs,
        "origin": ORIGIN,
    }


@contextlib.contextmanager
def running_simulator(
    uav_count: int,
    drop_fraction: float = 0.0,
    seed: int = 0,
    signing_key: bytes | None = None,
    speedup: float = 1.0,
    link_url: str = "udpin:127.0.0.1:0",
):
    config = SimConfig(
        parse_scenario(swarm_scenario(uav_count)),
        link_urls=(link_url,),
        mother_system_id=MOTHER_SYSTEM_ID,
        speedup=speedup,
        signing_key=signing_key,
        loss=LossSettings(drop_fraction=drop_fraction, seed=seed),
        start_utc_s=1_700_000_000.0,
    )
    with SimulatorProcess(config) as process:
        yield process
